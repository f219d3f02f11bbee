"""Cubic speed profiles: the four boundary conditions, closed-form arc length, extrema."""

from __future__ import annotations

import numpy as np

from taec.skills import speed_profile as spf


def _profiles() -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    v0, a0, ve = spf.profile_grid(
        np.linspace(0, 15, 7), np.array([-2.0, 0.0, 2.0]), np.linspace(0, 15, 7)
    )
    return v0, a0, ve, spf.fit_cubic(v0, a0, ve, 4.0)


def test_four_boundary_conditions_hold() -> None:
    v0, a0, ve, q = _profiles()
    t = np.array([0.0, 4.0])
    v = spf.speed(q, t)
    a = spf.acceleration(q, t)
    np.testing.assert_allclose(v[:, 0], v0, atol=1e-12)
    np.testing.assert_allclose(a[:, 0], a0, atol=1e-12)
    np.testing.assert_allclose(v[:, 1], ve, atol=1e-12)
    np.testing.assert_allclose(a[:, 1], 0.0, atol=1e-12)


def test_constant_speed_gives_known_distance() -> None:
    q = spf.fit_cubic(np.array([10.0]), np.array([0.0]), np.array([10.0]), 4.0)
    np.testing.assert_allclose(spf.arc_length(q, np.array([0.0, 1.0, 4.0])), [[0, 10, 40]])


def test_arc_length_is_integral_of_speed() -> None:
    *_, q = _profiles()
    t = np.linspace(0, 4.0, 40001)
    v = spf.speed(q, t)
    s_num = np.concatenate(
        [np.zeros((len(q), 1)), np.cumsum((v[:, 1:] + v[:, :-1]) / 2 * np.diff(t), axis=1)],
        axis=1,
    )
    np.testing.assert_allclose(spf.arc_length(q, t), s_num, atol=1e-6)


def test_exact_bounds_match_dense_sampling() -> None:
    *_, q = _profiles()
    t = np.linspace(0, 4.0, 100001)
    v = spf.speed(q, t)
    a = spf.acceleration(q, t)
    vmin, vmax, amax = spf.speed_and_accel_bounds(q, 4.0)
    np.testing.assert_allclose(vmin, v.min(axis=1), atol=1e-6)
    np.testing.assert_allclose(vmax, v.max(axis=1), atol=1e-6)
    np.testing.assert_allclose(amax, np.abs(a).max(axis=1), atol=1e-6)
    # Some profiles overshoot: the bounds must catch an interior extremum.
    assert np.any(vmax > np.maximum(q[:, 0], spf.speed(q, np.array([4.0]))[:, 0]) + 0.1)


def test_a_settled_profile_holds_v_end_and_integrates_to_its_arc_length() -> None:
    v0, a0, ve = spf.profile_grid(
        np.array([5.0, 10.0]), np.array([-5.0, 0.0, 5.0]), np.array([0.0, 7.5])
    )
    settle = np.where(np.arange(v0.size) % 2 == 0, 1.0, 2.5)
    q = np.concatenate(
        [spf.fit_cubic(v0[settle == t], a0[settle == t], ve[settle == t], t) for t in (1.0, 2.5)]
    )
    settle = np.concatenate([settle[settle == 1.0], settle[settle == 2.5]])
    order = np.concatenate(
        [np.flatnonzero(np.arange(v0.size) % 2 == 0), np.flatnonzero(np.arange(v0.size) % 2 == 1)]
    )
    t = np.linspace(0.0, 4.0, 40001)
    v = spf.speed(q, t, settle)
    after = t[None, :] >= settle[:, None]
    np.testing.assert_allclose(
        np.where(after, v, ve[order][:, None]), ve[order][:, None].repeat(t.size, 1), atol=1e-12
    )
    np.testing.assert_allclose(v[:, 0], v0[order], atol=1e-12)
    s_num = np.concatenate(
        [np.zeros((len(q), 1)), np.cumsum((v[:, 1:] + v[:, :-1]) / 2 * np.diff(t), axis=1)],
        axis=1,
    )
    np.testing.assert_allclose(spf.arc_length(q, t, settle), s_num, atol=1e-6)
    # without a settle time: the plain cubic, which keeps changing after 1 s
    assert not np.allclose(spf.speed(q, t), v)


def test_ramps_hold_their_acceleration_until_v_end_then_hold_v_end() -> None:
    q, settle, start = spf.ramp_grid(
        np.array([0.0, 5.0, 10.0]), np.array([-5.0, 2.5]), np.array([0.0, 5.0, 15.0]), 4.0
    )
    np.testing.assert_array_equal(start, 0.0)
    # kept: a of the sign of v_end - v0, ramp over within 4 s (5 -> 15 at 2.5: exactly 4 s)
    got = {
        (float(r[0]), float(r[1]), float(r[0] + r[1] * t)) for r, t in zip(q, settle, strict=True)
    }
    assert got == {
        (0.0, 2.5, 5.0),
        (5.0, -5.0, 0.0),
        (10.0, -5.0, 0.0),
        (10.0, -5.0, 5.0),
        (5.0, 2.5, 15.0),
        (10.0, 2.5, 15.0),
    }  # not 0 -> 15 at 2.5 (6 s)
    np.testing.assert_array_equal(q[:, 2:], 0.0)
    t = np.linspace(0.0, 4.0, 401)
    v = spf.speed(q, t, settle)
    accel = np.diff(v, axis=1) / np.diff(t)
    during = t[1:][None, :] <= settle[:, None] + 1e-9
    np.testing.assert_allclose(np.where(during, accel, q[:, 1:2]), q[:, 1:2].repeat(400, 1))
    np.testing.assert_allclose(np.where(during, 0.0, accel), 0.0, atol=1e-9)
    s_num = np.concatenate(
        [np.zeros((len(q), 1)), np.cumsum((v[:, 1:] + v[:, :-1]) / 2 * np.diff(t), axis=1)],
        axis=1,
    )
    np.testing.assert_allclose(spf.arc_length(q, t, settle), s_num, atol=1e-9)


def test_delayed_ramps_hold_v0_then_accelerate_and_end_within_the_horizon() -> None:
    v0, acc, ve = np.array([0.0, 5.0, 10.0]), np.array([-5.0, 2.5]), np.array([0.0, 5.0, 15.0])
    q0, settle0, _ = spf.ramp_grid(v0, acc, ve, 4.0)
    q, settle, start = spf.ramp_grid(v0, acc, ve, 4.0, np.array([0.0, 2.0]))
    # Delay 0 first, unchanged; delay 2 keeps only the ramps that still end by 4 s.
    np.testing.assert_array_equal(q[: len(q0)], q0)
    np.testing.assert_array_equal(settle[: len(q0)], settle0)
    late = start == 2.0
    got = {
        (float(r[0]), float(r[1]), float(r[0] + r[1] * (t_s - 2.0)))
        for r, t_s in zip(q[late], settle[late], strict=True)
    }
    # the ramps that take at most the 2 s left: 0->5 and 10->15 at 2.5; 5->0, 10->5 and
    # 10->0 at -5
    assert got == {
        (0.0, 2.5, 5.0),
        (10.0, 2.5, 15.0),
        (5.0, -5.0, 0.0),
        (10.0, -5.0, 5.0),
        (10.0, -5.0, 0.0),
    }
    t = np.linspace(0.0, 4.0, 401)
    v = spf.speed(q, t, settle, start)
    accel = np.diff(v, axis=1) / np.diff(t)
    mid = t[1:][None, :]
    ramping = (mid > start[:, None] + 1e-9) & (mid <= settle[:, None] + 1e-9)
    np.testing.assert_allclose(np.where(ramping, accel, q[:, 1:2]), q[:, 1:2].repeat(400, 1))
    np.testing.assert_allclose(np.where(ramping, 0.0, accel), 0.0, atol=1e-9)
    np.testing.assert_allclose(v[late][:, t <= 2.0], q[late, :1].repeat((t <= 2.0).sum(), 1))
    s_num = np.concatenate(
        [np.zeros((len(q), 1)), np.cumsum((v[:, 1:] + v[:, :-1]) / 2 * np.diff(t), axis=1)],
        axis=1,
    )
    np.testing.assert_allclose(spf.arc_length(q, t, settle, start), s_num, atol=1e-9)
