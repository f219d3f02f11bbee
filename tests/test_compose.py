"""Raw trajectories: kinematic consistency, vehicle limits, and honest drop counts."""

from __future__ import annotations

import numpy as np
import pytest

from taec.params import Params
from taec.skills.compose import generate_raw, raw_from_frame, raw_to_frame
from tests.helpers import tiny_dict


@pytest.fixture(scope="module")
def raw():  # type: ignore[no-untyped-def]
    return generate_raw(Params.model_validate(tiny_dict()), progress=False)


def test_some_trajectories_are_kept_and_counts_add_up(raw) -> None:  # type: ignore[no-untyped-def]
    s = raw.summary
    pairs = s["pairs"]
    assert raw.n == pairs["kept"] > 100
    dropped = sum(
        pairs[k]
        for k in ("beyond_path_end", "short_of_path", "steering_limit", "lateral_accel_limit")
    )
    assert pairs["total"] == dropped + pairs["kept"]
    assert s["pairs"]["total"] == s["end_nodes"]["kept"] * s["profiles"]["kept"]
    en = s["end_nodes"]
    assert en["total"] == en["kept"] + en["not_converged"] + en["loop"]
    p = s["profiles"]
    assert p["total"] == p["kept"] + p["speed_out_of_range"] + p["accel_out_of_range"]


def test_finite_difference_speed_matches_v(raw) -> None:  # type: ignore[no-untyped-def]
    dt = raw.t[1] - raw.t[0]
    chord = np.hypot(np.diff(raw.x, axis=1), np.diff(raw.y, axis=1))
    v_mid = 0.5 * (raw.v[:, 1:] + raw.v[:, :-1])
    np.testing.assert_allclose(chord / dt, v_mid, atol=0.05)
    # Arc length increments are exactly the driven distance.
    np.testing.assert_allclose(np.diff(raw.s, axis=1), chord, atol=2e-3)


def test_course_matches_direction_of_motion_and_heading_differs_by_slip(raw) -> None:  # type: ignore[no-untyped-def]
    dx, dy = np.diff(raw.x, axis=1), np.diff(raw.y, axis=1)
    moving = np.hypot(dx, dy) > 1e-2
    direction = np.arctan2(dy, dx)
    course_mid = 0.5 * (raw.course[:, 1:] + raw.course[:, :-1])
    err = np.abs(np.angle(np.exp(1j * (direction - course_mid))))
    assert err[moving].max() < 1e-2  # chord vs mean of end tangents: O(ds^2 dkappa/ds)
    # heading is the vehicle yaw: it equals the course up to the slip angle.
    slip = raw.course - raw.heading
    assert np.abs(slip).max() <= raw.summary["limits"]["max_slip_rad"] + 1e-9
    straight = np.all(np.abs(raw.y) < 1e-9, axis=1)
    assert straight.any()
    np.testing.assert_allclose(raw.heading[straight], raw.course[straight], atol=1e-12)


def test_vehicle_limits_hold(raw) -> None:  # type: ignore[no-untyped-def]
    lim = raw.summary["limits"]
    dt = raw.t[1] - raw.t[0]
    assert raw.v.min() >= lim["speed_mps"][0] - 1e-9
    assert raw.v.max() <= lim["speed_mps"][1] + 1e-9
    assert np.abs(np.diff(raw.v, axis=1) / dt).max() <= lim["accel_max_mps2"] + 1e-6
    # Lateral acceleration from the sampled states: v * d(course)/dt.
    dcourse = np.diff(raw.course, axis=1) / dt
    v_mid = 0.5 * (raw.v[:, 1:] + raw.v[:, :-1])
    assert np.abs(v_mid * dcourse).max() <= lim["lat_accel_max_mps2"] * 1.05


def test_known_drive_straight_at_constant_speed() -> None:
    d = tiny_dict()
    d["lattice"].update(
        longitudinal_m={"min": 40.0, "max": 40.0, "count": 1},
        lateral_m={"min": 0.0, "max": 0.0, "count": 1},
        heading_deg={"min": 0.0, "max": 0.0, "count": 1},
    )
    d["speed_profile"].update(
        v0_mps={"min": 10.0, "max": 10.0, "count": 1},
        a0_mps2={"min": 0.0, "max": 0.0, "count": 1},
        v_end_mps={"min": 10.0, "max": 10.0, "count": 1},
    )
    raw = generate_raw(Params.model_validate(d), progress=False)
    assert raw.n == 1
    np.testing.assert_allclose(raw.x[0], 10.0 * raw.t, atol=1e-9)
    np.testing.assert_allclose(raw.y[0], 0.0, atol=1e-12)
    np.testing.assert_allclose(raw.v[0], 10.0)


def test_path_too_short_is_dropped_and_counted() -> None:
    d = tiny_dict()
    d["lattice"].update(
        longitudinal_m={"min": 10.0, "max": 10.0, "count": 1},
        lateral_m={"min": 0.0, "max": 0.0, "count": 1},
        heading_deg={"min": 0.0, "max": 0.0, "count": 1},
    )
    raw = generate_raw(Params.model_validate(d), progress=False)
    # A 10 m path over 2 s: any profile averaging above 5 m/s runs off its end.
    assert raw.summary["pairs"]["beyond_path_end"] > 0
    assert raw.s[:, -1].max() <= 10.0 + 1e-9


def test_non_converged_nodes_are_reported_not_kept() -> None:
    d = tiny_dict()
    d["lattice"]["newton_max_iter"] = 1
    raw = generate_raw(Params.model_validate(d), progress=False)
    en = raw.summary["end_nodes"]
    assert en["not_converged"] > 0
    assert len(en["not_converged_nodes"]) == en["not_converged"]
    nodes = raw.end_nodes
    bad = set(nodes.loc[nodes.status == "not_converged", "node_id"])
    assert bad and not bad & set(raw.path_id.tolist())


def test_frame_round_trip(raw) -> None:  # type: ignore[no-untyped-def]
    df = raw_to_frame(raw)
    for col in ("traj_id", "step", "t", "x", "y", "heading", "v"):
        assert col in df.columns
    back = raw_from_frame(df)
    np.testing.assert_allclose(back.x, raw.x, atol=1e-4)
    np.testing.assert_allclose(back.heading, raw.heading, atol=1e-6)
    np.testing.assert_array_equal(back.path_id, raw.path_id)


def test_ramps_add_constant_acceleration_trajectories_after_the_cubics(raw) -> None:  # type: ignore[no-untyped-def]
    d = tiny_dict()
    d["speed_profile"]["ramp_accels_mps2"] = [-5.0, 5.0]
    ramped = generate_raw(Params.model_validate(d), progress=False)
    # The cubics come first, unchanged; the ramps are extra trajectories.
    assert ramped.summary["profiles"]["total"] > raw.summary["profiles"]["total"]
    assert ramped.n > raw.n
    cubic = np.isin(ramped.profile_id, np.unique(raw.profile_id))
    np.testing.assert_array_equal(ramped.x[cubic], raw.x)
    np.testing.assert_array_equal(ramped.v[cubic], raw.v)
    # Some new trajectory brakes at the full 5 m/s^2 over a whole second (10 steps).
    dv = np.diff(ramped.v[~cubic], axis=1) / (raw.t[1] - raw.t[0])
    hard = np.abs(np.abs(dv) - 5.0) < 1e-6
    run = max(int(np.max(np.convolve(h, np.ones(10), "valid"))) for h in hard.astype(int))
    assert run == 10
