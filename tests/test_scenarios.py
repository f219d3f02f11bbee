"""Scenario behaviour: routes, terminations, rewards, seeding, env checkers.

Each scenario runs in its own process (see tests/scenario_checks.py).
"""

from __future__ import annotations

import pytest

from tests.helpers import json_from_module


@pytest.fixture(scope="module", params=["highway", "roundabout", "intersection"])
def checks(request: pytest.FixtureRequest) -> dict:
    return json_from_module("tests.scenario_checks", request.param)


def test_route_follower_finishes_every_episode_in_light_traffic(checks: dict) -> None:
    # a careful driver can finish the scenario: one that it cannot is a bug in the scenario
    assert checks["pursuit"] == ["success"] * 5, checks["pursuit"]
    for e, completion in zip(checks["pursuit_progress"], checks["pursuit_completion"], strict=True):
        goal = e["route_length_m"] - checks["goal_tolerance_m"]
        assert goal <= e["progress_m"] <= e["route_length_m"] + 1e-6
        assert completion == 1.0


def test_driving_reward_adds_up_to_the_route_driven(checks: dict) -> None:
    # what feeds the terms: over a followed route the driving term sums to c1 x metres of
    # progress (lateral factor ~1 on the centre line; the terminal step carries the
    # termination value alone), and the episode's termination term is the success value
    w = checks["reward_weights"]
    for e in checks["pursuit_progress"]:
        assert 0.93 * w["driving"] * e["progress_m"] <= e["driving_sum"]
        assert e["driving_sum"] <= w["driving"] * e["progress_m"] + 1e-9
        assert e["termination_sum"] == w["success"]


def test_braking_to_a_stop_times_out(checks: dict) -> None:
    assert checks["brake"] == "timeout"


def test_steering_hard_goes_off_road(checks: dict) -> None:
    assert checks["steer"] == "off_road"


def test_forced_collision_crashes(checks: dict) -> None:
    assert checks["forced_collision"] == "crash"


def test_reward_terms_sum_to_the_reward(checks: dict) -> None:
    assert checks["sums_ok"]


def test_flags_agree_with_the_termination(checks: dict) -> None:
    assert checks["success_flags_match"] and checks["terminal_flags"]


def test_same_seed_same_episode(checks: dict) -> None:
    assert checks["same_seed_same_episode"]


def test_gymnasium_and_sb3_env_checkers_pass(checks: dict) -> None:
    assert checks["checkers"] == "passed"


def test_a_second_scenario_in_one_process_is_refused(checks: dict) -> None:
    assert checks["second_scenario_refused"]
