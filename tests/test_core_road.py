"""The traffic core (taec.envs.core_road) gives the reference's trajectories bit for bit.

Each scenario's episodes run in a fresh process (``python -m taec.envs.core_check``):
highway-env's intersection edits IDMVehicle class attributes process-wide. The full
check (100 seeds per scenario and policy) is in the issue-45 note; here a few seeds of
each keep it honest in CI.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import numba
import numpy as np
import pytest
import yaml
from highway_env.vehicle.objects import Obstacle

from taec.envs import core_kernels as K
from taec.envs.core_check import Divergence, _first_difference
from taec.envs.core_road import CoreRoad, _power_replay, lane_table
from taec.envs.scenarios import make_scenario
from taec.params import load_params
from tests.helpers import REPO


def _check(scenario: str, policy: str, seeds: int, params: Path | None = None) -> dict[str, Any]:
    env = dict(os.environ, PYTHONPATH=str(REPO))
    extra = ["--params", str(params)] if params is not None else []
    proc = subprocess.run(
        [sys.executable, "-m", "taec.envs.core_check", scenario, "--policy", policy,
         "--seeds", str(seeds), *extra],
        cwd=REPO, env=env, capture_output=True, text=True, timeout=600,
    )  # fmt: skip
    assert proc.returncode in (0, 1), proc.stderr[-3000:]
    return dict(json.loads(proc.stdout.strip().splitlines()[-1]))


@pytest.mark.parametrize("policy", ["zero", "careful", "skill"])
def test_highway_episodes_are_the_reference_bit_for_bit(policy: str) -> None:
    out = _check("highway", policy, 3)
    assert out["identical"] == out["episodes"] == 3, out["divergences"]
    assert out["max_position_error_m"] == 0.0
    assert out["core_steps"] == out["steps"] > 0  # every step ran on the core


def test_stock_idm_traffic_runs_on_the_core_too(tmp_path: Path) -> None:
    # scenarios.stock_traffic: highway-env's own IDMVehicle (np.clip, reversing allowed)
    raw = yaml.safe_load((REPO / "params.yaml").read_text())
    raw["scenarios"]["stock_traffic"] = True
    (tmp_path / "params.yaml").write_text(yaml.safe_dump(raw))
    out = _check("highway", "careful", 2, tmp_path / "params.yaml")
    assert out["identical"] == out["episodes"] == 2, out["divergences"]
    assert out["core_steps"] == out["steps"] > 0


@pytest.mark.parametrize("scenario", ["roundabout", "intersection"])
def test_rule_scenarios_fall_back_to_the_reference(scenario: str) -> None:
    # Their NPCs follow taec.envs.traffic's rules, which the kernels do not have yet.
    out = _check(scenario, "careful", 2)
    assert out["identical"] == out["episodes"] == 2, out["divergences"]
    assert out["core_steps"] == 0 < out["steps"]


def _bits_equal(a: np.ndarray, b: np.ndarray) -> bool:
    return bool(np.array_equal(a.view(np.int64), b.view(np.int64)))


@numba.njit
def _numba_functions(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    out = np.empty((5, x.shape[0]))
    for i in range(x.shape[0]):
        out[0, i] = np.cos(x[i])
        out[1, i] = np.sin(x[i])
        out[2, i] = np.sqrt(abs(x[i]))
        out[3, i] = (x[i] + np.pi) % (2 * np.pi)
        out[4, i] = x[i] * y[i] + x[i] / y[i]
    return out


def test_the_kernels_only_use_functions_numba_computes_as_numpy_does() -> None:
    # The kernels' one assumption (taec.envs.core_kernels' docstring): cos, sin, sqrt,
    # % and the four operations give NumPy's scalar bits; power(r, 2) is r * r.
    rng = np.random.default_rng(0)
    x = rng.uniform(-40.0, 40.0, 20_000)
    y = rng.uniform(0.5, 30.0, 20_000)
    got = _numba_functions(x, y)
    want = [
        [np.cos(float(a)) for a in x],
        [np.sin(float(a)) for a in x],
        [np.sqrt(abs(float(a))) for a in x],
        [(float(a) + np.pi) % (2 * np.pi) for a in x],
        [float(a) * float(b) + float(a) / float(b) for a, b in zip(x, y, strict=True)],
    ]
    for row, ref in zip(got, want, strict=True):
        assert _bits_equal(row, np.array(ref, dtype=np.float64))
    assert _bits_equal(np.array([np.power(float(a), 2) for a in x]), x * x)


def test_vectorised_numpy_gives_the_scalar_calls_bits() -> None:
    # What the core computes outside the kernels, over every car at once.
    rng = np.random.default_rng(1)
    x = rng.uniform(-1.0, 1.0, 5_000)
    e = rng.uniform(3.5, 4.5, 5_000)
    for f in (np.arcsin, np.arctan, np.tan):
        assert _bits_equal(f(x), np.array([f(float(a)) for a in x]))
    base = np.abs(x) * 3
    assert _bits_equal(
        np.power(base, e),
        np.array([np.power(float(a), float(b)) for a, b in zip(base, e, strict=True)]),
    )


def test_power_replay_ends_with_numpys_powers() -> None:
    calls = []

    def run(rec: np.ndarray, st: np.ndarray) -> float:
        calls.append(1)
        # a branch on a power, as MOBIL branches on IDM accelerations
        a = K._power(1.7, 3.9, rec, st)
        return K._power(a, 4.1, rec, st) if a > 7.0 else a

    out, _ = _power_replay(run, np.zeros((1, 3)))  # a record too small: it grows
    assert out == np.power(np.power(1.7, 3.9), 4.1)
    assert 2 <= len(calls) <= 4


def _params() -> Any:
    return load_params(REPO / "params.yaml")


def test_the_highway_runs_on_the_core_and_an_obstacle_sends_it_back() -> None:
    env = make_scenario("highway", _params())
    env.reset(seed=3)
    road = env.inner.road
    assert isinstance(road, CoreRoad)
    for _ in range(3):
        env.step(np.zeros(2, dtype=np.float32))
    assert (road.core_steps["act_core"], road.core_steps["step_core"]) == (3, 3)
    assert "act_fallback" not in road.core_steps
    lane = road.network.get_lane(env.ego.lane_index)
    s = lane.local_coordinates(env.ego.position)[0]
    road.objects.append(Obstacle(road, lane.position(s + 200.0, 0.0)))
    env.step(np.zeros(2, dtype=np.float32))
    assert road.core_steps["step_fallback"] == 1  # objects are not in the kernels


def test_lane_table_covers_straight_lanes_only() -> None:
    env = make_scenario("highway", _params())
    env.reset(seed=0)
    table = lane_table(env.inner.road)
    assert table is not None
    assert table.table.shape == (4, len(K.LANE_FIELDS))
    left, right = K.LANE_FIELDS.index("left"), K.LANE_FIELDS.index("right")
    assert table.table[:, left].tolist() == [-1, 0, 1, 2]
    assert table.table[:, right].tolist() == [1, 2, 3, -1]


def test_a_divergence_names_step_vehicle_and_quantity() -> None:
    ref = [(0.0, 1.0, 0.0, 10.0, ("0", "1", 0), False)]
    fast = [(0.0, 1.0 + 1e-12, 0.0, 10.0, ("0", "1", 0), False)]
    d, ok, err = _first_difference(7, ref, fast, 1e-9)
    assert d == Divergence(7, 0, "y", "1.0", repr(1.0 + 1e-12))
    assert ok and math.isclose(err, 1e-12, rel_tol=1e-3)
    far = [(0.0, 1.1, 0.0, 10.0, ("0", "1", 1), False)]
    d, ok, _ = _first_difference(7, ref, far, 1e-9)
    assert d is not None and not ok and "step 7, vehicle 0, y" in str(d)


def _pair() -> tuple[Any, Any]:
    p = _params()
    ref = make_scenario(
        "highway",
        p.model_copy(
            update={"scenarios": p.scenarios.model_copy(update={"sim_core": "reference"})}
        ),
    )
    return ref, make_scenario("highway", p)


def test_lane_ends_and_crashes_take_the_stock_branches_bit_for_bit() -> None:
    # follow_road at a lane's end, a car driven into another (the stock collision
    # check, impacts, then a crashed car's braking): branches the episodes rarely take
    ref, fast = _pair()
    states = []
    for env in (ref, fast):
        env.reset(seed=5)
        road = env.inner.road
        cars = [v for v in road.vehicles if v is not env.ego]
        lane = road.network.get_lane(cars[0].lane_index)
        cars[0].position = lane.position(lane.length - 3.0, 0.0)  # past the end soon
        cars[2].position = cars[1].position + np.array([3.0, 0.3])  # overlapping
        trace = []
        for _ in range(30):
            env.step(np.zeros(2, dtype=np.float32))
            trace.append(
                [(*v.position, v.heading, v.speed, v.crashed, v.lane_index) for v in road.vehicles]
            )
        states.append(trace)
    assert states[0] == states[1]
    events = fast.inner.road.core_steps
    assert events["follow_road"] > 0 and events["stock_collision_checks"] > 0
    assert events["step_core"] == 30
    assert any(v.crashed for v in fast.inner.road.vehicles)
