"""Raw trajectories: kinematic consistency, vehicle limits, and honest drop counts."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pandas as pd
import pytest

from taec.io import write_parquet
from taec.params import Params
from taec.skills.compose import (
    generate_raw,
    raw_from_frame,
    raw_from_parquet,
    raw_to_frame,
    write_raw_parquet,
)
from tests.helpers import tiny_dict


def _tiny(past_path_end: str = "drop") -> Params:
    d = tiny_dict()
    d["speed_profile"]["past_path_end"] = past_path_end
    return Params.model_validate(d)


# Every consistency test below runs on both pairing rules: a trajectory continued
# straight past its path's end must be as kinematically sound as one that is not.
@pytest.fixture(scope="module", params=["drop", "continue_straight"])
def raw(request):  # type: ignore[no-untyped-def]
    return generate_raw(_tiny(request.param), progress=False)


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


def test_ramps_add_constant_acceleration_trajectories_after_the_cubics() -> None:
    raw = generate_raw(_tiny(), progress=False)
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


def test_continue_straight_keeps_pairs_past_the_path_end_on_its_end_course() -> None:
    dropped = generate_raw(_tiny("drop"), progress=False)
    cont = generate_raw(_tiny("continue_straight"), progress=False)
    pairs = cont.summary["pairs"]
    assert pairs["beyond_path_end"] == 0
    assert pairs["continued_straight"] == dropped.summary["pairs"]["beyond_path_end"] > 0
    assert cont.n > dropped.n
    # Pairs within their path are the same trajectories under both rules, in order.
    length = cont.end_nodes.set_index("node_id").loc[cont.path_id, "length"].to_numpy()
    within = cont.s[:, -1] <= length + 1e-9
    # (to rounding: the compose chunks hold other pairs, so SIMD lanes differ by an ulp)
    np.testing.assert_allclose(cont.x[within], dropped.x, rtol=0, atol=1e-12)
    np.testing.assert_allclose(cont.heading[within], dropped.heading, rtol=0, atol=1e-12)
    # Past the end the centre of gravity moves on the straight line along the end course
    # (= the end node's heading) and the slip |course - yaw| only decays.
    node = cont.end_nodes.set_index("node_id").loc[cont.path_id]
    past = (cont.s > length[:, None] + 1e-6) & ~within[:, None]
    assert past.any()
    turned = past & (np.abs(node["end_heading"].to_numpy())[:, None] > 0.1)
    assert turned.sum() > 10
    course_end = np.broadcast_to(node["end_heading"].to_numpy()[:, None], cont.x.shape)
    np.testing.assert_allclose(cont.course[past], course_end[past], atol=1e-12)
    d = cont.s - length[:, None]
    x_end, y_end = node["end_x"].to_numpy()[:, None], node["end_y"].to_numpy()[:, None]
    np.testing.assert_allclose(cont.x[past], (x_end + d * np.cos(course_end))[past], atol=1e-6)
    np.testing.assert_allclose(cont.y[past], (y_end + d * np.sin(course_end))[past], atol=1e-6)
    slip = cont.course - cont.heading
    slip_steps = np.where(past[:, 1:] & past[:, :-1], np.abs(slip[:, 1:]) - np.abs(slip[:, :-1]), 0)
    assert slip_steps.max() <= 1e-12


def test_delayed_ramps_drive_slowly_then_accelerate_hard() -> None:
    d = tiny_dict()
    d["speed_profile"].update(ramp_accels_mps2=[5.0], ramp_delays_s=[0.0, 1.0])
    delayed = generate_raw(Params.model_validate(d), progress=False)
    d["speed_profile"]["ramp_delays_s"] = None
    plain = generate_raw(Params.model_validate(d), progress=False)
    assert delayed.n > plain.n
    dt = delayed.t[1] - delayed.t[0]
    dv = np.diff(delayed.v, axis=1) / dt
    first_s = delayed.t[1:] <= 1.0 + 1e-9
    held = np.all(np.abs(dv[:, first_s]) < 1e-9, axis=1)
    then_hard = np.any(np.abs(dv[:, ~first_s] - 5.0) < 1e-6, axis=1)
    new = held & then_hard
    assert new.sum() > 0
    # none of the undelayed trajectories holds its speed through the first second, then
    # ramps at 5 m/s^2 (the cubics' acceleration is never a step)
    dvp = np.diff(plain.v, axis=1) / dt
    assert not np.any(
        np.all(np.abs(dvp[:, first_s]) < 1e-9, axis=1)
        & np.any(np.abs(dvp[:, ~first_s] - 5.0) < 1e-6, axis=1)
    )


def test_raw_table_written_a_row_group_at_a_time_has_write_parquets_bytes(raw, tmp_path) -> None:  # type: ignore[no-untyped-def]
    import pyarrow as pa
    import pyarrow.parquet as pq

    write_parquet(raw_to_frame(raw), tmp_path / "frame.parquet")
    write_raw_parquet(raw, tmp_path / "rows.parquet")
    assert (tmp_path / "rows.parquet").read_bytes() == (tmp_path / "frame.parquet").read_bytes()
    # Several row groups: those pyarrow cuts from the whole table, same bytes.
    table = pa.Table.from_pandas(raw_to_frame(raw), preserve_index=False)
    pq.write_table(
        table,
        tmp_path / "cut.parquet",
        compression="zstd",
        use_dictionary=False,
        row_group_size=1000,
    )
    write_raw_parquet(raw, tmp_path / "groups.parquet", row_group_rows=1000)
    assert pq.ParquetFile(tmp_path / "groups.parquet").num_row_groups > 2
    assert (tmp_path / "groups.parquet").read_bytes() == (tmp_path / "cut.parquet").read_bytes()
    # float32 states (what the generate stage holds) write the same table.
    raw32 = replace(
        raw,
        **{
            k: getattr(raw, k).astype(np.float32) for k in ("x", "y", "heading", "course", "v", "s")
        },
    )
    write_raw_parquet(raw32, tmp_path / "rows32.parquet")
    assert (tmp_path / "rows32.parquet").read_bytes() == (tmp_path / "frame.parquet").read_bytes()


def test_raw_read_back_without_pandas_is_the_frames_read_back(raw, tmp_path) -> None:  # type: ignore[no-untyped-def]
    # row groups that cut trajectories (1000 rows, 21 or more steps each): read across
    write_raw_parquet(raw, tmp_path / "raw.parquet", row_group_rows=1000)
    want = raw_from_frame(pd.read_parquet(tmp_path / "raw.parquet"))
    for with_course in (True, False):
        got = raw_from_parquet(tmp_path / "raw.parquet", with_course=with_course)
        np.testing.assert_array_equal(got.t, want.t)
        np.testing.assert_array_equal(got.path_id, want.path_id)
        for k in ("x", "y", "heading", "v", "s") + (("course",) if with_course else ()):
            assert getattr(got, k).dtype == np.float32
            np.testing.assert_array_equal(getattr(got, k).astype(np.float64), getattr(want, k))
        assert (got.course is None) == (not with_course)


def test_float32_states_are_the_float64_states_rounded() -> None:
    p = _tiny("continue_straight")
    a, b = generate_raw(p, progress=False), generate_raw(p, progress=False, dtype=np.float32)
    for k in ("x", "y", "heading", "course", "v", "s"):
        assert getattr(b, k).dtype == np.float32
        np.testing.assert_array_equal(getattr(b, k), getattr(a, k).astype(np.float32))
    assert a.summary["pairs"] == b.summary["pairs"]
