"""Skill diversity: do the library and the decoder span the smooth feasible manoeuvres?

The reference set is every manoeuvre of ``horizon`` steps of ``dt`` with steering linear in
time and constant acceleration that keeps the library's own limits (speed range, |a|,
|delta|, lateral acceleration), integrated by highway-env's kinematic bicycle
(:func:`taec.kinematics.rollout_np`) from (0, 0, 0, v0). A set of candidate end states
*covers* a reference end state when one candidate lies within a tolerance of it in
position, heading and speed (:func:`coverage`).

Lateral acceleration follows :mod:`taec.skills.compose`: v^2 |kappa| with kappa the curvature of
the path of the centre of gravity, d(course)/ds, course = heading + beta. For the bicycle,
beta = atan(l_r / L * tan(delta)) and d(heading)/ds = sin(beta) / l_r, so

    kappa = sin(beta) / l_r + (d beta / dt) / v,  a_lat = v^2 sin(beta) / l_r + v d beta/dt.

With constant steering the second term vanishes and kappa is the steady-state
``sin(beta) / l_r`` of :attr:`taec.params.VehicleParams.max_curvature_per_m`.
``curvature="yaw"`` keeps only the first term (see :func:`lateral_accel`).

States are (x [m], y [m], heading [rad], v [m/s]) in the ego frame of the first state.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Literal

import numba
import numpy as np
from tqdm import tqdm

from taec.kinematics import Bicycle, rollout_np
from taec.params import DiversityParams, VehicleParams
from taec.skills.library import Skills
from taec.skills.library_kernels import wrap_angle

if TYPE_CHECKING:  # torch (via the VAE) is imported where the decoder is sampled: the
    # library stage uses only the numpy parts, and importing torch costs it 2-4 s
    from taec.vae.model import SkillVAE

__all__ = [
    "ReferenceSet",
    "lateral_accel",
    "reference_set",
    "reference_manoeuvres",
    "end_states_of_library",
    "latent_samples",
    "decoder_skills",
    "decoder_end_states",
    "max_lateral_accel",
    "covered_mask",
    "coverage",
    "diversity_rows",
    "diversity_metrics",
]

_EPS = 1e-9

Curvature = Literal["course", "yaw"]


def _wrap(a: np.ndarray) -> np.ndarray:
    """Wrap angles to (-pi, pi] (as :mod:`taec.skills.library` does)."""
    return np.pi - np.mod(np.pi - a, 2.0 * np.pi)


def _symmetric_grid(limit: float, count: int) -> np.ndarray:
    """``linspace(-limit, limit, count)``; a single value is the centre, 0."""
    if count < 1:
        raise ValueError(f"grid count must be >= 1, got {count}")
    if count == 1:
        return np.zeros(1)
    return np.linspace(-limit, limit, count)


def lateral_accel(
    v: np.ndarray,
    steer: np.ndarray,
    steer_rate: np.ndarray,
    vehicle: VehicleParams,
    curvature: Curvature = "course",
) -> np.ndarray:
    """Signed lateral acceleration v^2 kappa [m/s^2] of the bicycle's centre of gravity.

    Args:
        v: speed [m/s].
        steer: front-wheel steering delta [rad].
        steer_rate: d delta / dt [rad/s].
        vehicle: l_r and L.
        curvature: ``"course"`` (default, as :mod:`taec.skills.compose` checks the library):
            kappa = d(heading + beta)/ds, so a_lat = v^2 sin(beta)/l_r + v d beta/dt;
            ``"yaw"``: kappa = sin(beta)/l_r only (the steady-state curvature).

    Returns:
        The broadcast shape of the inputs.
    """
    r = vehicle.cg_to_rear_m / vehicle.length_m
    tan_d = np.tan(steer)
    beta = np.arctan(r * tan_d)
    out = np.asarray(v) ** 2 * np.sin(beta) / vehicle.cg_to_rear_m
    if curvature == "yaw":
        return out
    if curvature != "course":
        raise ValueError(f"curvature must be 'course' or 'yaw', got {curvature!r}")
    # d beta / d delta = r sec^2(delta) / (1 + r^2 tan^2(delta)).
    dbeta = r * (1.0 + tan_d**2) / (1.0 + (r * tan_d) ** 2) * steer_rate
    return out + np.asarray(v) * dbeta


@dataclass(frozen=True)
class ReferenceSet:
    """The kept reference manoeuvres; per-manoeuvre arrays have ``N`` rows."""

    steer0: np.ndarray
    """(N,) steering at t = 0 [rad]."""
    steer_end: np.ndarray
    """(N,) steering at t = T dt [rad] (the line's end; the last control is at (T-1) dt)."""
    accel: np.ndarray
    """(N,) constant acceleration [m/s^2]."""
    controls: np.ndarray
    """(N, T, 2) (acceleration [m/s^2], steering [rad]) at t = k dt, k = 0..T-1."""
    states: np.ndarray
    """(N, T + 1, 4) integrated states, float64."""
    candidates: int
    """Grid size before filtering."""
    dropped: dict[str, int]
    """Candidates dropped per reason (speed first, then lateral acceleration)."""

    @property
    def end(self) -> np.ndarray:
        """(N, 4) end states (x [m], y [m], heading [rad], v [m/s]), heading wrapped."""
        e = self.states[:, -1].copy()
        e[:, 2] = _wrap(e[:, 2])
        return e

    @property
    def n(self) -> int:
        """Number of kept manoeuvres."""
        return int(self.accel.shape[0])


def reference_set(
    vehicle: VehicleParams,
    v0: float,
    horizon: int,
    n_steer: int,
    n_rate: int,
    n_accel: int,
    curvature: Curvature = "course",
) -> ReferenceSet:
    """Smooth feasible manoeuvres of ``horizon`` steps from (0, 0, 0, v0).

    Candidates are the full grid of delta(0) in ``linspace(-d_max, d_max, n_steer)``,
    delta(T dt) in ``linspace(-d_max, d_max, n_rate)`` (so the steering rate is
    (delta(T dt) - delta(0)) / (T dt)) and a in ``linspace(-a_max, a_max, n_accel)``; a
    grid of count 1 is {0}. Steering is linear, so |delta| <= d_max on the whole window
    by construction; |a| <= a_max likewise. Kept are those whose speed stays in
    [v_min, v_max] (dropped, not clipped; the bicycle's speed clip never fires) and whose
    |lateral acceleration| (:func:`lateral_accel`) is <= ``lat_accel_max_mps2`` at
    every t = k dt, k = 0..T, as :mod:`taec.skills.compose` checks the library at its states.

    Args:
        vehicle: limits and geometry.
        v0: initial speed [m/s], within the speed range.
        horizon: T [steps] of ``vehicle.dt_s``.
        n_steer, n_rate, n_accel: grid counts (see above).
        curvature: the lateral-acceleration definition, see :func:`lateral_accel`.

    Returns:
        A :class:`ReferenceSet`, in grid order (delta0, delta_end, a).
    """
    if horizon < 1:
        raise ValueError(f"horizon must be >= 1 step, got {horizon}")
    if not vehicle.speed_min_mps - _EPS <= v0 <= vehicle.speed_max_mps + _EPS:
        raise ValueError(
            f"v0 = {v0} m/s is outside [{vehicle.speed_min_mps}, {vehicle.speed_max_mps}]"
        )
    dt = vehicle.dt_s
    d0, d1, acc = np.meshgrid(
        _symmetric_grid(vehicle.steer_max_rad, n_steer),
        _symmetric_grid(vehicle.steer_max_rad, n_rate),
        _symmetric_grid(vehicle.accel_max_mps2, n_accel),
        indexing="ij",
    )
    d0, d1, acc = d0.ravel(), d1.ravel(), acc.ravel()
    candidates = d0.size
    # Speed is linear in t: its extremes are at the ends.
    v_end = v0 + acc * horizon * dt
    speed_ok = (v_end >= vehicle.speed_min_mps - _EPS) & (v_end <= vehicle.speed_max_mps + _EPS)
    rate = (d1 - d0) / (horizon * dt)  # [rad/s]
    t = np.arange(horizon + 1) * dt  # (T + 1,)
    lat_ok = _max_abs_lateral_accel(d0, rate, acc, n_accel, v0, t, vehicle, curvature) <= (
        vehicle.lat_accel_max_mps2 + _EPS
    )
    keep = speed_ok & lat_ok
    steer = d0[keep, None] + rate[keep, None] * t  # (kept, T + 1)
    controls = np.stack(
        [np.broadcast_to(acc[keep, None], (int(keep.sum()), horizon)), steer[:, :horizon]],
        axis=-1,
    )
    state0 = np.zeros((controls.shape[0], 4))
    state0[:, 3] = v0
    states = rollout_np(state0, controls, Bicycle.from_params(vehicle))
    return ReferenceSet(
        steer0=d0[keep],
        steer_end=d1[keep],
        accel=acc[keep],
        controls=controls,
        states=states,
        candidates=candidates,
        dropped={
            "speed_range": int((~speed_ok).sum()),
            "lateral_accel": int((speed_ok & ~lat_ok).sum()),
        },
    )


def _max_abs_lateral_accel(
    d0: np.ndarray,
    rate: np.ndarray,
    acc: np.ndarray,
    n_accel: int,
    v0: float,
    t: np.ndarray,
    vehicle: VehicleParams,
    curvature: Curvature,
) -> np.ndarray:
    """``np.max(np.abs(lateral_accel(v, steer, rate, ...)), axis=1)`` [m/s^2] of every
    candidate ``(n,)`` of :func:`reference_set`, with steer = d0 + rate t and
    v = v0 + acc t at ``t (T + 1,)`` [s]: the same floats, without its ``(n, T + 1)``
    temporaries (twelve of them: 25 MB each at T = 20).

    Candidates come in blocks of ``n_accel`` sharing d0 and rate (the grid order), so
    NumPy computes tan, arctan and sin (SVML) once per block and step, and a kernel
    the rest per candidate, in :func:`lateral_accel`'s order of operations.
    """
    if curvature not in ("course", "yaw"):
        raise ValueError(f"curvature must be 'course' or 'yaw', got {curvature!r}")
    r = vehicle.cg_to_rear_m / vehicle.length_m
    steer = d0[::n_accel, None] + rate[::n_accel, None] * t  # (blocks, T + 1)
    tan_d = np.tan(steer)
    sin_beta = np.sin(np.arctan(r * tan_d))
    if curvature == "course":
        dbeta = r * (1.0 + tan_d**2) / (1.0 + (r * tan_d) ** 2) * rate[::n_accel, None]
    else:
        dbeta = np.zeros_like(steer)
    v = v0 + acc[:n_accel, None] * t  # (n_accel, T + 1)
    return _lateral_accel_max_kernel(
        sin_beta, dbeta, v, vehicle.cg_to_rear_m, curvature == "course"
    )


@numba.njit(cache=True)
def _lateral_accel_max_kernel(
    sin_beta: np.ndarray, dbeta: np.ndarray, v: np.ndarray, cg_to_rear_m: float, course: bool
) -> np.ndarray:
    """Max over t of |v^2 sin(beta) / l_r (+ v d beta/dt)| for every (block, accel) pair,
    ``(blocks * n_accel,)`` in that order, from per-block ``(blocks, T + 1)`` and
    per-accel ``(n_accel, T + 1)`` terms; NaN propagates as in ``np.max``."""
    blocks, m = sin_beta.shape
    n_accel = v.shape[0]
    out = np.empty(blocks * n_accel)
    for u in range(blocks):
        for a in range(n_accel):
            mx = 0.0
            for c in range(m):
                va = v[a, c]
                lat = va * va * sin_beta[u, c] / cg_to_rear_m
                if course:
                    lat = lat + va * dbeta[u, c]
                lat = abs(lat)
                if c == 0 or (mx == mx and (lat > mx or lat != lat)):
                    mx = lat
            out[u * n_accel + a] = mx
    return out


def reference_manoeuvres(
    vehicle: VehicleParams,
    v0: float,
    horizon: int,
    n_steer: int,
    n_rate: int,
    n_accel: int,
    curvature: Curvature = "course",
) -> np.ndarray:
    """End states ``(N, 4)`` (x [m], y [m], heading [rad], v [m/s]) of :func:`reference_set`."""
    return reference_set(vehicle, v0, horizon, n_steer, n_rate, n_accel, curvature).end


def end_states_of_library(
    skills: Skills, v0s: list[float] | tuple[float, ...], window_mps: float = 0.5
) -> dict[float, np.ndarray]:
    """Library end states grouped by initial speed.

    Skills are windows cut from raw trajectories, so their initial speeds are continuous;
    a skill belongs to the group of ``v0`` when |v_skill(0) - v0| <= ``window_mps`` (a
    skill can belong to two groups if they are closer than 2 windows). The default 0.5
    m/s equals the speed tolerance of :func:`coverage`; over a 1-s skill such an offset
    moves the end by up to about 0.5 m at equal acceleration, which a slightly different
    acceleration in the library compensates.

    Returns:
        ``{v0: (n_v0, 4)}`` end states (x [m], y [m], heading [rad], v [m/s]).
    """
    end = np.stack(
        [skills.x[:, -1], skills.y[:, -1], _wrap(skills.heading[:, -1]), skills.v[:, -1]], 1
    )
    start = skills.v[:, 0]
    return {float(v0): end[np.abs(start - v0) <= window_mps + _EPS] for v0 in v0s}


def latent_samples(
    latent_dim: int,
    latent_box: float,
    n: int,
    seed: int = 0,
    grid_per_dim: int | None = None,
) -> np.ndarray:
    """Latents ``(M, d)`` over the RL's latent box [-latent_box, latent_box]^d.

    The SAC action in [-1, 1]^d times ``latent_box`` is the z the decoder sees
    (:class:`taec.methods.skill_env.LatentSkillWrapper`). With ``grid_per_dim`` the
    latents are the full grid of that many values per dimension (M = k^d, corners
    included); otherwise ``n`` uniform samples from a seeded generator.
    """
    if grid_per_dim is not None:
        axis = _symmetric_grid(latent_box, grid_per_dim)
        mesh = np.meshgrid(*([axis] * latent_dim), indexing="ij")
        return np.stack([m.ravel() for m in mesh], axis=1)
    rng = np.random.default_rng(seed)
    return rng.uniform(-latent_box, latent_box, size=(n, latent_dim))


def decoder_skills(
    model: SkillVAE,
    vehicle: VehicleParams,
    v0: float,
    latents: np.ndarray,
    batch_size: int = 16384,
    progress: bool = False,
) -> tuple[np.ndarray, np.ndarray]:
    """The decoder's skills for ``latents (M, d)`` at initial speed ``v0`` [m/s].

    The decoder's controls (:meth:`SkillVAE.decode`) are integrated again in float64 by
    :func:`rollout_np` with the bicycle of ``vehicle``, the same integrator as the
    reference set. Decoded accelerations are inside the speed-feasible range by
    construction, so no clip fires.

    Returns:
        ``(controls (M, T, 2), states (M, T + 1, 4))``, float64, heading not wrapped.
    """
    import torch  # here, not at the top: see the TYPE_CHECKING import

    bike = Bicycle.from_params(vehicle)
    t = model.config.horizon
    m = latents.shape[0]
    controls = np.empty((m, t, 2))
    states = np.empty((m, t + 1, 4))
    bar = tqdm(total=m, desc=f"decode v0={v0:g}", unit="skill", disable=not progress)
    for a in range(0, m, batch_size):
        z = torch.as_tensor(latents[a : a + batch_size], dtype=torch.float32)
        u, _ = model.decode(z, torch.full((z.shape[0],), float(v0)))
        state0 = np.zeros((z.shape[0], 4))
        state0[:, 3] = v0
        controls[a : a + z.shape[0]] = u.cpu().numpy()
        states[a : a + z.shape[0]] = rollout_np(state0, controls[a : a + z.shape[0]], bike)
        bar.update(z.shape[0])
    bar.close()
    return controls, states


def decoder_end_states(
    model: SkillVAE,
    vehicle: VehicleParams,
    v0: float,
    latents: np.ndarray,
    batch_size: int = 16384,
    progress: bool = False,
) -> np.ndarray:
    """End states ``(M, 4)`` of :func:`decoder_skills`, heading wrapped to (-pi, pi]."""
    end = decoder_skills(model, vehicle, v0, latents, batch_size, progress)[1][:, -1].copy()
    end[:, 2] = _wrap(end[:, 2])
    return end


def max_lateral_accel(
    controls: np.ndarray,
    states: np.ndarray,
    vehicle: VehicleParams,
    curvature: Curvature = "course",
) -> np.ndarray:
    """Largest |lateral acceleration| [m/s^2] of each skill, ``(M,)``.

    Evaluated at the applied controls, k = 0..T-1: :func:`lateral_accel` of the speed
    v_k, the steering delta_k and the steering rate (delta_{k+1} - delta_k) / dt (the
    last step repeats the previous rate; 0 when T = 1).

    Args:
        controls: ``(M, T, 2)`` (acceleration [m/s^2], steering [rad]).
        states: ``(M, T + 1, 4)``.
    """
    steer = controls[..., 1]
    rate = np.zeros_like(steer)
    if steer.shape[1] > 1:
        rate[:, :-1] = np.diff(steer, axis=1) / vehicle.dt_s
        rate[:, -1] = rate[:, -2]
    a_lat = lateral_accel(states[:, :-1, 3], steer, rate, vehicle, curvature)
    return np.max(np.abs(a_lat), axis=1)


@numba.njit(cache=True)
def _covered_kernel(targets, cells, points, offsets, span, n_h, tol, covered):  # type: ignore[no-untyped-def]
    """Mark in ``covered (N,)`` each target ``(N, 4)`` with a point within ``tol``
    (squared xy distance [m^2], heading [rad], speed [m/s], all inclusive) among those
    in its neighbour cells: ``cells (N, 4)`` are the targets' cells, ``offsets (k, 4)``
    the neighbours (heading modulo ``n_h``), ``points`` the packed cell keys ``(M,)``
    sorted and the points ``(M, 4)`` in that order. The checks are NumPy's expressions
    of :func:`covered_mask`, one pair at a time; a target stops at its first hit."""
    keys, pts = points
    s1, s2, s3 = span[1], span[2], span[3]
    for i in range(targets.shape[0]):
        t0, t1, t2, t3 = targets[i, 0], targets[i, 1], targets[i, 2], targets[i, 3]
        for o in range(offsets.shape[0]):
            c0 = cells[i, 0] + offsets[o, 0]
            c1 = cells[i, 1] + offsets[o, 1]
            c2 = (cells[i, 2] + offsets[o, 2]) % n_h
            c3 = cells[i, 3] + offsets[o, 3]
            k = (((c0 + 1) * s1 + (c1 + 1)) * s2 + c2) * s3 + (c3 + 1)
            lo, hi = 0, keys.size  # np.searchsorted(keys, k, side="left")
            while lo < hi:
                mid = (lo + hi) // 2
                if keys[mid] < k:
                    lo = mid + 1
                else:
                    hi = mid
            j = lo
            while j < keys.size and keys[j] == k:
                dx = pts[j, 0] - t0
                dy = pts[j, 1] - t1
                if (
                    dx * dx + dy * dy <= tol[0]
                    and abs(wrap_angle(pts[j, 2] - t2)) <= tol[1]
                    and abs(pts[j, 3] - t3) <= tol[2]
                ):
                    covered[i] = True
                    break
                j += 1
            if covered[i]:
                break


def covered_mask(
    targets: np.ndarray,
    points: np.ndarray,
    tol_xy_m: float = 0.5,
    tol_heading_rad: float = math.radians(5.0),
    tol_v_mps: float = 0.5,
    max_pairs: int = 2_000_000,
) -> np.ndarray:
    """Which targets have a point within tolerance: ``(N,)`` bool.

    A point (x, y, heading, v) covers a target when hypot(dx, dy) <= ``tol_xy_m``,
    |wrap(d heading)| <= ``tol_heading_rad`` and |dv| <= ``tol_v_mps`` (all inclusive).

    Hand-written grid hash, because the dependencies hold no KD-tree (no scipy or
    sklearn): points are hashed into cells of the tolerance size in x, y, v, and of
    2 pi / floor(2 pi / tol) >= tol in heading (whole cells around the circle, so
    heading neighbours wrap). Any covering point lies in one of the 3^4 cells around
    the target's own; each neighbour cell is looked up by binary search in the sorted
    cell keys, a target at a time in a compiled loop (:func:`_covered_kernel`) that
    stops at its first covering point.

    Args:
        targets: ``(N, 4)`` states.
        points: ``(M, 4)`` states.
        tol_xy_m, tol_heading_rad, tol_v_mps: tolerances, each > 0.
        max_pairs: unused: it bounded the memory of the vectorised search this loop
            replaced (kept for callers).
    """
    targets = np.asarray(targets, dtype=np.float64).reshape(-1, 4)
    points = np.asarray(points, dtype=np.float64).reshape(-1, 4)
    if min(tol_xy_m, tol_heading_rad, tol_v_mps) <= 0:
        raise ValueError("tolerances must be > 0")
    n = targets.shape[0]
    covered = np.zeros(n, dtype=bool)
    if n == 0 or points.shape[0] == 0:
        return covered

    n_h = max(1, int(math.floor(2.0 * math.pi / tol_heading_rad)))
    w_h = 2.0 * math.pi / n_h
    lo = np.minimum(targets.min(axis=0), points.min(axis=0))
    size = np.array([tol_xy_m, tol_xy_m, 1.0, tol_v_mps])

    def cells(s: np.ndarray) -> np.ndarray:
        c = np.floor((s - lo) / size).astype(np.int64)
        c[:, 2] = np.floor(np.mod(s[:, 2] + np.pi, 2.0 * np.pi) / w_h).astype(np.int64) % n_h
        return c  # (n, 4); x, y, v from 0; heading in [0, n_h)

    ct, cp = cells(targets), cells(points)
    # Mixed radix with one spare cell each side in x, y, v (offsets of -1 stay >= 0).
    span = np.maximum(ct.max(axis=0), cp.max(axis=0)) + 3
    span[2] = n_h
    if float(np.prod(span.astype(np.float64))) >= 2.0**62:
        raise ValueError("state range too large for the cell hash; raise the tolerances")

    def pack(c: np.ndarray) -> np.ndarray:
        return (((c[:, 0] + 1) * span[1] + (c[:, 1] + 1)) * span[2] + c[:, 2]) * span[3] + (
            c[:, 3] + 1
        )

    order = np.argsort(pack(cp), kind="stable")
    keys = pack(cp)[order]
    sorted_pts = points[order]

    hs = sorted({(k % n_h) for k in (0, -1, 1)}, key=lambda k: (k != 0, k))
    offsets = np.array(
        [
            (dx, dy, dh, dv)
            for dx in (0, -1, 1)
            for dy in (0, -1, 1)
            for dh in hs
            for dv in (0, -1, 1)
        ],
        dtype=np.int64,
    )  # the target's own cell first: most covered targets stop there
    tol = np.array([tol_xy_m**2, tol_heading_rad, tol_v_mps], dtype=np.float64)
    _covered_kernel(targets, ct, (keys, sorted_pts), offsets, span, n_h, tol, covered)
    return covered


def coverage(
    targets: np.ndarray,
    points: np.ndarray,
    tol_xy_m: float = 0.5,
    tol_heading_rad: float = math.radians(5.0),
    tol_v_mps: float = 0.5,
) -> float:
    """Fraction of ``targets (N, 4)`` covered by ``points (M, 4)`` (see :func:`covered_mask`).

    Returns NaN when there are no targets, 0.0 when there are no points.
    """
    if np.asarray(targets).reshape(-1, 4).shape[0] == 0:
        return float("nan")
    return float(covered_mask(targets, points, tol_xy_m, tol_heading_rad, tol_v_mps).mean())


def diversity_rows(
    vehicle: VehicleParams,
    div: DiversityParams,
    skills: Skills,
    model: SkillVAE | None = None,
    latent_box: float = 2.0,
    seed: int = 0,
    progress: bool = False,
) -> tuple[list[dict[str, Any]], dict[float, dict[str, np.ndarray]]]:
    """Coverage of the reference set by the library (and the decoder) at each v0.

    For each ``div.v0_mps``: the reference set of ``skills.horizon`` steps
    (:func:`reference_set`, ``div.steer_grid`` x ``div.steer_grid`` x ``div.accel_grid``),
    the library's skills starting within ``div.library_window_mps`` of v0
    (:func:`end_states_of_library`) and, with a ``model``, its skills at
    ``div.decoder_samples`` uniform latents over [-latent_box, latent_box]^d
    (:func:`latent_samples` with ``seed``). Coverage tolerances are ``div.tol_*``.

    Returns:
        ``(rows, sets)``: one dict per v0 with the counts and the shares
        ``library_covers_reference`` and, with a model, ``decoder_covers_reference``,
        ``decoder_covers_library``, ``decoder_over_lat_accel`` (share of decoded skills
        over ``vehicle.lat_accel_max_mps2``) and
        ``decoder_within_lat_accel_covers_reference``; and per v0 the end states
        ``(n, 4)`` of ``"reference"``, ``"library"`` (and ``"decoder"``).
    """
    tol = {
        "tol_xy_m": div.tol_xy_m,
        "tol_heading_rad": math.radians(div.tol_heading_deg),
        "tol_v_mps": div.tol_v_mps,
    }
    library = end_states_of_library(skills, div.v0_mps, div.library_window_mps)
    latents = None
    if model is not None:
        latents = latent_samples(model.config.latent_dim, latent_box, div.decoder_samples, seed)
    rows: list[dict[str, Any]] = []
    sets: dict[float, dict[str, np.ndarray]] = {}
    for v0 in div.v0_mps:
        ref = reference_set(
            vehicle, v0, skills.horizon, div.steer_grid, div.steer_grid, div.accel_grid
        )
        lib = library[float(v0)]
        row: dict[str, Any] = {
            "v0_mps": float(v0),
            "reference": ref.n,
            "reference_candidates": ref.candidates,
            "reference_dropped": ref.dropped,
            "library_skills": int(lib.shape[0]),
            "library_covers_reference": coverage(ref.end, lib, **tol),
        }
        sets[float(v0)] = {"reference": ref.end, "library": lib}
        if model is not None and latents is not None:
            controls, states = decoder_skills(model, vehicle, v0, latents, progress=progress)
            dec = states[:, -1].copy()
            dec[:, 2] = _wrap(dec[:, 2])
            lat_ok = max_lateral_accel(controls, states, vehicle) <= (
                vehicle.lat_accel_max_mps2 + _EPS
            )
            row.update(
                decoder_samples=int(dec.shape[0]),
                decoder_covers_reference=coverage(ref.end, dec, **tol),
                decoder_covers_library=coverage(lib, dec, **tol),
                decoder_over_lat_accel=float(1.0 - lat_ok.mean()),
                decoder_within_lat_accel_covers_reference=coverage(ref.end, dec[lat_ok], **tol),
            )
            sets[float(v0)]["decoder"] = dec
        rows.append(row)
    return rows, sets


def diversity_metrics(div: DiversityParams, rows: list[dict[str, Any]]) -> dict[str, Any]:
    """The ``metrics.json["diversity"]`` block of a stage: the tolerances of ``div`` and
    :func:`diversity_rows`' rows keyed ``v0_<v0>mps`` (a dot as ``p``), which
    ``dvc metrics diff`` can flatten."""
    return {
        "tolerance": div.model_dump(include={"tol_xy_m", "tol_heading_deg", "tol_v_mps"}),
        **{f"v0_{r['v0_mps']:g}mps".replace(".", "p"): r for r in rows},
    }
