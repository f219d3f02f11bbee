"""ScalarIDMVehicle drives exactly as highway-env's IDMVehicle, bit for bit.

Each scenario runs in its own subprocess (``python -m tests.test_scalar_idm SCENARIO``),
for the reason given in ``tests/test_fast_road.py``. In each, two envs, both on the fast
road as the scenarios use it, differ only in the NPC class: stock ``IDMVehicle`` or
:class:`~taec.envs.scalar_idm.ScalarIDMVehicle`. They are reset with the same seeds and
driven with the same actions over whole episodes, and every vehicle's position, heading,
speed, crashed flag and lane must be equal (``np.array_equal``) at every step.
"""

from __future__ import annotations

import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from highway_env.vehicle.behavior import IDMVehicle

from taec.envs.fast_road import use_fast_road
from taec.envs.scalar_idm import STOCK_METHODS, ScalarIDMVehicle
from taec.envs.scenarios import stock_env
from tests.test_fast_road import SCENARIOS, _assert_same, _config, _road, run_module

REPO = Path(__file__).resolve().parents[1]
SCALAR_PATH = "taec.envs.scalar_idm.ScalarIDMVehicle"


def _pair(scenario: str) -> tuple[gym.Env, gym.Env]:
    stock = stock_env(scenario, _config())
    scalar = stock_env(scenario, {**_config(), "other_vehicles_type": SCALAR_PATH})
    for env in (stock, scalar):
        use_fast_road(env)
    return stock, scalar


def _episode(
    stock: gym.Env, scalar: gym.Env, seed: int, actions: str, **config: object
) -> tuple[int, int]:
    """Drive both to the end of one episode (``config``: an env config update, e.g. a
    shorter duration); returns ``(steps, NPC-steps compared)``."""
    options = {"config": config} if config else None
    stock.reset(seed=seed, options=options)
    scalar.reset(seed=seed, options=options)
    npcs = [v for v in _road(scalar).vehicles if type(v) is ScalarIDMVehicle]
    assert npcs, "no ScalarIDMVehicle in the road: the config did not take"
    assert not any(type(v) is ScalarIDMVehicle for v in _road(stock).vehicles)
    _assert_same(stock, scalar, f"seed {seed} reset")
    rng = np.random.default_rng(seed)
    steps = compared = 0
    while True:
        if actions == "modest":
            action = np.array([rng.uniform(-0.3, 0.6), rng.uniform(-0.05, 0.05)])
        else:
            action = rng.uniform(-1.0, 1.0, size=2)
        ra, rb = stock.step(action.copy()), scalar.step(action.copy())
        steps += 1
        _assert_same(stock, scalar, f"seed {seed} {actions} step {steps}")
        assert ra[1:4] == rb[1:4], f"seed {seed} step {steps}: reward/flags differ"
        compared += len(_road(scalar).vehicles) - 1
        if ra[2] or ra[3]:
            return steps, compared


def compare(scenario: str) -> str:
    """Stock vs scalar NPCs over two episodes of ``scenario`` (the highway's second one
    12 s: 50 cars make it the slow one); returns a summary line."""
    stock, scalar = _pair(scenario)
    short = {"duration": 12} if scenario == "highway-v0" else {}
    runs = [_episode(stock, scalar, 0, "modest"), _episode(stock, scalar, 1, "random", **short)]
    stock.close()
    scalar.close()
    return f"OK {scenario} (steps, NPC-steps) per episode: {runs}"


@pytest.mark.parametrize("scenario", SCENARIOS)
def test_scalar_idm_identical(scenario: str) -> None:
    proc = run_module("tests.test_scalar_idm", scenario)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    last = proc.stdout.strip().splitlines()[-1]
    assert last.startswith(f"OK {scenario}"), last


def test_scalar_idm_overrides_exactly_the_listed_methods() -> None:
    # A new highway-env release could rename a stock method; the rewrite must follow it.
    for name in STOCK_METHODS:
        assert name in ScalarIDMVehicle.__dict__
        assert getattr(IDMVehicle, name) is not getattr(ScalarIDMVehicle, name)
    own = {k for k, v in ScalarIDMVehicle.__dict__.items() if callable(v)}
    assert own == set(STOCK_METHODS)


if __name__ == "__main__":
    print(compare(sys.argv[1]))
