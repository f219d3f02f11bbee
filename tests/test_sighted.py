"""The careful driver held to the learners' information (taec.envs.sighted): what it
hides, it hides from the driver's decision only.

The checks run in a fresh process (``python -m tests.test_sighted``): highway-env's
intersection changes IDMVehicle class attributes process-wide.
"""

from __future__ import annotations

import json
import math
import sys
from typing import Any

import numpy as np

from taec.envs import sighted as s
from tests.helpers import REPO, json_from_module


def _checks() -> dict[str, Any]:
    """Drive the intersection with the careful driver and, at each step, ask the blind
    variants too; returns what the tests assert on."""
    from taec.envs.scenarios import make_scenario
    from taec.envs.scripted import careful_driver
    from taec.params import load_params

    p = load_params(REPO / "params.yaml")
    env, base = make_scenario("intersection", p), careful_driver("intersection")
    blind = s.sighted_driver("intersection")
    in_view = s.SightedDriver(base, view=True, plans=True)
    out: dict[str, Any] = {
        "road_kept": True,
        "held_kept": True,
        "max_branches": 0,
        "same_when_all_in_view": [],
        "hidden_seen": 0,
    }
    env.reset(seed=3)
    rules = env.rules
    assert rules is not None
    for _ in range(120):
        vehicles = list(env.inner.road.vehicles)
        out["hidden_seen"] += not all(v is env.ego or s.in_view(env, v) for v in vehicles)
        # with a view that holds every car, "in view" must be the careful driver itself
        square, s.in_view = s.in_view, lambda env, v: True
        try:
            same = bool(np.array_equal(base(env), in_view(env)))
        finally:
            s.in_view = square
        out["same_when_all_in_view"].append(same)
        held = dict(rules.held)
        blind(env)
        out["road_kept"] &= env.inner.road.vehicles == vehicles
        out["held_kept"] &= all(rules.held.get(v) == h for v, h in held.items() if v is not env.ego)
        # the blind snapshot: how many lanes a car that has not reached its junction is on
        snap = rules._snap
        assert snap is not None
        lanes: dict[int, set[Any]] = {}
        for lane, entries in snap.on_lane.items():
            for k, _ in entries:
                lanes.setdefault(k, set()).add(lane)
        planned = {k: {lane for lane, _ in path} for k, path in snap.paths.items()}
        extra = [len(lanes[k] - planned.get(k, set())) for k in lanes]
        out["max_branches"] = max(out["max_branches"], max(extra, default=0))
        _, _, term, trunc, _ = env.step(base(env))
        if term or trunc:
            break
    return out


def _highway_checks() -> dict[str, Any]:
    """The highway has no rules installed: the driver brings its own and drives on them.
    Returns 30 steps' actions and how many cars were out of view at the end."""
    from taec.envs.scenarios import make_scenario
    from taec.params import load_params

    env = make_scenario("highway", load_params(REPO / "params.yaml"))
    driver = s.sighted_driver("highway")
    env.reset(seed=0)
    actions = []
    for _ in range(30):
        actions.append(driver(env).tolist())
        env.step(np.array(actions[-1], dtype=np.float32))
    hidden = sum(not s.in_view(env, v) for v in env.inner.road.vehicles)
    return {"actions": actions, "hidden": hidden}


def test_in_view_is_the_bev_square_turned_with_the_ego() -> None:
    class Car:
        def __init__(self, x: float, y: float, heading: float = 0.0) -> None:
            self.position, self.heading = np.array([x, y]), heading

    class Spec:
        view_m, ego_ahead_fraction = 40.0, 0.5

    class Env:
        ego, bev_spec = Car(0.0, 0.0, math.pi / 2), Spec()  # facing +y

    assert s.in_view(Env(), Car(0.0, 19.0))  # 19 m ahead
    assert not s.in_view(Env(), Car(0.0, 21.0))  # 21 m ahead: past the top edge
    assert s.in_view(Env(), Car(-19.0, -19.0))  # a corner
    assert not s.in_view(Env(), Car(21.0, 0.0))  # 21 m to the side


def test_the_blind_drivers_hide_from_the_decision_only() -> None:
    out = json_from_module("tests.test_sighted")
    assert out["road_kept"] and out["held_kept"]
    # with every car in view, "in view" is the careful driver itself
    assert out["same_when_all_in_view"] and all(out["same_when_all_in_view"])
    assert out["hidden_seen"] > 0  # and with the BEV's square, cars were out of view
    # without plans, some car waits on a branch its route does not take
    assert out["max_branches"] >= 1


def test_the_sighted_driver_drives_the_highway_on_its_own_rules() -> None:
    out = json_from_module("tests.test_sighted", "highway")
    actions = np.array(out["actions"])
    assert actions.shape == (30, 2) and np.all(np.abs(actions) <= 1.0)
    assert np.any(actions[:, 0] != actions[0, 0])  # it decides, not a constant
    assert out["hidden"] > 10  # most of the highway's cars are outside the square


if __name__ == "__main__":
    print(json.dumps(_highway_checks() if sys.argv[1:] == ["highway"] else _checks()))
