"""Fair traffic (taec.envs.traffic) and the route corridor, measured in fresh processes.

Each scenario runs in its own process (tests/traffic_checks.py): highway-env's
intersection changes IDMVehicle class attributes process-wide.
"""

from __future__ import annotations

from typing import Any

import pytest

from taec.envs.route import MAX_JUMP_M
from tests.helpers import json_from_module


def _checks(name: str, what: str) -> dict[str, Any]:
    return json_from_module("tests.traffic_checks", name, what)


@pytest.mark.parametrize("name", ["highway", "roundabout", "intersection"])
def test_no_npc_drives_backwards_with_the_ego_stopped(name: str) -> None:
    # 10 to 50 episodes per scenario (traffic_checks.run), the ego braking to a standstill.
    assert _checks(name, "reverse")["min_npc_speed"] >= 0.0


def test_intersection_spawns_stock_cars_per_second() -> None:
    ours = _checks("intersection", "rate")["ours_cars_per_s"]
    stock = _checks("intersection", "stock_rate")["stock_cars_per_s"]
    assert stock > 0.2
    assert abs(ours / stock - 1.0) <= 0.15, (ours, stock)


def test_zero_control_at_the_intersection_leaves_the_route() -> None:
    out = _checks("intersection", "zero")["zero_control"]
    ends = [t for t, _ in out]
    assert ends.count("off_road") >= 4, out
    # straight on earns the 20 m approach and a few metres of the turn: under 30 %
    assert all(c <= 0.3 for _, c in out), out


@pytest.mark.parametrize("name", ["roundabout", "intersection"])
def test_rules_give_the_same_episode_on_the_fast_road(name: str) -> None:
    assert _checks(name, "fast")["fast_road_identical"]


def test_roundabout_route_is_smooth_and_on_the_outer_ring() -> None:
    out = _checks("roundabout", "route")
    assert out["max_jump_m"] <= MAX_JUMP_M
    ring = [lane for lane in out["lanes"] if lane[0] in ("se", "ex", "ee")]
    assert ring and all(lane[2] == "1" for lane in ring), out["lanes"]


@pytest.mark.parametrize("name", ["roundabout", "intersection"])
def test_careful_driver_finishes(name: str) -> None:
    # 100 of 100 seeds on the roundabout and 98 at the intersection (docs/measured)
    out = _checks(name, "careful")["careful"]
    assert out.count("success") >= 9, out
