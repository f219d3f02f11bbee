"""State-lattice paths: cubic curvature spirals from the origin to ego-frame end nodes.

A path of length L is parameterised by the normalised arc length sigma = s / L in [0, 1].
Its tangent direction ("course") is the quartic

    theta(sigma) = theta_f * (3 sigma^2 - 2 sigma^3) + p * sigma^2 (1 - sigma)^2,

so the curvature kappa(s) = theta'(sigma) / L is a cubic in s with kappa(0) = 0 (the ego
drives straight at the start), theta(1) = theta_f exactly, and kappa(L) = 0 (the path
ends straight, so paths chain smoothly, as in Gu et al.'s state lattice). The two
remaining unknowns, the shape coefficient p and the length L, are found by Newton's
method on the end position

    x_f = L * integral_0^1 cos(theta(sigma)) d sigma,  y_f = L * integral_0^1 sin(...),

with the 2x2 Jacobian in closed form. The solver is vectorised over the whole batch of
end nodes; only the Newton iterations themselves loop in Python.

The dense path tables (:func:`build_path_table`) and their look-ups
(:meth:`PathTable.poses`) run as numba kernels that replay the NumPy expressions they
replace operation by operation, so every value is the same to the bit: only IEEE-exact
arithmetic and cos/sin (libm under both on this machine) are compiled; ``sigma ** 3``
(NumPy's power: SVML) and the straight continuation (tan, arctan, exp) stay in NumPy.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np

__all__ = [
    "SpiralSolution",
    "course",
    "curvature",
    "solve_spirals",
    "solve_spirals_one_at_a_time",
    "PathTable",
    "build_path_table",
    "continue_straight",
]

# Gauss-Legendre rule on [0, 1] for the end-point integrals (exact to ~1e-12 for the
# smooth integrands here; see tests/test_lattice.py).
_GL_NODES, _GL_WEIGHTS = np.polynomial.legendre.leggauss(32)
_GL_S = 0.5 * (_GL_NODES + 1.0)
_GL_W = 0.5 * _GL_WEIGHTS
# A short rule for sub-segment integrals of the dense path tables.
_GL4_NODES, _GL4_WEIGHTS = np.polynomial.legendre.leggauss(4)
_GL4_NODES_P1 = _GL4_NODES + 1.0  # the nodes shifted to [0, 2], as the tables use them


def course(sigma: np.ndarray, heading_end: np.ndarray, p: np.ndarray) -> np.ndarray:
    """Return the path's tangent direction theta(sigma) [rad]; inputs broadcast."""
    s2 = sigma * sigma
    return heading_end * (3.0 * s2 - 2.0 * s2 * sigma) + p * s2 * (1.0 - sigma) ** 2


def curvature(
    sigma: np.ndarray, heading_end: np.ndarray, p: np.ndarray, length: np.ndarray
) -> np.ndarray:
    """Return the path curvature kappa at sigma [1/m] (left turns positive)."""
    dtheta = heading_end * (6.0 * sigma - 6.0 * sigma**2) + p * (
        2.0 * sigma - 6.0 * sigma**2 + 4.0 * sigma**3
    )
    return dtheta / length


@numba.njit(cache=True)
def _course1(sigma: float, heading_end: float, p: float) -> float:
    """:func:`course` of one sigma, in its order of operations [rad]."""
    s2 = sigma * sigma
    rest = 1.0 - sigma
    return heading_end * (3.0 * s2 - 2.0 * s2 * sigma) + p * s2 * (rest * rest)


@numba.njit(cache=True)
def clip01(q: float) -> float:
    """``np.clip(q, 0.0, 1.0)`` of one value, NumPy's rule: NaN passes, ties keep the bound."""
    if q != q:
        return q
    q = q if q > 0.0 else 0.0
    return q if q < 1.0 else 1.0


@numba.njit(cache=True)
def _sigma_kernel(path: np.ndarray, s: np.ndarray, length: np.ndarray, sigma: np.ndarray) -> None:
    """sigma = clip(s / L, 0, 1) per point; all arrays flat ``(n,)``, written in place."""
    for i in range(s.size):
        sigma[i] = clip01(s[i] / length[path[i]])


@numba.njit(cache=True)
def _curvature_kernel(
    path: np.ndarray,
    sigma: np.ndarray,
    sigma3: np.ndarray,
    heading_end: np.ndarray,
    p: np.ndarray,
    length: np.ndarray,
    kappa: np.ndarray,
) -> None:
    """:func:`curvature` per point [1/m] from sigma and NumPy's ``sigma ** 3`` (flat ``(n,)``)."""
    for i in range(sigma.size):
        j = path[i]
        kappa[i] = curvature1(sigma[i], sigma3[i], heading_end[j], p[j], length[j])


@numba.njit(cache=True)
def curvature1(sigma: float, sigma3: float, heading_end: float, p: float, length: float) -> float:
    """:func:`curvature` of one sigma [1/m], in its order of operations, from NumPy's
    ``sigma ** 3`` (its power is SVML's, not libm's)."""
    sq = sigma * sigma
    dtheta = heading_end * (6.0 * sigma - 6.0 * sq) + p * (2.0 * sigma - 6.0 * sq + 4.0 * sigma3)
    return dtheta / length


@numba.njit(cache=True)
def _poses_kernel(
    path: np.ndarray,
    s: np.ndarray,
    heading_end: np.ndarray,
    p: np.ndarray,
    length: np.ndarray,
    tab: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray],
    gl: tuple[np.ndarray, np.ndarray],
    out: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray],
) -> None:
    """The look-up of :meth:`PathTable.poses` before the straight continuation.

    ``path``, ``s`` and the five outputs (x, y [m], course, yaw [rad], distance past the
    path's end [m]) are flat ``(n,)``; ``tab`` holds the table's x, y, yaw and dyaw/ds
    ``(paths, M + 1)``; ``gl`` the 4-point rule's shifted nodes and weights ``(4,)``.
    """
    tab_x, tab_y, tab_yaw, tab_dyaw = tab
    nodes1, weights = gl
    x, y, course_out, yaw, past = out
    m = tab_x.shape[1] - 1
    for i in range(s.size):
        j = path[i]
        L, he, pp = length[j], heading_end[j], p[j]
        sigma = clip01(s[i] / L)
        d = s[i] - L
        past[i] = d if (d > 0.0 or d != d) else 0.0  # np.maximum(s - L, 0.0)
        k = int(sigma * m)
        if k > m - 1:
            k = m - 1
        sig0 = k / m
        h = sigma - sig0
        hh = 0.5 * h
        # 4-point Gauss-Legendre over [sig0, sigma]; sums from 0.0 in node order, as
        # NumPy's sum over the short last axis adds them.
        cx = 0.0
        cy = 0.0
        for q in range(4):
            th_n = _course1(sig0 + hh * nodes1[q], he, pp)
            cx += math.cos(th_n) * weights[q]
            cy += math.sin(th_n) * weights[q]
        x[i] = tab_x[j, k] + cx * 0.5 * h * L
        y[i] = tab_y[j, k] + cy * 0.5 * h * L
        course_out[i] = _course1(sigma, he, pp)
        # Cubic Hermite for yaw on [sig0, sig0 + 1/m], derivative in sigma = L dyaw/ds.
        ds_seg = L / m
        u = h * m
        d0 = tab_dyaw[j, k] * ds_seg
        d1 = tab_dyaw[j, k + 1] * ds_seg
        u2 = u * u
        u3 = u * u * u
        yaw[i] = (
            (2.0 * u3 - 3.0 * u2 + 1.0) * tab_yaw[j, k]
            + (u3 - 2.0 * u2 + u) * d0
            + (-2.0 * u3 + 3.0 * u2) * tab_yaw[j, k + 1]
            + (u3 - u2) * d1
        )


@numba.njit(cache=True)
def _any_past_kernel(path: np.ndarray, s_rows: np.ndarray, length: np.ndarray) -> bool:
    """Whether ``s_rows[r, c] - length[path[r]] > 0`` anywhere (NaN is not past)."""
    for r in range(path.size):
        L = length[path[r]]
        for c in range(s_rows.shape[1]):
            if s_rows[r, c] - L > 0.0:
                return True
    return False


def _flat_points(path: np.ndarray, s: np.ndarray) -> tuple[np.ndarray, np.ndarray, tuple[int, ...]]:
    """``path`` and ``s`` broadcast together, flat: int64 and float64 ``(n,)``, and the shape."""
    pb, sb = np.broadcast_arrays(np.asarray(path, dtype=np.int64), np.asarray(s, dtype=np.float64))
    return np.ascontiguousarray(pb).reshape(-1), np.ascontiguousarray(sb).reshape(-1), sb.shape


@dataclass(frozen=True)
class SpiralSolution:
    """Solved spirals, one entry per end node; arrays of shape ``(n,)``."""

    end_x: np.ndarray
    """End-node forward position [m]."""
    end_y: np.ndarray
    """End-node lateral position [m], left positive."""
    end_heading: np.ndarray
    """End-node heading [rad]."""
    p: np.ndarray
    """Shape coefficient of the course polynomial [rad]."""
    length: np.ndarray
    """Path length L [m]."""
    converged: np.ndarray
    """True where the end position residual fell below the tolerance."""
    iterations: np.ndarray
    """Newton iterations used (max_iter where not converged)."""
    residual_m: np.ndarray
    """Final end-position error [m]."""


def _end_integrals(
    heading_end: np.ndarray, p: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """C = int cos theta, S = int sin theta and their derivatives in p, each ``(n,)``."""
    theta = course(_GL_S[None, :], heading_end[:, None], p[:, None])
    cos_t, sin_t = np.cos(theta), np.sin(theta)
    w_dp = (_GL_S * _GL_S * (1.0 - _GL_S) ** 2) * _GL_W  # d theta / d p, times weights
    c = cos_t @ _GL_W
    s = sin_t @ _GL_W
    dc_dp = -(sin_t @ w_dp)
    ds_dp = cos_t @ w_dp
    return c, s, dc_dp, ds_dp


def solve_spirals(
    end_x: np.ndarray,
    end_y: np.ndarray,
    end_heading: np.ndarray,
    max_iter: int = 40,
    tol_m: float = 1e-6,
) -> SpiralSolution:
    """Solve a batch of spirals from the origin (heading 0, kappa 0) to the end nodes.

    Args:
        end_x, end_y: end positions [m], shape ``(n,)``; end_x must be > 0.
        end_heading: end headings [rad], shape ``(n,)``.
        max_iter: Newton iterations before giving up on a node.
        tol_m: end-position residual [m] that counts as converged.

    Returns:
        A :class:`SpiralSolution`. Nodes that do not converge keep their last iterate and
        ``converged=False``; callers must count and drop them.
    """
    x = np.asarray(end_x, dtype=np.float64)
    y = np.asarray(end_y, dtype=np.float64)
    th = np.asarray(end_heading, dtype=np.float64)
    chord = np.hypot(x, y)
    # Initial guess: Nagy & Kelly's length estimate, and p from the small-angle
    # expansion S(p) ~ theta_f / 2 + p / 30 = y / L.
    length = chord * (1.0 + th * th / 5.0)
    p = 30.0 * (y / length - th / 2.0)
    p = np.clip(p, -20.0, 20.0)

    iterations = np.full(x.shape, max_iter, dtype=np.int64)
    active = np.ones(x.shape, dtype=bool)
    residual = np.full(x.shape, np.inf)
    for it in range(max_iter + 1):
        idx = np.flatnonzero(active)
        if idx.size == 0:
            break
        c, s, dc, ds = _end_integrals(th[idx], p[idx])
        L = length[idx]
        f0 = L * c - x[idx]
        f1 = L * s - y[idx]
        res = np.hypot(f0, f1)
        residual[idx] = res
        done = res < tol_m
        iterations[idx[done]] = it
        active[idx[done]] = False
        if it == max_iter:
            break
        keep = ~done
        idx, L, c, s, dc, ds, f0, f1 = (a[keep] for a in (idx, L, c, s, dc, ds, f0, f1))
        # J = [[L dc, c], [L ds, s]];  delta = -J^-1 f
        det = L * (dc * s - c * ds)
        bad = ~np.isfinite(det) | (np.abs(det) < 1e-14)
        det = np.where(bad, 1.0, det)
        dp = -(s * f0 - c * f1) / det
        dl = -(-L * ds * f0 + L * dc * f1) / det
        # Damping: bounded shape change, and never shrink L by more than half a step.
        dp = np.clip(dp, -2.0, 2.0)
        new_l = np.maximum(L + dl, 0.5 * L)
        p[idx] = np.where(bad, np.nan, p[idx] + dp)
        length[idx] = np.where(bad, np.nan, new_l)
        active[idx[bad]] = False
    converged = np.isfinite(residual) & (residual < tol_m) & np.isfinite(p)
    return SpiralSolution(
        end_x=x,
        end_y=y,
        end_heading=th,
        p=p,
        length=length,
        converged=converged,
        iterations=iterations,
        residual_m=residual,
    )


def solve_spirals_one_at_a_time(
    end_x: np.ndarray,
    end_y: np.ndarray,
    end_heading: np.ndarray,
    max_iter: int = 40,
    tol_m: float = 1e-6,
) -> SpiralSolution:
    """The same solver called once per end node (the benchmark's baseline)."""
    parts = [
        solve_spirals(end_x[i : i + 1], end_y[i : i + 1], end_heading[i : i + 1], max_iter, tol_m)
        for i in range(len(end_x))
    ]
    fields = SpiralSolution.__dataclass_fields__
    return SpiralSolution(**{k: np.concatenate([getattr(q, k) for q in parts]) for k in fields})


def continue_straight(
    x: np.ndarray,
    y: np.ndarray,
    course_end: np.ndarray,
    yaw_end: np.ndarray,
    past_m: np.ndarray,
    cg_to_rear_m: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Continue a path straight ``past_m`` [m] beyond its end state (all arrays one shape).

    A path ends with zero curvature, so the straight line along its end course is the
    lattice's own continuation: a second primitive (the straight path) chained on with
    continuous curvature. The centre of gravity moves along the end course; the yaw
    relaxes towards it by d psi / ds = sin(theta - psi) / l_r, whose exact solution for a
    constant theta is tan(beta / 2) = tan(beta_end / 2) exp(-d / l_r), beta = theta - psi.

    Returns:
        ``(x, y, yaw)`` [m, m, rad] at distance ``past_m`` beyond the end state; where
        ``past_m`` is 0 they equal the inputs.
    """
    beta_end = course_end - yaw_end
    beta = 2.0 * np.arctan(np.tan(0.5 * beta_end) * np.exp(-past_m / cg_to_rear_m))
    return (
        x + past_m * np.cos(course_end),
        y + past_m * np.sin(course_end),
        course_end - beta,
    )


@numba.njit(cache=True)
def _straight_arguments(
    course_end: np.ndarray, yaw_end: np.ndarray, past_m: np.ndarray, cg_to_rear_m: float
) -> tuple[np.ndarray, np.ndarray]:
    """beta_end / 2 [rad] and -past / l_r, the arguments of tan and exp in
    :func:`continue_straight` (flat ``(n,)`` each)."""
    half_beta = np.empty(course_end.size)
    decay = np.empty(course_end.size)
    for i in range(course_end.size):
        half_beta[i] = 0.5 * (course_end[i] - yaw_end[i])
        decay[i] = -past_m[i] / cg_to_rear_m
    return half_beta, decay


@numba.njit(cache=True)
def _straight_finish(
    x: np.ndarray,
    y: np.ndarray,
    course_end: np.ndarray,
    yaw: np.ndarray,
    past_m: np.ndarray,
    atan_term: np.ndarray,
) -> None:
    """The rest of :func:`continue_straight` in place, from NumPy's arctan(tan * exp).

    A point not past the end (0 m) keeps x and y unless one is zero (x + 0 cos = x
    for any other x; a zero may change sign) or its course is not finite: those
    cos and sin are skipped, the same floats."""
    for i in range(x.size):
        ce = course_end[i]
        if past_m[i] != 0.0 or x[i] == 0.0 or y[i] == 0.0 or not abs(ce) < math.inf:
            x[i] = x[i] + past_m[i] * math.cos(ce)
            y[i] = y[i] + past_m[i] * math.sin(ce)
        yaw[i] = ce - 2.0 * atan_term[i]


def _continue_straight_in_place(
    x: np.ndarray,
    y: np.ndarray,
    course_end: np.ndarray,
    yaw: np.ndarray,
    past_m: np.ndarray,
    cg_to_rear_m: float,
) -> None:
    """:func:`continue_straight` on flat float64 arrays, writing x, y and yaw in place:
    the same floats, with NumPy computing only tan, exp and arctan (SVML here)."""
    half_beta, decay = _straight_arguments(course_end, yaw, past_m, cg_to_rear_m)
    t = np.tan(half_beta)
    t *= np.exp(decay)
    np.arctan(t, out=t)
    _straight_finish(x, y, course_end, yaw, past_m, t)


@dataclass(frozen=True)
class PathTable:
    """Dense tables of solved paths for fast exact look-ups; arrays ``(n_paths, M + 1)``.

    ``x``, ``y`` are exact cumulative integrals at the grid ``sigma = i / M``;
    ``yaw`` is the vehicle heading psi (see :func:`build_path_table`); ``max_slip``
    is the running maximum of |course - yaw| from the start up to each node.
    """

    heading_end: np.ndarray  # (n,)
    p: np.ndarray  # (n,)
    length: np.ndarray  # (n,)
    x: np.ndarray  # (n, M + 1)
    y: np.ndarray  # (n, M + 1)
    yaw: np.ndarray  # (n, M + 1)
    dyaw_ds: np.ndarray  # (n, M + 1)
    max_slip: np.ndarray  # (n, M + 1)
    cg_to_rear_m: float  # l_r [m], for the straight continuation past the end node

    @property
    def segments(self) -> int:
        """Number of grid segments M."""
        return self.x.shape[1] - 1

    def max_slip_until(self, path: np.ndarray, s: np.ndarray) -> np.ndarray:
        """Max |slip| [rad] on ``path`` over [0, s]; conservative (next grid node)."""
        m = self.segments
        k = np.clip(np.ceil(s / self.length[path] * m).astype(np.int64), 0, m)
        return self.max_slip[path, k]

    def curvature_at(self, path: np.ndarray, s: np.ndarray) -> np.ndarray:
        """Path curvature [1/m] at arc lengths ``s`` [m] on ``path`` (same shape); 0 past
        the end (the straight continuation). The cheap part of :meth:`states`.

        The same floats as :func:`curvature` of ``clip(s / L, 0, 1)``: two kernels around
        NumPy's own ``sigma ** 3``."""
        pf, sf, shape = _flat_points(path, s)
        sigma = np.empty(sf.size)
        _sigma_kernel(pf, sf, self.length, sigma)
        kappa = np.empty(sf.size)
        _curvature_kernel(pf, sigma, sigma**3, self.heading_end, self.p, self.length, kappa)
        return kappa.reshape(shape)

    def poses(
        self, path: np.ndarray, s: np.ndarray, continue_past: bool | None = None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`states` without the curvature: ``(x, y, course, yaw)`` [m, m, rad, rad]
        at arc lengths ``s`` [m] on paths ``path`` (broadcast together; that shape).

        Past the end node (s > L) the path continues straight (:func:`continue_straight`),
        which is applied to every point of the call when any of them is past it (the
        yaw of a point not past changes in its last bits). ``continue_past`` overrides
        that choice, for callers that split one batch of points into several calls.
        """
        pf, sf, shape = _flat_points(path, s)
        x, y, th, yaw, past = (np.empty(sf.size) for _ in range(5))
        tab = (self.x, self.y, self.yaw, self.dyaw_ds)
        gl = (_GL4_NODES_P1, _GL4_WEIGHTS)
        _poses_kernel(pf, sf, self.heading_end, self.p, self.length, tab, gl, (x, y, th, yaw, past))
        if continue_past is None:
            continue_past = bool(np.any(past > 0.0))
        if continue_past:  # tan, exp, arctan: NumPy's (SVML)
            _continue_straight_in_place(x, y, th, yaw, past, self.cg_to_rear_m)
        return x.reshape(shape), y.reshape(shape), th.reshape(shape), yaw.reshape(shape)

    def any_past_end(self, path: np.ndarray, s_rows: np.ndarray) -> bool:
        """Whether any arc length of ``s_rows (k, N + 1)`` [m] lies past the end of its
        row's path ``path (k,)``: ``np.any(np.maximum(s - L, 0) > 0)``, without arrays."""
        return bool(
            _any_past_kernel(np.ascontiguousarray(path, dtype=np.int64), s_rows, self.length)
        )

    def states(
        self, path: np.ndarray, s: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Look up states at arc lengths ``s`` [m] on paths ``path`` (same shape).

        Returns ``(x, y, course, yaw, curvature)`` in metres, radians and 1/m. x and y are
        exact (Gauss-Legendre on the last sub-segment); yaw is a cubic Hermite
        interpolation of the integrated yaw (error O(h^4)). Beyond the path's length the
        path continues straight (:func:`continue_straight`, curvature 0).
        """
        x, y, th, yaw = self.poses(path, s)
        return x, y, th, yaw, self.curvature_at(path, s)


@numba.njit(cache=True)
def _path_table_kernel(  # type: ignore[no-untyped-def]
    paths, nodes, weights, rk, sig, steps, cg_to_rear_m, out
):
    """Fill the tables of :func:`build_path_table` in place, path by path.

    ``paths``: heading_end, p, length ``(n,)``; ``nodes (M, 4)``: the 4-point rule's
    nodes per segment; ``weights (4,)``; ``rk (M, 3, 3)``: per RK4 step, for sigma at its
    start, middle and end, the scalars (3 s^2 - 2 s^3, s^2, (1 - s) ** 2) of
    :func:`course` as NumPy computes them for a scalar sigma (its ``** 2`` is libm's
    pow there, not a product); ``sig (M + 1,)``; ``steps``: (0.5 / M, h, h / 2, h / 6);
    ``out``: x, y, yaw, dyaw/ds, max slip ``(n, M + 1)``. The same floats as the
    NumPy expressions of :func:`build_path_table`, in their order.
    """
    heading_end, p, length = paths
    seg_scale, hs, h2, h6 = steps
    x, y, yaw, dyaw, max_slip = out
    m = nodes.shape[0]
    for n in range(heading_end.size):
        he, pp, L = heading_end[n], p[n], length[n]
        # Cumulative GL integrals of cos/sin theta (np.cumsum: from the first segment).
        ax = 0.0
        ay = 0.0
        x[n, 0] = 0.0
        y[n, 0] = 0.0
        for i in range(m):
            cx = 0.0
            cy = 0.0
            for q in range(4):
                th = _course1(nodes[i, q], he, pp)
                cx += math.cos(th) * weights[q]
                cy += math.sin(th) * weights[q]
            sx = cx * seg_scale * L
            sy = cy * seg_scale * L
            ax = sx if i == 0 else ax + sx
            ay = sy if i == 0 else ay + sy
            x[n, i + 1] = ax
            y[n, i + 1] = ay
        # RK4 for d psi / d sigma = L sin(theta(sigma) - psi) / l_r.
        psi = 0.0
        yaw[n, 0] = 0.0
        for i in range(m):
            th0 = he * rk[i, 0, 0] + pp * rk[i, 0, 1] * rk[i, 0, 2]
            thm = he * rk[i, 1, 0] + pp * rk[i, 1, 1] * rk[i, 1, 2]
            th1 = he * rk[i, 2, 0] + pp * rk[i, 2, 1] * rk[i, 2, 2]
            k1 = L * math.sin(th0 - psi) / cg_to_rear_m
            k2 = L * math.sin(thm - (psi + h2 * k1)) / cg_to_rear_m
            k3 = L * math.sin(thm - (psi + h2 * k2)) / cg_to_rear_m
            k4 = L * math.sin(th1 - (psi + hs * k3)) / cg_to_rear_m
            psi = psi + h6 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
            yaw[n, i + 1] = psi
        # Slip, dyaw/ds and the running max of |slip| (np.maximum.accumulate: NaN stays).
        mx = 0.0
        for i in range(m + 1):
            slip = _course1(sig[i], he, pp) - yaw[n, i]
            dyaw[n, i] = math.sin(slip) / cg_to_rear_m
            a = abs(slip)
            if i == 0 or (mx == mx and not mx >= a):
                mx = a
            max_slip[n, i] = mx


def _rk4_course_terms(sig: np.ndarray, hs: float) -> np.ndarray:
    """``(M, 3, 3)``: for each RK4 step's sigma at start, middle and end, the scalars
    (3 s^2 - 2 s^3, s^2, (1 - s) ** 2) that :func:`course` computes for a NumPy scalar
    sigma, with NumPy scalars (so ``** 2`` is their pow)."""
    out = np.empty((sig.size - 1, 3, 3))
    for i in range(sig.size - 1):
        s0 = sig[i]
        for j, sg in enumerate((s0, s0 + hs / 2, s0 + hs)):
            s2 = sg * sg
            out[i, j] = (3.0 * s2 - 2.0 * s2 * sg, s2, (1.0 - sg) ** 2)
    return out


def build_path_table(sol: SpiralSolution, cg_to_rear_m: float, segments: int = 512) -> PathTable:
    """Tabulate converged spirals on a dense sigma grid.

    The vehicle heading (yaw) psi is not the path's course theta: in highway-env's
    kinematic bicycle the centre of gravity moves along psi + beta, and
    d psi / ds = sin(beta) / l_r with beta = theta - psi. Following the path therefore
    means integrating d psi / ds = sin(theta(s) - psi) / l_r from psi(0) = 0 (the path
    starts straight, so beta(0) = 0). This depends on geometry only, not on speed. It is
    integrated with classical RK4 on the same grid. One kernel pass per path
    (:func:`_path_table_kernel`; NumPy's ``(n, M, 4)`` temporaries were 57 MB each).

    Args:
        sol: solutions; only entries with ``converged`` should be passed.
        cg_to_rear_m: l_r [m].
        segments: M, grid segments per path.

    Returns:
        A :class:`PathTable` with arrays of shape ``(n, M + 1)``.
    """
    m = segments
    he, pp, L = (
        np.ascontiguousarray(a, dtype=np.float64) for a in (sol.end_heading, sol.p, sol.length)
    )
    n = he.shape[0]
    sig = np.linspace(0.0, 1.0, m + 1)
    nodes = sig[:-1, None] + (0.5 / m) * (_GL4_NODES + 1.0)  # (M, 4)
    hs = 1.0 / m
    x, y, yaw, dyaw_ds, max_slip = (np.empty((n, m + 1)) for _ in range(5))
    _path_table_kernel(
        (he, pp, L),
        nodes,
        _GL4_WEIGHTS,
        _rk4_course_terms(sig, hs),
        sig,
        (0.5 / m, hs, hs / 2, hs / 6.0),
        cg_to_rear_m,
        (x, y, yaw, dyaw_ds, max_slip),
    )
    return PathTable(
        heading_end=sol.end_heading,
        p=sol.p,
        length=sol.length,
        x=x,
        y=y,
        yaw=yaw,
        dyaw_ds=dyaw_ds,
        max_slip=max_slip,
        cg_to_rear_m=cg_to_rear_m,
    )
