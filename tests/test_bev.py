"""The ego-centric 5-channel BEV: geometry, orientation convention, road, history, frames."""

from __future__ import annotations

import math
from typing import Any

import gymnasium as gym
import highway_env  # noqa: F401  (registers the envs)
import numpy as np
import pytest
from highway_env.road.lane import CircularLane, SineLane, StraightLane

from taec.envs.bev import (
    HISTORY,
    ROAD,
    ROUTE,
    VEHICLE,
    BevRenderer,
    BevSpec,
    RoadRaster,
    crop_world_raster,
    ego_history,
    lane_samples,
    pixel_offsets_m,
    vehicle_footprints,
    vehicles_array,
    world_to_pixel,
)

FINE = BevSpec(size_px=128, m_per_px=0.25)  # 32 m across, 16 px^2 per m^2


def _rot(psi: float) -> np.ndarray:
    c, s = math.cos(psi), math.sin(psi)
    return np.array([[c, -s], [s, c]])


def _place(ego_xy, ego_psi, fwd, lat, rel_heading=0.0, length=5.0, width=2.0) -> np.ndarray:
    """A (1, 5) vehicle at ego-frame offset (fwd, lat) [m], heading ego_psi + rel."""
    xy = np.asarray(ego_xy, float) + _rot(ego_psi) @ np.array([fwd, lat])
    return np.array([[xy[0], xy[1], ego_psi + rel_heading, length, width]])


def _lit(img: np.ndarray) -> np.ndarray:
    """(n, 2) continuous (row, col) centres of the lit pixels."""
    r, c = np.nonzero(img)
    return np.stack([r + 0.5, c + 0.5], axis=1)


# ----------------------------------------------------------------- vehicle geometry


def test_vehicle_ahead_on_plus_y_side_lights_expected_pixels() -> None:
    img = vehicle_footprints(_place((0.0, 0.0), 0.0, 10.0, 4.0), (0.0, 0.0), 0.0, FINE)
    assert img.dtype == np.uint8 and img.shape == (128, 128)
    assert set(np.unique(img)) == {0, VEHICLE}
    # Ego at continuous pixel (64, 64); the car's centre at row 64 - 40, col 64 + 16.
    assert img[24, 80] == VEHICLE
    rows, cols = np.nonzero(img)
    # Exactly the pixel centres inside rows [14, 34] x cols [76, 84].
    assert (rows.min(), rows.max(), cols.min(), cols.max()) == (14, 33, 76, 83)
    assert rows.size == pytest.approx(5.0 * 2.0 / FINE.m_per_px**2)
    # Ahead = up (small rows); the +y side = right of the ego (larger columns).
    assert rows.max() < 64 and cols.min() > 64


def test_plus_y_side_is_right_as_on_highway_env_screen() -> None:
    """highway-env draws +y down, so driving to +x a +y car is on the ego's right."""
    spec = BevSpec(64, 0.8)
    left = vehicle_footprints(np.array([[0.0, -6.0, 0.0, 5.0, 2.0]]), (0.0, 0.0), 0.0, spec)
    right = vehicle_footprints(np.array([[0.0, 6.0, 0.0, 5.0, 2.0]]), (0.0, 0.0), 0.0, spec)
    assert _lit(right)[:, 1].mean() > 32 > _lit(left)[:, 1].mean()
    # And a car ahead (+x) is in the upper half.
    ahead = vehicle_footprints(np.array([[12.0, 0.0, 0.0, 5.0, 2.0]]), (0.0, 0.0), 0.0, spec)
    assert _lit(ahead)[:, 0].mean() < 32


@pytest.mark.parametrize("psi", [math.pi / 2, -math.pi / 2, math.pi, 1.234, -2.5, 0.1])
def test_rotating_the_ego_keeps_the_relative_placement(psi: float) -> None:
    ref = vehicle_footprints(_place((0.0, 0.0), 0.0, 10.0, 4.0), (0.0, 0.0), 0.0, FINE)
    ego = (123.4, -56.7)
    img = vehicle_footprints(_place(ego, psi, 10.0, 4.0), ego, psi, FINE)
    np.testing.assert_array_equal(img, ref)


def test_ego_heading_plus_90_sees_plus_x_on_its_left() -> None:
    """Facing +y, world +x is on the ego's left (mirror of the heading-0 case)."""
    img = vehicle_footprints(
        np.array([[-4.0, 10.0, math.pi / 2, 5.0, 2.0]]), (0, 0), math.pi / 2, FINE
    )
    # 10 m ahead, world -x = +lateral = right: col 64 + 16.
    assert img[24, 80] == VEHICLE and img[24, 48] == 0
    img = vehicle_footprints(
        np.array([[4.0, 10.0, math.pi / 2, 5.0, 2.0]]), (0, 0), math.pi / 2, FINE
    )
    assert img[24, 48] == VEHICLE and img[24, 80] == 0


@pytest.mark.parametrize("rel_deg", [30.0, -50.0, 90.0, 135.0])
def test_rotated_vehicle_is_a_rotated_rectangle(rel_deg: float) -> None:
    ego, psi = (10.0, 20.0), 0.7
    rel = math.radians(rel_deg)
    img = vehicle_footprints(_place(ego, psi, 6.0, -3.0, rel, 6.0, 2.0), ego, psi, FINE)
    pts = _lit(img)
    # Pixel-centre counting: ~5 % lattice error at 45 deg for this thin rectangle.
    assert pts.shape[0] == pytest.approx(6.0 * 2.0 / FINE.m_per_px**2, rel=0.08)
    # Exactly the pixels whose centre is inside, by a brute force in the ego frame.
    fwd, lat = pixel_offsets_m(FINE)
    along = (fwd - 6.0) * math.cos(rel) + (lat + 3.0) * math.sin(rel)
    across = -(fwd - 6.0) * math.sin(rel) + (lat + 3.0) * math.cos(rel)
    brute = (np.abs(along) <= 3.0) & (np.abs(across) <= 1.0)
    assert int((img.astype(bool) != brute).sum()) <= 2  # ties on the boundary only
    cen = pts.mean(axis=0)
    np.testing.assert_allclose(cen, [64 - 6.0 / 0.25, 64 - 3.0 / 0.25], atol=0.3)
    w, v = np.linalg.eigh(np.cov((pts - cen).T))
    major = v[:, np.argmax(w)]  # (d_row, d_col)
    # A vehicle turned by rel from the ego points along (-cos rel, sin rel) in (row, col):
    # positive rel turns it towards +lateral, i.e. clockwise on the image.
    expect = np.array([-math.cos(rel), math.sin(rel)])
    assert abs(float(major @ expect)) > math.cos(math.radians(2.0))
    # Aspect ratio ~ 3 (variance ratio ~ 9 for a uniform 6 x 2 rectangle).
    assert w.max() / w.min() == pytest.approx(9.0, rel=0.15)


def test_positive_relative_heading_turns_clockwise_on_the_image() -> None:
    """Heading +45 deg (towards +y = the ego's right) shows as up-and-right."""
    img = vehicle_footprints(
        _place((0, 0), 0.0, 0.0, 0.0, math.radians(45), 8.0, 1.0), (0, 0), 0.0, FINE
    )
    pts = _lit(img) - 64.0
    upper = pts[pts[:, 0] < -4]  # the front half (ahead of the ego)
    assert upper[:, 1].mean() > 4  # ... lies to the right


def test_ego_ahead_fraction_moves_the_ego_down() -> None:
    spec = BevSpec(64, 0.8, ego_ahead_fraction=0.75)
    assert spec.ego_pixel == (48.0, 32.0)
    fwd, lat = pixel_offsets_m(spec)
    assert fwd[0, 0] == pytest.approx((48 - 0.5) * 0.8)
    assert fwd[-1, 0] == pytest.approx(-(64 - 48 - 0.5) * 0.8)
    assert lat[0, -1] == pytest.approx((63.5 - 32) * 0.8)
    # A car 30 m ahead is out of view with the ego centred (25.6 m), in view here.
    car = np.array([[30.0, 0.0, 0.0, 5.0, 2.0]])
    assert not vehicle_footprints(car, (0, 0), 0.0, BevSpec(64, 0.8)).any()
    img = vehicle_footprints(car, (0, 0), 0.0, spec)
    assert img[int(48 - 30 / 0.8), 32] == VEHICLE


def test_out_of_view_vehicles_are_skipped_and_edges_do_not_wrap() -> None:
    spec = BevSpec(64, 0.8)
    far = np.array([[500.0, 0.0, 0.0, 5.0, 2.0], [0.0, -300.0, 1.0, 5.0, 2.0]])
    assert not vehicle_footprints(far, (0, 0), 0.0, spec).any()
    # Straddling the right edge (25.6 m): only columns near the right edge light up.
    edge = np.array([[0.0, 25.6, math.pi / 2, 5.0, 2.0]])
    cols = np.nonzero(vehicle_footprints(edge, (0, 0), 0.0, spec))[1]
    assert cols.size > 0 and cols.min() >= 60
    # Same at the top edge.
    top = np.array([[25.6, 0.0, 0.0, 5.0, 2.0]])
    rows = np.nonzero(vehicle_footprints(top, (0, 0), 0.0, spec))[0]
    assert rows.size > 0 and rows.max() <= 3
    assert not vehicle_footprints(np.zeros((0, 5)), (0, 0), 0.0, spec).any()


def test_world_to_pixel_matches_the_convention() -> None:
    spec = BevSpec(64, 0.8)
    px = world_to_pixel(np.array([[8.0, 0.0], [0.0, 8.0]]), (0.0, 0.0), 0.0, spec)
    np.testing.assert_allclose(px, [[22.0, 32.0], [32.0, 42.0]])


# ------------------------------------------------------------------------------ road


def test_lane_samples_fast_paths_match_lane_position() -> None:
    lanes = [
        StraightLane([3.0, -1.0], [40.0, 25.0], width=3.5),
        CircularLane([5.0, 5.0], 20.0, 0.3, 2.0, clockwise=True, width=4.0),
        CircularLane([5.0, 5.0], 24.0, 2.0, 0.3, clockwise=False, width=4.0),
        SineLane([0.0, 0.0], [60.0, 0.0], 3.0, 0.2, 0.5, width=4.0),
    ]
    for lane in lanes:
        centre, unit, width = lane_samples(lane, 0.5)
        s = np.linspace(0.0, lane.length, centre.shape[0])
        for k in (0, centre.shape[0] // 3, centre.shape[0] - 1):
            np.testing.assert_allclose(centre[k], lane.position(s[k], 0.0), atol=1e-9)
            np.testing.assert_allclose(
                centre[k] + 1.7 * unit[k], lane.position(s[k], 1.7), atol=1e-9
            )
            assert width[k] == pytest.approx(lane.width_at(s[k]))


def test_road_raster_fills_a_lane_and_marks_the_route() -> None:
    a = StraightLane([0.0, 0.0], [50.0, 0.0], width=4.0)
    b = StraightLane([0.0, 4.0], [50.0, 4.0], width=4.0)
    rr = RoadRaster.from_lanes([a], [b], m_per_cell=0.25)
    # Interior points (away from the edges by more than one cell).
    xs = np.linspace(0.5, 49.5, 50)
    assert np.all(rr.value_at(np.stack([xs, np.full(50, 0.0)], 1)) == ROAD)
    assert np.all(rr.value_at(np.stack([xs, np.full(50, -1.6)], 1)) == ROAD)
    assert np.all(rr.value_at(np.stack([xs, np.full(50, 4.0)], 1)) == ROUTE)
    assert np.all(rr.value_at(np.stack([xs, np.full(50, 5.6)], 1)) == ROUTE)
    assert np.all(rr.value_at(np.stack([xs, np.full(50, -2.5)], 1)) == 0)
    assert np.all(rr.value_at(np.stack([xs, np.full(50, 6.5)], 1)) == 0)
    assert rr.value_at(np.array([[-1e4, 0.0]]))[0] == 0
    # The border ring is zero.
    assert not rr.cells[0].any() and not rr.cells[-1].any()
    assert not rr.cells[:, 0].any() and not rr.cells[:, -1].any()


@pytest.fixture(scope="module")
def highway():  # type: ignore[no-untyped-def]
    env = gym.make(
        "highway-v0",
        config={"vehicles_count": 20, "simulation_frequency": 10, "policy_frequency": 10},
    )
    env.reset(seed=0)
    yield env
    env.close()


def _pixel_world(spec: BevSpec, ego_xy, psi: float) -> tuple[np.ndarray, np.ndarray]:
    fwd, lat = pixel_offsets_m(spec)
    c, s = math.cos(psi), math.sin(psi)
    return ego_xy[0] + fwd * c - lat * s, ego_xy[1] + fwd * s + lat * c


@pytest.mark.parametrize("psi", [0.0, 0.3, -2.0])
def test_road_channel_on_highway_v0(highway, psi: float) -> None:  # type: ignore[no-untyped-def]
    u = highway.unwrapped
    ego = u.vehicle
    net = u.road.network
    lanes = net.graph["0"]["1"]
    assert ego.lane_index[:2] == ("0", "1")
    spec = BevSpec(64, 0.8)
    x = float(ego.position[0])
    rr = RoadRaster.from_network(
        net, route=[ego.lane_index], m_per_cell=0.4, bounds=(x - 100.0, -30.0, x + 300.0, 40.0)
    )
    img = crop_world_raster(rr, ego.position, psi, spec)
    assert img.dtype == np.uint8 and img.shape == (64, 64)
    # Analytic truth from highway-v0's geometry: 4 straight lanes along +x, 4 m wide.
    wx, wy = _pixel_world(spec, ego.position, psi)
    ego_lane = lanes[ego.lane_index[2]]
    lo = min(float(ln.position(0, -ln.width / 2)[1]) for ln in lanes)
    hi = max(float(ln.position(0, ln.width / 2)[1]) for ln in lanes)
    c_lo = float(ego_lane.position(0, -ego_lane.width / 2)[1])
    c_hi = float(ego_lane.position(0, ego_lane.width / 2)[1])
    tol = 0.5  # one raster cell plus the sampling slack
    road = (wy > lo + tol) & (wy < hi - tol)
    off = (wy < lo - tol) | (wy > hi + tol)
    route = (wy > c_lo + tol) & (wy < c_hi - tol)
    assert road.sum() > 200 and off.sum() > 200 and route.sum() > 100
    assert np.all(img[off] == 0)
    assert np.all(img[route] == ROUTE)
    assert np.all(img[road & ~((wy > c_lo - tol) & (wy < c_hi + tol))] == ROAD)
    if psi == 0.0:
        # The ego's own column (it drives on its lane's centre) is route all along.
        assert np.all(img[:, 31:33] == ROUTE)
    # The renderer's channel 0 is the same crop.
    r = BevRenderer(spec, rr)
    np.testing.assert_array_equal(r.render(ego.position, psi, np.zeros((0, 5)))[0], img)


def test_route_with_lane_id_none_marks_the_whole_edge(highway) -> None:  # type: ignore[no-untyped-def]
    net = highway.unwrapped.road.network
    x = float(highway.unwrapped.vehicle.position[0])
    rr = RoadRaster.from_network(
        net, route=[("0", "1", None)], m_per_cell=0.4, bounds=(x - 50.0, -10.0, x + 50.0, 20.0)
    )
    assert set(np.unique(rr.cells)) == {0, ROUTE}
    with pytest.raises(KeyError):
        RoadRaster.from_network(net, route=[("0", "9", 0)])


# ------------------------------------------------- history, frames, determinism, env


def test_history_polyline_lies_behind_the_ego() -> None:
    spec = BevSpec(64, 0.8)
    r = BevRenderer(spec, None, history=5)
    for k in range(8):  # driving straight along +x at 2 m per step
        obs = r.render((2.0 * k, 1.0), 0.0, np.zeros((0, 5)))
    hist = obs[1]
    rows, cols = np.nonzero(hist)
    assert set(np.unique(hist)) == {0, HISTORY}
    assert np.all(rows >= 31) and set(cols) <= {31, 32}
    # 5 positions -> 8 m of polyline behind the ego: rows 32 .. 32 + 10.
    assert rows.max() == 32 + 10 and (rows >= 32).sum() >= 10
    # Direct call agrees.
    pts = np.array([[2.0 * k, 1.0] for k in range(3, 8)])
    np.testing.assert_array_equal(ego_history(pts, (14.0, 1.0), 0.0, spec), hist)


def test_past_frames_shift_as_vehicles_move() -> None:
    spec = BevSpec(64, 0.8)
    r = BevRenderer(spec, None, history=3)
    obs = r.render((0.0, 0.0), 0.0, np.array([[0.0, 4.0, 0.0, 5.0, 2.0]]))
    # At the first step, t-1 and t-2 repeat t.
    np.testing.assert_array_equal(obs[3], obs[2])
    np.testing.assert_array_equal(obs[4], obs[2])
    for k in (1, 2):
        obs = r.render((0.0, 0.0), 0.0, np.array([[2.0 * k, 4.0, 0.0, 5.0, 2.0]]))
    rows_t, rows_1, rows_2 = (_lit(obs[c])[:, 0].mean() for c in (2, 3, 4))
    # It moves 2 m = 2.5 px ahead (up) per step.
    assert rows_1 - rows_t == pytest.approx(2.5, abs=0.6)
    assert rows_2 - rows_1 == pytest.approx(2.5, abs=0.6)
    for c in (2, 3, 4):
        assert _lit(obs[c])[:, 1].mean() > 32


def test_past_frames_are_drawn_in_the_current_ego_frame() -> None:
    """A parked car seen from a moving ego slides backwards across the frames."""
    spec = BevSpec(64, 0.8)
    r = BevRenderer(spec, None)
    car = np.array([[10.0, 0.0, 0.0, 5.0, 2.0]])
    for k in range(3):
        obs = r.render((2.0 * k, 0.0), 0.0, car)
    np.testing.assert_array_equal(obs[2], obs[3])
    np.testing.assert_array_equal(obs[3], obs[4])  # the car did not move in the world
    np.testing.assert_array_equal(obs[2], vehicle_footprints(car, (4.0, 0.0), 0.0, spec))


def test_renderer_on_a_driving_highway_env(highway) -> None:  # type: ignore[no-untyped-def]
    env = highway
    env.reset(seed=0)
    u = env.unwrapped
    spec = BevSpec(64, 0.8)
    ego = u.vehicle
    x = float(ego.position[0])
    rr = RoadRaster.from_network(
        u.road.network,
        route=[ego.lane_index],
        m_per_cell=0.4,
        bounds=(x - 100.0, -30.0, x + 500.0, 40.0),
    )
    r = BevRenderer(spec, rr, history=10)
    r.reset()
    others_seen = []
    for _ in range(6):
        others = vehicles_array(u.road.vehicles, exclude=u.vehicle)
        others_seen.append(others)
        obs = r.render(u.vehicle.position, u.vehicle.heading, others)
        env.step(1)  # IDLE: keep lane and speed
    assert obs.shape == (5, 64, 64) and obs.dtype == np.uint8
    assert others_seen[-1].shape == (len(u.road.vehicles) - 1, 5)
    # Ego history: pixels behind the ego (rows below the centre), none far ahead.
    rows, cols = np.nonzero(obs[1])
    assert (rows > 33).sum() >= 5 and rows.min() >= 30
    assert np.all(np.abs(cols + 0.5 - 32) < 2)
    # t, t-1, t-2 are the last three snapshots drawn in the current ego frame.
    pos, psi = r._ego[-1], r._heading
    for ch, snap in zip((2, 3, 4), others_seen[::-1], strict=False):
        np.testing.assert_array_equal(obs[ch], vehicle_footprints(snap, pos, psi, spec))
    # Something is in view and the frames differ (traffic and ego move at other speeds).
    assert obs[2].any() and not np.array_equal(obs[2], obs[4])
    # Road under the ego.
    assert obs[0, 31:33, 31:33].min() == ROUTE


def test_output_is_deterministic_and_typed(highway) -> None:  # type: ignore[no-untyped-def]
    u = highway.unwrapped
    x = float(u.vehicle.position[0])
    kw: dict[str, Any] = dict(
        route=[u.vehicle.lane_index], m_per_cell=0.25, bounds=(x - 60.0, -30.0, x + 60.0, 40.0)
    )
    rr1 = RoadRaster.from_network(u.road.network, **kw)
    rr2 = RoadRaster.from_network(u.road.network, **kw)
    np.testing.assert_array_equal(rr1.cells, rr2.cells)
    others = vehicles_array(u.road.vehicles, exclude=u.vehicle)
    for spec in (BevSpec(), BevSpec(128, 0.4), BevSpec(200, 0.25, 0.7)):
        a = BevRenderer(spec, rr1).render(u.vehicle.position, 0.4, others)
        b = BevRenderer(spec, rr2).render(u.vehicle.position, 0.4, others)
        assert a.dtype == np.uint8 and a.shape == (5, spec.size_px, spec.size_px)
        np.testing.assert_array_equal(a, b)
        out = np.full(spec.shape, 7, dtype=np.uint8)
        c = BevRenderer(spec, rr1).render(u.vehicle.position, 0.4, others, out=out)
        assert c is out
        np.testing.assert_array_equal(c, a)


def test_spec_validation() -> None:
    with pytest.raises(ValueError):
        BevSpec(size_px=0)
    with pytest.raises(ValueError):
        BevSpec(m_per_px=0.0)
    with pytest.raises(ValueError):
        BevSpec(ego_ahead_fraction=0.0)
    with pytest.raises(ValueError):
        vehicle_footprints(np.zeros((3, 4)), (0, 0), 0.0, BevSpec())
    with pytest.raises(RuntimeError):
        BevRenderer(BevSpec()).draw()
