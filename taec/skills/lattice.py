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
"""

from __future__ import annotations

from dataclasses import dataclass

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
        the end (the straight continuation). The cheap part of :meth:`states`."""
        L = self.length[path]
        sigma = np.clip(s / L, 0.0, 1.0)
        return curvature(sigma, self.heading_end[path], self.p[path], L)

    def states(
        self, path: np.ndarray, s: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Look up states at arc lengths ``s`` [m] on paths ``path`` (same shape).

        Returns ``(x, y, course, yaw, curvature)`` in metres, radians and 1/m. x and y are
        exact (Gauss-Legendre on the last sub-segment); yaw is a cubic Hermite
        interpolation of the integrated yaw (error O(h^4)). Beyond the path's length the
        path continues straight (:func:`continue_straight`, curvature 0).
        """
        m = self.segments
        L = self.length[path]
        he = self.heading_end[path]
        pp = self.p[path]
        sigma = np.clip(s / L, 0.0, 1.0)
        # Past the end node (s > L) the path continues straight, see continue_straight.
        past = np.maximum(s - L, 0.0)
        k = np.minimum((sigma * m).astype(np.int64), m - 1)
        sig0 = k / m
        h = sigma - sig0  # in sigma units
        # Exact integral over [sig0, sigma] with 4-point Gauss-Legendre.
        nodes = sig0[..., None] + 0.5 * h[..., None] * (_GL4_NODES + 1.0)
        th_n = course(nodes, he[..., None], pp[..., None])
        wx = (np.cos(th_n) * _GL4_WEIGHTS).sum(-1) * 0.5 * h * L
        wy = (np.sin(th_n) * _GL4_WEIGHTS).sum(-1) * 0.5 * h * L
        x = self.x[path, k] + wx
        y = self.y[path, k] + wy
        th = course(sigma, he, pp)
        kap = curvature(sigma, he, pp, L)
        # Cubic Hermite for yaw on [sig0, sig0 + 1/m], derivative in sigma = L dyaw/ds.
        ds_seg = L / m
        u = h * m
        y0, y1 = self.yaw[path, k], self.yaw[path, k + 1]
        d0 = self.dyaw_ds[path, k] * ds_seg
        d1 = self.dyaw_ds[path, k + 1] * ds_seg
        u2, u3 = u * u, u * u * u
        yaw = (
            (2 * u3 - 3 * u2 + 1) * y0
            + (u3 - 2 * u2 + u) * d0
            + (-2 * u3 + 3 * u2) * y1
            + (u3 - u2) * d1
        )
        if np.any(past > 0.0):
            x, y, yaw = continue_straight(x, y, th, yaw, past, self.cg_to_rear_m)
        return x, y, th, yaw, kap


def build_path_table(sol: SpiralSolution, cg_to_rear_m: float, segments: int = 512) -> PathTable:
    """Tabulate converged spirals on a dense sigma grid.

    The vehicle heading (yaw) psi is not the path's course theta: in highway-env's
    kinematic bicycle the centre of gravity moves along psi + beta, and
    d psi / ds = sin(beta) / l_r with beta = theta - psi. Following the path therefore
    means integrating d psi / ds = sin(theta(s) - psi) / l_r from psi(0) = 0 (the path
    starts straight, so beta(0) = 0). This depends on geometry only, not on speed. It is
    integrated with classical RK4 on the same grid.

    Args:
        sol: solutions; only entries with ``converged`` should be passed.
        cg_to_rear_m: l_r [m].
        segments: M, grid segments per path.

    Returns:
        A :class:`PathTable` with arrays of shape ``(n, M + 1)``.
    """
    m = segments
    he, pp, L = sol.end_heading, sol.p, sol.length
    n = he.shape[0]
    sig = np.linspace(0.0, 1.0, m + 1)
    # Exact cumulative integrals of cos/sin theta, per segment with 4-point GL.
    a = sig[:-1]
    nodes = a[:, None] + (0.5 / m) * (_GL4_NODES + 1.0)  # (M, 4)
    th_n = course(nodes[None], he[:, None, None], pp[:, None, None])  # (n, M, 4)
    seg_x = (np.cos(th_n) * _GL4_WEIGHTS).sum(-1) * (0.5 / m) * L[:, None]
    seg_y = (np.sin(th_n) * _GL4_WEIGHTS).sum(-1) * (0.5 / m) * L[:, None]
    x = np.concatenate([np.zeros((n, 1)), np.cumsum(seg_x, axis=1)], axis=1)
    y = np.concatenate([np.zeros((n, 1)), np.cumsum(seg_y, axis=1)], axis=1)

    # RK4 for d psi / d sigma = L * sin(theta(sigma) - psi) / l_r.
    def f(sg: np.ndarray, psi: np.ndarray) -> np.ndarray:
        return L * np.sin(course(sg, he, pp) - psi) / cg_to_rear_m

    yaw = np.zeros((n, m + 1))
    psi = np.zeros(n)
    hs = 1.0 / m
    for i in range(m):
        s0 = sig[i]
        k1 = f(s0, psi)
        k2 = f(s0 + hs / 2, psi + hs / 2 * k1)
        k3 = f(s0 + hs / 2, psi + hs / 2 * k2)
        k4 = f(s0 + hs, psi + hs * k3)
        psi = psi + hs / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        yaw[:, i + 1] = psi
    theta_grid = course(sig[None], he[:, None], pp[:, None])
    slip = theta_grid - yaw
    dyaw_ds = np.sin(slip) / cg_to_rear_m
    max_slip = np.maximum.accumulate(np.abs(slip), axis=1)
    return PathTable(
        heading_end=he,
        p=pp,
        length=L,
        x=x,
        y=y,
        yaw=yaw,
        dyaw_ds=dyaw_ds,
        max_slip=max_slip,
        cg_to_rear_m=cg_to_rear_m,
    )
