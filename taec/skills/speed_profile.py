"""Cubic speed profiles v(t) = q0 + q1 t + q2 t^2 + q3 t^3 and their closed-form arc length.

Four boundary conditions fix the cubic over the horizon T_h:

1. v(0) = v0           (initial speed)
2. v'(0) = a0          (initial acceleration)
3. v(T_h) = v_end      (final speed)
4. v'(T_h) = 0         (the profile settles: it reaches v_end with zero acceleration,
                        so it neither overshoots nor ends mid-manoeuvre)

Solving gives q0 = v0, q1 = a0, q2 = (3D + a0 T) / T^2, q3 = -(2D + a0 T) / T^3 with
D = v_end - v0 - a0 T.

A profile may settle before the raw trajectory's horizon: with a settle time
T_s < T_h the cubic is fitted over [0, T_s] and v = v_end after it (``settle_s`` of
:func:`speed` and :func:`arc_length`). Short settle times give the hard braking and
acceleration that a 4-s cubic cannot (5 m/s to a stop within 1 s).

Constant-acceleration ramps (:func:`ramp_grid`) are the degenerate cubic
q = (v0, a, 0, 0) held at v_end from its settle time (v_end - v0) / a. They are a
documented deviation from the paper's cubics: a cubic that settles with zero
acceleration cannot hold |a| near a_max for a whole second without overshooting a_max
(its acceleration is a parabola through a0 and 0), so hard braking and accelerating,
which a car can do in one second, would be missing from the library (issue 14). A
ramp may start late (``start_s``): it holds v0 until then, so a slow turn followed by
hard acceleration out of it, a turn exit, is in the library too.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "fit_cubic",
    "speed",
    "acceleration",
    "arc_length",
    "speed_and_accel_bounds",
    "profile_grid",
    "settled_time",
    "ramp_grid",
]


def fit_cubic(v0: np.ndarray, a0: np.ndarray, v_end: np.ndarray, horizon_s: float) -> np.ndarray:
    """Return the cubic coefficients ``(n, 4)`` = (q0, q1, q2, q3) in SI units.

    Args:
        v0: initial speeds [m/s], shape ``(n,)``.
        a0: initial accelerations [m/s^2], shape ``(n,)``.
        v_end: final speeds [m/s], shape ``(n,)``.
        horizon_s: T_h [s].
    """
    v0, a0, v_end = (np.asarray(a, dtype=np.float64) for a in (v0, a0, v_end))
    t = float(horizon_s)
    d = v_end - v0 - a0 * t
    q2 = (3.0 * d + a0 * t) / t**2
    q3 = -(2.0 * d + a0 * t) / t**3
    return np.stack([v0, a0, q2, q3], axis=-1)


def settled_time(
    t: np.ndarray, settle_s: np.ndarray | None, n: int, start_s: np.ndarray | None = None
) -> np.ndarray:
    """The cubic's own clock at times ``t (len(t),)`` [s]: ``t - start_s`` clipped to
    ``[0, settle_s - start_s]``, ``(n, len(t))``; ``(1, len(t))`` and unclipped when
    ``settle_s`` and ``start_s`` are None (no start: 0)."""
    t = np.asarray(t, dtype=np.float64)[None, :]
    if start_s is not None:
        start = np.asarray(start_s, dtype=np.float64).reshape(n, 1)
        t = np.maximum(t - start, 0.0)
        if settle_s is not None:
            return np.minimum(t, np.asarray(settle_s, dtype=np.float64).reshape(n, 1) - start)
        return t
    if settle_s is None:
        return t
    return np.minimum(t, np.asarray(settle_s, dtype=np.float64).reshape(n, 1))


def speed(
    q: np.ndarray,
    t: np.ndarray,
    settle_s: np.ndarray | None = None,
    start_s: np.ndarray | None = None,
) -> np.ndarray:
    """Return v(t) [m/s], shape ``(n, len(t))`` for coefficients ``(n, 4)``; with
    ``settle_s (n,)`` [s], v holds its settle-time value afterwards; with ``start_s (n,)``
    [s], v holds v0 = q0 until then and the cubic runs from there (a delayed ramp)."""
    t = settled_time(t, settle_s, len(q), start_s)
    return q[:, :1] + t * (q[:, 1:2] + t * (q[:, 2:3] + t * q[:, 3:4]))


def acceleration(q: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Return v'(t) [m/s^2], shape ``(n, len(t))``."""
    t = np.asarray(t, dtype=np.float64)[None, :]
    return q[:, 1:2] + t * (2.0 * q[:, 2:3] + t * 3.0 * q[:, 3:4])


def arc_length(
    q: np.ndarray,
    t: np.ndarray,
    settle_s: np.ndarray | None = None,
    start_s: np.ndarray | None = None,
) -> np.ndarray:
    """Return s(t) = integral_0^t v [m], in closed form, shape ``(n, len(t))``: v0 times
    the time before ``start_s``, the cubic's arc length, and v_end times the time after
    ``settle_s`` (each optional, as in :func:`speed`)."""
    tt = np.asarray(t, dtype=np.float64)
    ts = settled_time(tt, settle_s, len(q), start_s)
    cubic = ts * (q[:, :1] + ts * (q[:, 1:2] / 2 + ts * (q[:, 2:3] / 3 + ts * q[:, 3:4] / 4)))
    if settle_s is None and start_s is None:
        return cubic
    start = np.zeros((len(q), 1)) if start_s is None else np.reshape(start_s, (len(q), 1))
    before = np.minimum(tt[None, :], start)  # holding v0
    after = tt[None, :] - before - ts  # holding v_end
    return before * q[:, :1] + cubic + after * speed(q, tt, settle_s, start_s)


def speed_and_accel_bounds(
    q: np.ndarray, horizon_s: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Exact extrema over [0, T_h]: ``(v_min, v_max, |a|_max)``, each ``(n,)``.

    v is checked at both ends and at the real roots of v'(t) inside the horizon; a(t) is
    a parabola, checked at both ends and at its vertex.
    """
    t_end = float(horizon_s)
    q1, q2, q3 = q[:, 1], q[:, 2], q[:, 3]
    cand = [np.zeros_like(q1), np.full_like(q1, t_end)]
    # Roots of 3 q3 t^2 + 2 q2 t + q1 = 0.
    a, b, c = 3.0 * q3, 2.0 * q2, q1
    disc = b * b - 4.0 * a * c
    sq = np.sqrt(np.maximum(disc, 0.0))
    with np.errstate(divide="ignore", invalid="ignore"):
        quad = np.abs(a) > 1e-12
        r1 = np.where(quad, (-b + sq) / (2.0 * a), np.where(np.abs(b) > 1e-12, -c / b, 0.0))
        r2 = np.where(quad, (-b - sq) / (2.0 * a), 0.0)
    for r in (r1, r2):
        ok = (disc >= 0) & (r > 0) & (r < t_end)
        cand.append(np.where(ok, r, 0.0))
    ts = np.stack(cand, axis=1)  # (n, 4)
    v = q[:, :1] + ts * (q[:, 1:2] + ts * (q[:, 2:3] + ts * q[:, 3:4]))
    with np.errstate(divide="ignore", invalid="ignore"):
        vertex = np.where(np.abs(q3) > 1e-12, -q2 / (3.0 * q3), 0.0)
    vertex = np.clip(vertex, 0.0, t_end)
    ta = np.stack([np.zeros_like(q1), np.full_like(q1, t_end), vertex], axis=1)
    acc = q[:, 1:2] + ta * (2.0 * q[:, 2:3] + ta * 3.0 * q[:, 3:4])
    return v.min(axis=1), v.max(axis=1), np.abs(acc).max(axis=1)


def profile_grid(
    v0: np.ndarray, a0: np.ndarray, v_end: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Every (v0, a0, v_end) combination, in a fixed order; three arrays ``(n,)``."""
    g0, ga, ge = np.meshgrid(v0, a0, v_end, indexing="ij")
    return g0.ravel(), ga.ravel(), ge.ravel()


def ramp_grid(
    v0: np.ndarray,
    accels: np.ndarray,
    v_end: np.ndarray,
    horizon_s: float,
    delays_s: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Constant-acceleration ramps from every (delay, v0, a, v_end) that end in time.

    A ramp holds v0 until its delay d, drives v0 + a (t - d) until it reaches v_end at
    t_s = d + (v_end - v0) / a, then holds v_end. Kept are the combinations with
    v_end != v0, a of the sign of v_end - v0 and t_s <= ``horizon_s``, in (d, v0, a,
    v_end) grid order. A delay gives the manoeuvre that a ramp from t = 0 cannot: a
    slow turn, then hard acceleration out of it (or braking after a cruise).

    Args:
        v0, accels, v_end: grid values [m/s], [m/s^2], [m/s]; ``accels`` must be non-zero.
        horizon_s: the raw trajectory horizon T_h [s].
        delays_s: ramp start times d [s], each in [0, horizon_s); None: [0].

    Returns:
        ``(q (k, 4), settle_s (k,), start_s (k,))``: cubic coefficients (v0, a, 0, 0),
        the settle times and the start times [s], for :func:`speed` and :func:`arc_length`.
    """
    delays = np.zeros(1) if delays_s is None else np.asarray(delays_s, dtype=np.float64)
    g0, ga, ge = profile_grid(v0, accels, v_end)
    with np.errstate(divide="ignore", invalid="ignore"):
        ramp = (ge - g0) / ga
    qs, settles, starts = [], [], []
    for d in delays:
        ok = (ge != g0) & np.isfinite(ramp) & (ramp > 0) & (d + ramp <= horizon_s + 1e-9)
        k = int(ok.sum())
        qs.append(np.stack([g0[ok], ga[ok], np.zeros(k), np.zeros(k)], axis=-1))
        settles.append(d + ramp[ok])
        starts.append(np.full(k, d))
    return np.concatenate(qs), np.concatenate(settles), np.concatenate(starts)
