"""FastRoad simulates exactly what stock highway-env simulates, bit for bit.

Each scenario runs in its own subprocess (``python -m tests.test_fast_road SCENARIO``):
``IntersectionEnv`` edits ``IDMVehicle`` class attributes process-wide, so scenarios must
not share a process. In each, a stock env and a ``use_fast_road`` env are reset with the
same seeds and driven with the same actions over whole episodes (several in a row on
the same env instances, so the fast road must survive resets), and every vehicle's
position, heading, speed, crashed flag and lane are compared with ``np.array_equal`` at
every step, together with observations, rewards and termination flags.
"""

from __future__ import annotations

import copy
import os
import subprocess
import sys
import types
from pathlib import Path
from typing import Any

import gymnasium as gym
import highway_env  # noqa: F401  (registers the envs)
import numpy as np
import pytest
from highway_env.envs.roundabout_env import ConnectedLaneRoundaboutEnv
from highway_env.road.lane import CircularLane
from highway_env.road.regulation import RegulatedRoad
from highway_env.road.road import Road, RoadNetwork
from highway_env.vehicle.kinematics import Vehicle

from taec.envs.fast_road import FastRoad, FastRoadNetwork, make_road_fast, use_fast_road
from taec.envs.scenarios import stock_env

REPO = Path(__file__).resolve().parents[1]

SCENARIOS = ("highway-v0", "roundabout-v1", "intersection-v2")
_RAM_ACTION = {"type": "ContinuousAction", "speed_range": [0.0, 40.0]}


def _config() -> dict[str, Any]:
    return {
        "action": {"type": "ContinuousAction", "speed_range": [0.0, 15.0]},
        "observation": {"type": "Kinematics"},
        "simulation_frequency": 10,
        "policy_frequency": 10,
    }


def _make(scenario: str) -> gym.Env:
    """A fresh stock env of ``scenario`` (the roundabout with its one-line reward fix)."""
    return stock_env(scenario, _config())


def _road(env: gym.Env) -> Any:
    """The env's current ``Road``."""
    return env.unwrapped.road  # type: ignore[attr-defined]


def _state(env: gym.Env) -> dict[str, np.ndarray]:
    """Every vehicle's position [m], heading [rad], speed [m/s], crashed flag and lane."""
    vehicles = _road(env).vehicles
    return {
        "position": np.array([v.position for v in vehicles], dtype=np.float64).reshape(-1, 2),
        "heading": np.array([v.heading for v in vehicles], dtype=np.float64),
        "speed": np.array([v.speed for v in vehicles], dtype=np.float64),
        "crashed": np.array([v.crashed for v in vehicles], dtype=bool),
        "lane": np.array([repr(v.lane_index) for v in vehicles], dtype=object),
    }


def _assert_same(a: gym.Env, b: gym.Env, where: str) -> None:
    sa, sb = _state(a), _state(b)
    for key in sa:
        if not np.array_equal(sa[key], sb[key]):
            raise AssertionError(f"{where}: {key} differs\nstock={sa[key]}\nfast={sb[key]}")


def _episode(
    stock: gym.Env,
    fast: gym.Env,
    seed: int | None,
    actions: str,
    rng_seed: int,
    after_end: int = 0,
    **config: Any,
) -> tuple[int, int]:
    """Reset both (``seed``, optional config update), drive both to the episode's end.

    With ``after_end`` > 0, keep stepping that many steps past termination (highway-env
    allows it) to compare the post-crash dynamics too. Returns ``(steps, steps with a
    crashed vehicle)``.
    """
    options = {"config": config} if config else None
    obs_a, _ = stock.reset(seed=seed, options=options)
    obs_b, _ = fast.reset(seed=seed, options=options)
    assert isinstance(_road(fast), FastRoad)
    assert isinstance(_road(fast).network, FastRoadNetwork)
    assert type(_road(stock)) in (Road, RegulatedRoad)
    assert type(_road(stock).network) is RoadNetwork
    assert np.array_equal(obs_a, obs_b)
    _assert_same(stock, fast, f"seed {seed} reset")
    rng = np.random.default_rng(rng_seed)
    steps = crashed = 0
    ended = 0
    while True:
        if actions == "modest":  # normalised [accel, steer]
            action = np.array([rng.uniform(-0.3, 0.6), rng.uniform(-0.05, 0.05)])
        elif actions == "swerve":  # full throttle, drifting right
            action = np.array([rng.uniform(0.5, 1.0), rng.uniform(0.0, 0.15)])
        elif actions == "ram":  # full throttle straight on (with a 40 m/s speed range)
            action = np.array([1.0, rng.uniform(-0.05, 0.05)])
        else:
            action = rng.uniform(-1.0, 1.0, size=2)
        ra = stock.step(action.copy())
        rb = fast.step(action.copy())
        steps += 1
        where = f"seed {seed} {actions} step {steps}"
        _assert_same(stock, fast, where)
        assert np.array_equal(ra[0], rb[0]), f"{where}: observation differs"
        assert ra[1:4] == rb[1:4], f"{where}: reward/terminated/truncated differ"
        crashed += any(v.crashed for v in _road(stock).vehicles)
        if ra[2] or ra[3] or ended:
            ended += 1
            if ended > after_end:
                return steps, crashed


def compare(scenario: str, seeds: tuple[int, int] = (0, 1)) -> str:
    """Stock vs fast over several whole episodes of ``scenario``; returns a summary line.

    Raises AssertionError at the first difference. The first episode has the scenario's
    default duration; later ones (same env instances, so after resets) a shorter one on
    highway, to keep the test quick.
    """
    stock, fast = _make(scenario), _make(scenario)
    use_fast_road(fast)
    s0, s1 = seeds
    # an episode seed whose ram run crashes (on the intersection, seed 4 drives through)
    ram = s1 + (4 if scenario == "intersection-v2" else 3)
    short = {"duration": 12} if scenario == "highway-v0" else {}
    runs = [
        _episode(stock, fast, s0, "modest", 100 + s0),
        _episode(stock, fast, s1, "modest", 100 + s1, **short),  # reset, same instances
        _episode(stock, fast, None, "random", 7),  # unseeded reset: same RNG streams
        _episode(stock, fast, s1 + 1, "swerve", 8),
        _episode(stock, fast, s1 + 2, "random", 9),
        # last (the config update sticks): a fast ego that rams traffic, plus 30 steps
        # of post-crash dynamics
        _episode(stock, fast, ram, "ram", ram, after_end=30, action=_RAM_ACTION),
    ]
    # The ram episode must really crash and go on for the 30 post-crash steps, or the
    # post-crash comparison above compared nothing.
    ram_steps, ram_crashed = runs[-1]
    assert ram_crashed >= 30, f"{scenario}: the ram episode crashed on {ram_crashed} steps"
    assert ram_steps > ram_crashed
    # A fast road also survives deep copies (the hooks are rebound to the copy).
    twin = copy.deepcopy(fast.unwrapped)
    twin.reset(seed=s0)
    assert isinstance(_road(twin), FastRoad) and not isinstance(_road(stock), FastRoad)
    stock.close()
    fast.close()
    return f"OK {scenario} (steps, steps with a crash) per episode: {runs}"


def run_module(module: str, scenario: str) -> subprocess.CompletedProcess[str]:
    """``python -m module scenario`` in a fresh process (see the module docstring)."""
    env = dict(os.environ, PYTHONPATH=str(REPO), SDL_VIDEODRIVER="offscreen")
    return subprocess.run(
        [sys.executable, "-m", module, scenario],
        cwd=REPO,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )


@pytest.mark.parametrize("scenario", SCENARIOS)
def test_fast_road_identical(scenario: str) -> None:
    proc = run_module("tests.test_fast_road", scenario)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert proc.stdout.strip().splitlines()[-1].startswith(f"OK {scenario}")


def test_use_fast_road_leaves_other_envs_alone() -> None:
    fast, other = gym.make("highway-fast-v0"), gym.make("highway-fast-v0")
    use_fast_road(fast)
    use_fast_road(fast)  # idempotent
    fast.reset(seed=3)
    other.reset(seed=3)
    assert isinstance(_road(fast), FastRoad)
    assert type(_road(other)) is Road
    assert type(_road(other).network) is RoadNetwork
    assert "_reset" not in other.unwrapped.__dict__
    for _ in range(5):
        fast.step(1)
        other.step(1)
    assert np.array_equal(
        np.array([v.position for v in _road(fast).vehicles]),
        np.array([v.position for v in _road(other).vehicles]),
    )


def _network_road(env_cls: type, **config: Any) -> Road:
    """The road ``env_cls`` builds, without an env (no reset, no class-attribute edits)."""
    cfg = {"show_trajectories": False, "neighbour_vehicles_connected_lanes": True, **config}
    ns = types.SimpleNamespace(config=cfg, np_random=np.random.default_rng(0), road=None)
    builder = getattr(env_cls, "_make_road", None) or getattr(env_cls, "_create_road", None)
    assert builder is not None
    builder(ns)
    return ns.road


def _roads() -> list[Road]:
    from highway_env.envs.highway_env import HighwayEnv
    from highway_env.envs.intersection_env import IntersectionEnv

    return [
        _network_road(HighwayEnv, lanes_count=4),
        _network_road(ConnectedLaneRoundaboutEnv),
        _network_road(IntersectionEnv),
    ]


def _special_points(network: RoadNetwork) -> list[np.ndarray]:
    """Lane ends, circle centres and the points where circular coordinates wrap."""
    points = []
    for lane in network.lanes_list():
        points += [lane.position(0, 0), lane.position(lane.length, 0)]
        if isinstance(lane, CircularLane):
            points.append(np.array(lane.center, dtype=float))
            cut = lane.start_phase + np.pi
            points.append(lane.center + lane.radius * np.array([np.cos(cut), np.sin(cut)]))
    return points


def test_closest_lane_matches_stock_on_random_and_edge_points() -> None:
    rng = np.random.default_rng(0)
    for road in _roads():
        net = road.network
        fast_net = copy.deepcopy(net)
        fast_net.__class__ = FastRoadNetwork
        lanes = net.lanes_list()
        pts = np.array([lane.position(lane.length * f, 0) for lane in lanes for f in (0.3, 0.7)])
        lo, hi = pts.min(0) - 20, pts.max(0) + 20
        points = [rng.uniform(lo, hi) for _ in range(1500)] + _special_points(net)
        points += [p + rng.normal(0, 1e-9, 2) for p in _special_points(net)]
        for i, p in enumerate(points):
            p = np.asarray(p, dtype=np.float64)
            heading = [None, rng.uniform(-np.pi, np.pi), rng.uniform(-50, 50), np.pi][i % 4]
            assert fast_net.get_closest_lane_index(p, heading) == net.get_closest_lane_index(
                p, heading
            ), (p, heading)


class _Recorder(Vehicle):
    """A vehicle whose ``act`` asks the road for its neighbours on every lane."""

    log: list

    def act(self, action: Any = None) -> None:
        for lane_index in self.road.network.lanes_dict():
            self.log.append((self, lane_index, self.road.neighbour_vehicles(self, lane_index)))


def test_neighbours_and_collisions_match_stock_in_a_crowd() -> None:
    rng = np.random.default_rng(1)
    for road in _roads()[1:]:  # roundabout (connected lanes) and intersection
        make_road_fast(road)
        lanes = road.network.lanes_list()
        log: list = []
        for _ in range(60):  # crowded: many near-ties and overlaps
            lane = lanes[rng.integers(len(lanes))]
            pos = lane.position(rng.uniform(-6, lane.length + 6), rng.normal(0, 2))
            v = _Recorder(road, pos, rng.uniform(-np.pi, np.pi), rng.uniform(0, 10))
            v.log = log
            road.vehicles.append(v)
        road.vehicles.append(road.vehicles[5])  # a duplicate entry, as a stress case
        road.act()  # fast neighbour search, recorded
        found = 0
        for v, lane_index, (front, rear) in log:  # stock search, same positions
            stock_front, stock_rear = Road.neighbour_vehicles(road, v, lane_index)
            assert front is stock_front and rear is stock_rear, (lane_index, v)
            found += (front is not None) + (rear is not None)
        assert found > len(log) // 4
        twin = copy.deepcopy(road)
        road.step(0.1)
        Road.step(twin, 0.1)
        for a, b in zip(road.vehicles, twin.vehicles, strict=True):
            assert np.array_equal(a.position, b.position) and a.crashed == b.crashed
            assert (a.impact is None) == (b.impact is None)
            assert a.impact is None or np.array_equal(a.impact, b.impact)
        assert any(v.crashed for v in road.vehicles)


if __name__ == "__main__":
    print(compare(sys.argv[1]))
