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


def _gap_network(lane_m: float = 50.0, gap_xy: tuple[float, float] = (6.0, 0.0)) -> RoadNetwork:
    """Two straight lanes along +x that do not meet: the second starts ``gap_xy`` [m] after
    the first one's end (as the roundabout's entries end ~6 m short of the ring)."""
    gx, gy = gap_xy
    net = RoadNetwork()
    net.add_lane("a", "b", StraightLane([0.0, 0.0], [lane_m, 0.0]))
    net.add_lane("b", "c", StraightLane([lane_m + gx, gy], [2 * lane_m + gx, gy]))
    return net


def test_route_ends_at_the_lane_end_without_an_end_position_and_never_repeats_a_point() -> None:
    r = build_route(_network(), ("a", "b", 0), 0.0, ["c", "d"], None)
    np.testing.assert_allclose(r.points[-1], [120.0, 120.0], atol=1e-9)
    assert r.length == pytest.approx(100.0 + 10.0 * math.pi + 100.0, abs=0.02)
    steps = np.diff(r.s)
    assert steps.min() > 1e-9 and steps.max() <= 0.5  # the lanes' shared ends appear once
    np.testing.assert_allclose(steps, np.hypot(*np.diff(r.points, axis=0).T))
    assert r.lanes == (("a", "b", 0), ("b", "c", 0), ("c", "d", 0))


def test_route_takes_the_lane_that_continues_the_previous_one() -> None:
    net = RoadNetwork()
    net.add_lane("a", "b", StraightLane([0.0, 4.0], [100.0, 4.0]))
    net.add_lane("b", "c", StraightLane([100.0, 0.0], [200.0, 0.0]))  # lane 0: 4 m aside
    net.add_lane("b", "c", StraightLane([100.0, 4.0], [200.0, 4.0]))  # lane 1: continues
    net.add_lane("b", "c", StraightLane([100.0, 8.0], [200.0, 8.0]))
    r = build_route(net, ("a", "b", 0), 0.0, ["c"], None)
    assert r.lanes == (("a", "b", 0), ("b", "c", 1))
    np.testing.assert_allclose(r.points[:, 1], 4.0)
    assert r.length == pytest.approx(200.0)


def test_a_gap_between_collinear_lanes_is_bridged_straight() -> None:
    # lanes 0..50 and 56..106 on y = 0: 4 m of each is replaced by a Hermite blend from
    # (46, 0) to (60, 0) whose tangents equal the chord, i.e. the straight segment
    r = build_route(_gap_network(), ("a", "b", 0), 0.0, ["c"], None)
    np.testing.assert_allclose(r.points[:, 1], 0.0, atol=1e-12)
    assert r.length == pytest.approx(106.0, abs=1e-9)
    assert np.all(np.diff(r.points[:, 0]) > 0) and np.diff(r.s).max() <= 0.5
    np.testing.assert_allclose(r.points[[0, -1]], [[0.0, 0.0], [106.0, 0.0]], atol=1e-12)


def test_a_lateral_gap_is_bridged_smoothly_through_the_hermite_midpoint() -> None:
    # second lane 6 m on and 2 m aside: the blend runs from (46, 0) to (60, 2) with both
    # tangents along +x, so it rises monotonically and passes through the midpoint (53, 1)
    r = build_route(_gap_network(gap_xy=(6.0, 2.0)), ("a", "b", 0), 0.0, ["c"], None)
    y = r.points[:, 1]
    assert np.all(np.diff(y) >= -1e-12) and y.min() >= -1e-12 and y.max() <= 2.0 + 1e-12
    np.testing.assert_allclose(y[r.points[:, 0] <= 46.0], 0.0, atol=1e-12)  # a kept up to 46
    np.testing.assert_allclose(y[r.points[:, 0] >= 60.0], 2.0, atol=1e-12)  # b kept from 60
    assert r.distance(np.array([[53.0, 1.0]]), 0.0, r.length)[0] < 1e-3
    # the joints are smooth: the blend leaves and meets the lanes along +x (by hand, the
    # first 0.2 m step rises ~0.0012 m: 0.006 rad), and is steepest at its middle, where
    # dy/du = 3 and dx/du = 21 - chord / 2 = 13.93: atan(3 / 13.93) = 0.2124 rad
    heading = np.arctan2(*np.diff(r.points, axis=0).T[::-1])
    bridge = np.flatnonzero(np.abs(heading) > 1e-9)
    assert r.points[bridge[0], 0] == pytest.approx(46.0) and r.points[
        bridge[-1] + 1, 0
    ] == pytest.approx(60.0)
    assert abs(heading[bridge[0]]) < 0.01 and abs(heading[bridge[-1]]) < 0.01
    assert np.abs(heading).max() == pytest.approx(0.2124, abs=0.003)
    assert np.diff(r.s).max() <= 0.5


def test_a_bridge_trims_at_most_half_of_a_short_lane() -> None:
    # 6 m lanes with a 6 m gap: each gives up 3 m (half), not the usual 4
    r = build_route(_gap_network(lane_m=6.0), ("a", "b", 0), 0.0, ["c"], None)
    np.testing.assert_allclose(r.points[[0, -1]], [[0.0, 0.0], [18.0, 0.0]], atol=1e-12)
    assert r.length == pytest.approx(18.0, abs=1e-9)
    # a is sampled every 0.4 m and cut at its first sample >= 3 m from its end (3.2); b at
    # its first sample >= 3 m from its start (12 + 3.2); the 12 m blend is sampled 0.2 m apart
    x = r.points[:, 0]
    np.testing.assert_allclose(x[:10], [*np.arange(0.0, 3.3, 0.4), 3.4], atol=1e-9)
    np.testing.assert_allclose(
        x[-8:], [15.0, 15.2, 15.6, 16.0, 16.4, 16.8, 17.2, 17.6, 18.0][-8:], atol=1e-9
    )


def test_route_errors_name_the_problem() -> None:
    with pytest.raises(ValueError, match=r"route lane \('a', 'b', 0\): end 100.0 m is not after"):
        build_route(_network(), ("a", "b", 0), 120.0, ["c", "d"], 50.0)
    with pytest.raises(ValueError, match=r"route lane \('c', 'd', 0\): end 0.0 m"):
        build_route(_network(), ("a", "b", 0), 0.0, ["c", "d"], 0.0)
    # sampled every 1 m, lanes' points lie 0.8 m apart: more than MAX_JUMP_M
    with pytest.raises(
        ValueError, match=r"does not connect: a 0.80 m jump at point \d+ \(at most 0.5 m\)"
    ):
        build_route(_network(), ("a", "b", 0), 0.0, ["c", "d"], 50.0, step_m=1.0)


def test_route_distance_is_to_the_segments_inside_the_window() -> None:
    r = build_route(_network(), ("a", "b", 0), 0.0, ["c", "d"], 50.0)
    xy = np.array([[25.0, 4.0], [25.0, -3.0], [-3.0, 4.0], [100.0, 20.0]])
    d = r.distance(xy, 0.0, r.length)
    assert d.shape == (4,)
    # beside the first lane; before its start (to the origin: a 3-4-5 triangle); the
    # bend's centre, 20 m from every point of the arc
    np.testing.assert_allclose(d, [4.0, 3.0, 5.0, 20.0], atol=1e-3)
    # only the route between 60 and 90 m counts: (25, 4) is ~35 m from its start
    far = r.distance(xy[:1], 60.0, 90.0)[0]
    assert far == pytest.approx(math.hypot(35.0, 4.0), abs=0.5)


def test_tracker_counts_progress_only_inside_the_corridor_and_the_window() -> None:
    r = build_route(_network(), ("a", "b", 0), 0.0, ["c", "d"], 50.0)
    tr = RouteTracker(r, corridor_m=4.0, window_back_m=5.0, window_ahead_m=25.0)
    tr.reset(np.array([0.0, 0.0]))
    assert tr.update(np.array([10.0, 5.0])) == 0.0  # 5 m off: outside the corridor
    assert tr.lateral_m == pytest.approx(5.0) and not tr.in_corridor
    assert tr.update(np.array([10.0, 3.5])) == pytest.approx(10.0)
    assert tr.in_corridor and tr.heading_rad == pytest.approx(0.0)
    # 28 m ahead of 10 m is outside the 25 m look-ahead: progress stops at its edge
    assert 35.0 <= tr.update(np.array([38.0, 0.0])) < 35.5
    # drive on, round the bend and up the exit straight (heading +y)
    for x in np.arange(40.0, 100.0, 2.0):
        tr.update(np.array([x, 0.0]))
    for a in np.linspace(0.0, math.pi / 2, 10):
        tr.update(np.array([100.0 + 20.0 * math.sin(a), 20.0 - 20.0 * math.cos(a)]))
    for y in np.arange(20.0, 70.0, 2.0):
        tr.update(np.array([120.0, y]))
    assert tr.heading_rad == pytest.approx(math.pi / 2)
    # past the end: progress stops at the route's length, completion at 1
    tr.update(np.array([120.0, 72.0]))  # 2 m beyond the end, inside the corridor
    assert tr.progress_m == pytest.approx(r.length) and tr.completion() == 1.0


def test_completion_with_a_goal_tolerance() -> None:
    r = build_route(_gap_network(), ("a", "b", 0), 0.0, ["c"], None)  # 106 m, straight
    tr = RouteTracker(r)
    tr.reset(np.array([0.0, 0.0]))
    for x in np.arange(0.0, 51.0, 1.0):
        tr.update(np.array([x, 0.0]))
    assert tr.completion() == pytest.approx(50.0 / 106.0)
    assert tr.completion(goal_tolerance_m=6.0) == pytest.approx(0.5)
    assert tr.completion(goal_tolerance_m=106.0) == 1.0  # a goal at the start is reached
    for x in np.arange(51.0, 103.0, 1.0):
        tr.update(np.array([x, 0.0]))
    assert tr.completion(goal_tolerance_m=6.0) == 1.0  # within 6 m of the end: done
    assert tr.completion() < 1.0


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


def test_reward_boundaries_and_signs_by_hand() -> None:
    w = RewardParams()
    t = reward_terms(_sig(), w)
    # a non-terminal step: no termination term; the sum of the hand-computed terms
    assert t["termination"] == 0.0
    assert sum(t.values()) == pytest.approx(0.2 + 0.05 * 10.0 / 15.0 + 0.03)
    # the low-speed penalty applies strictly below 4 m/s
    assert reward_terms(_sig(speed_mps=4.0), w)["low_speed"] == 0.0
    assert reward_terms(_sig(speed_mps=3.99), w)["low_speed"] == pytest.approx(-0.04)
    # braking jerk costs as much as accelerating jerk: 0.03 - 0.6 tanh(100 / 100)
    for jerk in (100.0, -100.0):
        assert reward_terms(_sig(jerk_mps3=jerk), w)["jerk"] == pytest.approx(
            0.03 - 0.6 * math.tanh(1.0)
        )
    # heading errors either way cost the same: -0.15 x 0.2 rad
    for err in (0.2, -0.2):
        assert reward_terms(_sig(heading_error_rad=err), w)["heading"] == pytest.approx(-0.03)
    # the lateral factor 1 - 0.5 x 3 / 4 = 0.625 left or right of the centre line
    for lat in (3.0, -3.0):
        assert reward_terms(_sig(lateral_offset_m=lat), w)["driving"] == pytest.approx(0.2 * 0.625)
    # at top speed the speed term is its full weight
    assert reward_terms(_sig(speed_mps=15.0), w)["speed"] == pytest.approx(0.05)


# Cases written for the survivors of `make mutate` (docs/measured/mutation/): each pins a
# boundary or a choice that the tests above left free.


def test_route_distance_at_the_ends_of_its_window() -> None:
    r = build_route(_network(), ("a", "b", 0), 0.0, ["c", "d"], 50.0)
    # past the window's last point (the first route point at or beyond 90 m) the distance
    # is to that point, not to the line through its segment
    last = r.points[np.searchsorted(r.s, 90.0)]
    assert last[0] == pytest.approx(90.0, abs=0.4)
    assert r.distance(np.array([[95.0, 0.0]]), 60.0, 90.0)[0] == pytest.approx(95.0 - last[0])
    # a window reaching past the route's end ends at its end point (120, 70)
    beyond = np.array([[120.0, 73.0], [123.0, 70.0]])
    np.testing.assert_allclose(r.distance(beyond, r.length - 5.0, r.length + 10.0), [3.0, 3.0])
    # a window before the start measures to the first segment; one inside a single
    # segment (10.0..10.4 m) measures to that segment only
    assert r.distance(np.array([[-3.0, 4.0]]), -10.0, -5.0)[0] == pytest.approx(5.0)
    assert r.distance(np.array([[30.0, 0.0]]), 10.1, 10.2)[0] == pytest.approx(19.6)


def test_route_continues_on_the_lane_that_starts_where_the_last_one_ends() -> None:
    # after a lane ending at (100, 4): lanes starting 1.5 m to either side, one starting a
    # metre early on the same line (it passes through the end point), and the one that
    # starts exactly there (lane 2)
    net = RoadNetwork()
    net.add_lane("a", "b", StraightLane([0.0, 4.0], [100.0, 4.0]))
    net.add_lane("b", "c", StraightLane([99.0, 4.0], [200.0, 4.0]))
    net.add_lane("b", "c", StraightLane([100.0, 2.5], [200.0, 2.5]))
    net.add_lane("b", "c", StraightLane([100.0, 4.0], [200.0, 4.0]))
    net.add_lane("b", "c", StraightLane([100.0, 5.5], [200.0, 5.5]))
    r = build_route(net, ("a", "b", 0), 0.0, ["c"], None)
    assert r.lanes == (("a", "b", 0), ("b", "c", 2))


def test_route_samples_each_lane_piece_evenly_from_its_start() -> None:
    # 30..100 m of the first lane: ceil(70 / 0.4) = 175 steps of exactly 0.4 m
    r = build_route(_network(), ("a", "b", 0), 30.0, ["c", "d"], 25.0)
    first = r.points[:, 1] == 0.0
    np.testing.assert_allclose(r.points[first, 0], np.linspace(30.0, 100.0, 176))
    # a piece shorter than one step is its two ends
    short = build_route(_network(), ("a", "b", 0), 99.7, [], None)
    np.testing.assert_allclose(short.points, [[99.7, 0.0], [100.0, 0.0]])


def test_lanes_half_a_metre_apart_are_joined_without_a_bridge() -> None:
    # a gap of exactly MAX_JUMP_M is a step of the route, not a gap to blend
    r = build_route(_gap_network(gap_xy=(0.5, 0.0)), ("a", "b", 0), 0.0, ["c"], None)
    x = r.points[:, 0]
    np.testing.assert_allclose(x[x <= 50.0], np.linspace(0.0, 50.0, 126))
    np.testing.assert_allclose(x[x >= 50.5], np.linspace(50.5, 100.5, 126))
    assert len(x) == 252 and r.length == pytest.approx(100.5)


def test_bridge_cuts_each_polyline_by_its_own_trim_and_follows_their_directions() -> None:
    from taec.envs.route import _bridge

    # a: x = 0..10 on y = 3 with (6, 3) pushed to (6, 4); b: x = 14..24 on y = 3 with
    # (17, 3) pushed to (17, 2). a loses the 2.5 m before its end: cut at its first point
    # past 10.83 - 2.5 = 8.33 m of arc, (8, 3); b loses 0.5 m: cut at (15, 3). The cuts'
    # directions, from the points just before (7, 3) and just after (16, 3), are +x, so
    # the blend is the straight segment from (8, 3) to (15, 3), sampled
    # ceil(2.5 * 7 / 0.5) = 35 times
    a = np.column_stack([np.arange(11.0), np.full(11, 3.0)])
    a[6, 1] = 4.0
    b = np.column_stack([np.arange(14.0, 25.0), np.full(11, 3.0)])
    b[3, 1] = 2.0
    head, rest = _bridge(a, b, 2.5, 0.5, 0.5)
    np.testing.assert_array_equal(head[:8], a[:8])
    np.testing.assert_allclose(head[8:], np.column_stack([8.0 + 0.2 * np.arange(35), [3.0] * 35]))
    np.testing.assert_array_equal(rest, b[1:])
    # two-point polylines 0.4 m apart: neither can lose more than half of itself, so the
    # blend joins a's end (0.6, 0) to b's start (1.0, 0) in the fewest samples, three
    a, b = np.array([[0.0, 0.0], [0.6, 0.0]]), np.array([[1.0, 0.0], [1.6, 0.0]])
    head, rest = _bridge(a, b, 4.0, 4.0, 0.5)
    np.testing.assert_allclose(head, [[0.0, 0.0], [0.6, 0.0], [0.8, 0.0]])
    np.testing.assert_array_equal(rest, b)


def test_tracker_window_edges_corridor_boundary_and_a_near_goal() -> None:
    r = build_route(_network(), ("a", "b", 0), 0.0, ["c", "d"], 50.0)  # points 0.4 m apart
    tr = RouteTracker(r, corridor_m=4.0, window_back_m=5.0, window_ahead_m=25.0)
    tr.reset(np.array([0.0, 0.0]))
    assert tr.update(np.array([10.0, 4.0])) == pytest.approx(10.0)  # exactly on the edge
    tr.update(np.array([20.0, 0.0]))
    # 5.5 m behind: the window starts at the last point before 20 - 5 = 15 m, (14.8, 0),
    # and the distance is to that point
    assert tr.update(np.array([14.5, 1.0])) == pytest.approx(20.0)
    assert tr.lateral_m == pytest.approx(math.hypot(0.3, 1.0))
    # a goal 0.5 m from the start: 0.2 m is 40 % of the way
    near = RouteTracker(r)
    near.reset(np.array([0.2, 0.0]))
    assert near.completion(goal_tolerance_m=r.length - 0.5) == pytest.approx(0.4)


def _half_metre_network(second_m: float) -> RoadNetwork:
    """A 1 m lane then a ``second_m`` lane on y = 0 (their samples are exact floats)."""
    net = RoadNetwork()
    net.add_lane("a", "b", StraightLane([0.0, 0.0], [1.0, 0.0]))
    net.add_lane("b", "c", StraightLane([1.0, 0.0], [1.0 + second_m, 0.0]))
    return net


def test_route_error_names_the_first_jump() -> None:
    # step 0.703125 m samples pieces at most 0.8 * step = 0.5625 m apart: the 1 m lane at
    # 0.5 m (no jump), the 2.25 m lane at 0.5625 m: the first jump is from point 2, (1, 0)
    with pytest.raises(ValueError, match=r"a 0.56 m jump at point 2 \("):
        build_route(_half_metre_network(2.25), ("a", "b", 0), 0.0, ["c"], None, step_m=0.703125)


def test_tracker_window_includes_the_segment_that_starts_at_its_edge() -> None:
    # samples every 0.5 m exactly (step 0.625): with a 2 m look-ahead from 0 the window's
    # edge is the point at 2.0 m, and the segment from it (to 2.5 m) is searched too
    r = build_route(_half_metre_network(7.0), ("a", "b", 0), 0.0, ["c"], None, step_m=0.625)
    np.testing.assert_array_equal(r.s[:6], [0.0, 0.5, 1.0, 1.5, 2.0, 2.5])
    tr = RouteTracker(r, window_back_m=1.0, window_ahead_m=2.0)
    tr.reset(np.array([0.0, 0.0]))
    assert tr.update(np.array([3.0, 0.0])) == 2.5
