"""Routes and progress on known geometry; reward terms on known signals."""

from __future__ import annotations

import math

import numpy as np
import pytest
from highway_env.road.lane import CircularLane, StraightLane
from highway_env.road.road import RoadNetwork

from taec.envs.reward import StepSignals, reward_terms
from taec.envs.route import RouteTracker, build_route
from taec.params import RewardParams


def _network() -> RoadNetwork:
    net = RoadNetwork()
    net.add_lane("a", "b", StraightLane([0.0, 0.0], [100.0, 0.0]))
    # A quarter circle of radius 20 m turning towards +y, then a straight exit.
    net.add_lane("b", "c", CircularLane([100.0, 20.0], 20.0, -math.pi / 2, 0.0, clockwise=True))
    net.add_lane("c", "d", StraightLane([120.0, 20.0], [120.0, 120.0]))
    return net


def test_route_length_is_the_sum_of_lane_pieces() -> None:
    r = build_route(_network(), ("a", "b", 0), 30.0, ["c", "d"], 25.0)
    expected = 70.0 + 20.0 * math.pi / 2 + 25.0
    assert r.length == pytest.approx(expected, abs=0.02)
    np.testing.assert_allclose(r.points[0], [30.0, 0.0])
    np.testing.assert_allclose(r.points[-1], [120.0, 45.0], atol=1e-9)


def test_progress_along_a_known_drive() -> None:
    r = build_route(_network(), ("a", "b", 0), 0.0, ["c", "d"], 50.0)
    tr = RouteTracker(r)
    assert tr.reset(np.array([0.0, 0.0])) == pytest.approx(0.0)
    # 2 m to the side of the lane does not change progress.
    for x in np.arange(0.0, 100.0, 5.0):
        assert tr.update(np.array([x, 2.0])) == pytest.approx(x, abs=1e-9)
    # Half-way round the bend: arc length pi/4 * 20.
    p = np.array([100.0 + 20 * math.sin(math.pi / 4), 20.0 - 20 * math.cos(math.pi / 4)])
    assert tr.update(p) == pytest.approx(100.0 + 5 * math.pi, abs=0.05)
    for y in np.arange(20.0, 61.0, 2.0):
        tr.update(np.array([120.0, y]))
    assert tr.progress_m == pytest.approx(100 + 10 * math.pi + 40, abs=0.05)
    assert tr.completion() == pytest.approx(tr.progress_m / r.length)


def test_progress_is_monotone_and_does_not_jump() -> None:
    r = build_route(_network(), ("a", "b", 0), 0.0, ["c", "d"], 50.0)
    tr = RouteTracker(r)
    tr.reset(np.array([0.0, 0.0]))
    for x in np.arange(0.0, 41.0, 2.0):
        tr.update(np.array([x, 0.0]))
    assert tr.update(np.array([38.0, 0.0])) == pytest.approx(40.0)  # reversing keeps it
    # A point near the route's end is outside the search window: no jump.
    assert tr.update(np.array([120.0, 70.0])) < 70.0


def _sig(**kw: float | str | None) -> StepSignals:
    base = dict(
        progress_delta_m=1.0,
        lateral_offset_m=0.0,
        lane_width_m=4.0,
        speed_mps=10.0,
        speed_max_mps=15.0,
        heading_error_rad=0.0,
        jerk_mps3=0.0,
        termination=None,
    )
    base.update(kw)
    return StepSignals(**base)  # type: ignore[arg-type]


def test_reward_terms_on_known_signals() -> None:
    w = RewardParams()
    t = reward_terms(_sig(), w)
    assert t["driving"] == pytest.approx(0.2)
    assert t["speed"] == pytest.approx(0.05 * 10 / 15)
    assert t["low_speed"] == 0.0 and t["heading"] == 0.0
    assert t["jerk"] == pytest.approx(0.03)
    t = reward_terms(
        _sig(lateral_offset_m=2.0, speed_mps=2.0, heading_error_rad=-0.2, jerk_mps3=100.0), w
    )
    assert t["driving"] == pytest.approx(0.2 * 0.75)
    assert t["low_speed"] == pytest.approx(-0.04)
    assert t["heading"] == pytest.approx(-0.03)
    assert t["jerk"] == pytest.approx(0.03 - 0.6 * math.tanh(1.0))
    # issue 20, planted bug 6: the lateral factor is clipped to [0, 1]. Two lane widths
    # off (8 m on a 4 m lane, factor 1 - 0.5 * 2 = 0) and beyond, progress earns nothing,
    # never a penalty; on the route, a step backwards (negative progress) costs.
    for lateral in (8.0, 10.0, -30.0):
        assert reward_terms(_sig(lateral_offset_m=lateral), w)["driving"] == 0.0
    assert reward_terms(_sig(progress_delta_m=-1.0), w)["driving"] == pytest.approx(-0.2)


@pytest.mark.parametrize(
    ("cause", "value"), [("success", 10.0), ("crash", -4.0), ("off_road", -5.0), ("timeout", -5.0)]
)
def test_termination_replaces_the_step_terms(cause: str, value: float) -> None:
    t = reward_terms(_sig(termination=cause), RewardParams())
    assert t["termination"] == value
    assert sum(t.values()) == value
    t2 = reward_terms(_sig(termination=cause), RewardParams(terminal_replaces_step=False))
    # by hand, _sig()'s step terms: driving 0.2 x 1 m x factor 1, speed 0.05 x 10/15,
    # no low-speed penalty (10 >= 4 m/s), no heading error, jerk bonus 0.03 - 0.6 tanh(0)
    step = 0.2 + 0.05 * 10.0 / 15.0 + 0.03
    assert sum(t2.values()) == pytest.approx(value + step)


def test_unknown_termination_is_refused() -> None:
    with pytest.raises(ValueError, match="unknown termination"):
        reward_terms(_sig(termination="teleported"), RewardParams())
