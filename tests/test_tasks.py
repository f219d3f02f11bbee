"""The scenario registry (taec.envs.tasks) agrees with params and highway-env."""

from __future__ import annotations

import gymnasium as gym
import highway_env  # noqa: F401  (registers the ids)
import pytest

from taec import params as params_mod
from taec.envs.tasks import STOCK_DENSITY, TASKS, task
from tests.helpers import tiny_dict


def test_every_scenario_name_in_params_has_a_task_and_back() -> None:
    assert tuple(TASKS) == params_mod._SCENARIO_NAMES


@pytest.mark.parametrize("name", list(TASKS))
def test_each_task_is_a_registered_highway_env_and_its_params_block_exists(name: str) -> None:
    t = task(name)
    assert t.name == name and gym.spec(t.env_id) is not None
    p = params_mod.Params.model_validate(tiny_dict())
    assert hasattr(p.scenarios, name)
    assert t.follower_cruise_mps > 0 and t.careful_cruise_mps > 0


def test_an_unknown_scenario_names_the_accepted_ones() -> None:
    with pytest.raises(ValueError, match="accepted: highway, roundabout, intersection"):
        task("motorway")


def test_the_traffic_mapping_at_stock_density_is_highway_envs_default() -> None:
    p = params_mod.Params.model_validate(tiny_dict())
    assert STOCK_DENSITY == params_mod.ScenarioParams.model_fields["traffic_density"].default
    inter = task("intersection").traffic_config(1.0, p)
    assert inter["initial_vehicle_count"] == 10 and inter["spawn_probability"] == 0.6
    hw = task("highway").traffic_config(1.0, p)
    assert hw["vehicles_count"] == 50 and hw["vehicles_density"] == 1.0
    assert task("highway").traffic_config(0.0, p)["vehicles_count"] == 0
    assert task("roundabout").traffic_config(1.0, p) == {}
