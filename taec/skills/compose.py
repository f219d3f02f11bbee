"""Raw trajectories: lattice paths traversed with cubic speed profiles (stage ``generate``).

Every converged path is paired with every feasible speed profile. A pair is kept only if

* the profile's distance s(T_h) does not exceed the path length (``beyond_path_end``:
  with ``speed_profile.past_path_end: drop``, the paper's rule, the pair is dropped; with
  ``continue_straight`` it is kept and the path continues straight along its end course,
  counted as ``continued_straight``. Paths end with zero curvature, so this chains the
  straight primitive on; without it a hard-accelerating profile pairs only with long,
  gentle paths and the library has no hard acceleration out of a tight turn);
* it traverses at least ``min_path_fraction`` of the path (``short_of_path``: otherwise
  slow profiles would flood the set with near-copies of every path's straight start);
* the steering it needs stays within the vehicle's limit over the part it drives
  (``steering_limit``: |slip| = |course - yaw| <= atan(l_r / L tan(delta_max)));
* its lateral acceleration v^2 |kappa| stays within ``lat_accel_max_mps2`` at every
  step (``lateral_accel_limit``).

Profiles are dropped before pairing if their speed leaves [v_min, v_max] or their
|acceleration| exceeds a_max anywhere in the horizon (exact extrema, see
:mod:`taec.skills.speed_profile`). Profiles are the cubics of every (v0, a0, v_end) per settle
time, then, if ``speed_profile.ramp_accels_mps2`` is set, the constant-acceleration ramps
of :func:`taec.skills.speed_profile.ramp_grid`, from each of ``speed_profile.ramp_delays_s``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd
from tqdm import tqdm

from taec.params import Params
from taec.skills import lattice, speed_profile

__all__ = ["RawTrajectories", "generate_raw", "raw_to_frame", "raw_from_frame"]

_EPS = 1e-9


@dataclass
class RawTrajectories:
    """Raw trajectories on a common time grid; state arrays are ``(n, N + 1)``.

    ``heading`` is the vehicle yaw psi (what highway-env calls ``heading``); ``course``
    is the direction of motion of the centre of gravity; they differ by the slip angle.
    """

    t: np.ndarray  # (N + 1,) [s]
    path_id: np.ndarray  # (n,)
    profile_id: np.ndarray  # (n,)
    x: np.ndarray  # [m]
    y: np.ndarray  # [m]
    heading: np.ndarray  # [rad]
    course: np.ndarray  # [rad]
    v: np.ndarray  # [m/s]
    s: np.ndarray  # arc length driven [m]
    summary: dict[str, Any] = field(default_factory=dict)
    end_nodes: pd.DataFrame | None = None

    @property
    def n(self) -> int:
        """Number of trajectories."""
        return int(self.x.shape[0])


def _end_node_grid(params: Params) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    lat = params.lattice
    gx, gy, gh = np.meshgrid(
        lat.longitudinal_m.values(),
        lat.lateral_m.values(),
        np.deg2rad(lat.heading_deg.values()),
        indexing="ij",
    )
    return gx.ravel(), gy.ravel(), gh.ravel()


def generate_raw(params: Params, progress: bool = True) -> RawTrajectories:
    """Build every feasible raw trajectory for ``params``; deterministic, no randomness.

    Returns:
        :class:`RawTrajectories` with a ``summary`` dict of counts per reason kept or
        dropped, solver iterations and seconds, and an ``end_nodes`` table of every end
        node with its status (``kept``, ``not_converged`` or ``loop``).
    """
    t_start = time.perf_counter()
    veh, lat, sp = params.vehicle, params.lattice, params.speed_profile
    n_steps = params.raw_steps
    t_grid = np.arange(n_steps + 1) * veh.dt_s

    # 1. End nodes and spirals.
    ex, ey, eh = _end_node_grid(params)
    sol = lattice.solve_spirals(ex, ey, eh, lat.newton_max_iter, lat.newton_tol_m)
    chord = np.hypot(ex, ey)
    loop = sol.converged & (sol.length > lat.max_length_ratio * chord)
    keep_node = sol.converged & ~loop
    status = np.where(~sol.converged, "not_converged", np.where(loop, "loop", "kept"))
    end_nodes = pd.DataFrame(
        {
            "node_id": np.arange(ex.size, dtype=np.int32),
            "end_x": ex,
            "end_y": ey,
            "end_heading": eh,
            "status": status,
            "p": sol.p,
            "length": sol.length,
            "iterations": sol.iterations.astype(np.int32),
            "residual_m": sol.residual_m,
        }
    )
    node_ids = np.flatnonzero(keep_node)
    kept_sol = lattice.SpiralSolution(
        **{k: getattr(sol, k)[node_ids] for k in lattice.SpiralSolution.__dataclass_fields__}
    )
    table = lattice.build_path_table(kept_sol, veh.cg_to_rear_m)
    t_solve = time.perf_counter()

    # 2. Speed profiles.
    # Every (v0, a0, v_end) grid once per settle time, in params order.
    v0, a0, ve = speed_profile.profile_grid(
        sp.v0_mps.values(), sp.a0_mps2.values(), sp.v_end_mps.values()
    )
    settles = sp.settle_times()
    settle = np.repeat(np.asarray(settles, dtype=np.float64), v0.size)
    q = np.concatenate([speed_profile.fit_cubic(v0, a0, ve, t_s) for t_s in settles])
    bounds = [
        speed_profile.speed_and_accel_bounds(q[k * v0.size : (k + 1) * v0.size], t_s)
        for k, t_s in enumerate(settles)
    ]
    vmin, vmax, amax = (np.concatenate([b[i] for b in bounds]) for i in range(3))
    v0 = np.tile(v0, len(settles))
    start = np.zeros(len(q))  # the cubics start at once; ramps may hold v0 first
    if sp.ramp_accels_mps2:
        # Ramps (a documented deviation, see taec.skills.speed_profile) after the cubics, so a
        # library without them keeps its profile ids.
        q_r, settle_r, start_r = speed_profile.ramp_grid(
            sp.v0_mps.values(),
            np.asarray(sp.ramp_accels_mps2, dtype=np.float64),
            sp.v_end_mps.values(),
            sp.horizon_s,
            None if sp.ramp_delays_s is None else np.asarray(sp.ramp_delays_s),
        )
        v_end_r = q_r[:, 0] + q_r[:, 1] * (settle_r - start_r)
        start = np.concatenate([start, start_r])
        q, settle = np.concatenate([q, q_r]), np.concatenate([settle, settle_r])
        vmin = np.concatenate([vmin, np.minimum(q_r[:, 0], v_end_r)])
        vmax = np.concatenate([vmax, np.maximum(q_r[:, 0], v_end_r)])
        amax = np.concatenate([amax, np.abs(q_r[:, 1])])
        v0 = np.concatenate([v0, q_r[:, 0]])
    speed_bad = (vmin < veh.speed_min_mps - _EPS) | (vmax > veh.speed_max_mps + _EPS)
    accel_bad = ~speed_bad & (amax > veh.accel_max_mps2 + _EPS)
    prof_ids = np.flatnonzero(~speed_bad & ~accel_bad)
    q, settle, start = q[prof_ids], settle[prof_ids], start[prof_ids]
    s_grid = speed_profile.arc_length(q, t_grid, settle, start)  # (K, N + 1)
    v_grid = speed_profile.speed(q, t_grid, settle, start)
    s_end = s_grid[:, -1]

    # 3. Pairs (path x profile), each with exactly one reason when dropped.
    n_p, n_k = node_ids.size, prof_ids.size
    L = table.length[:, None]
    past_end = s_end[None, :] > L + _EPS
    beyond = past_end if sp.past_path_end == "drop" else np.zeros_like(past_end)
    short = ~past_end & (s_end[None, :] < sp.min_path_fraction * L - _EPS)
    cand = ~beyond & ~short
    pi, ki = np.nonzero(cand)  # row-major: ordered by path, then profile
    slip = table.max_slip_until(pi, s_end[ki])
    steer_ok = slip <= veh.max_slip_rad + _EPS
    pi, ki = pi[steer_ok], ki[steer_ok]
    n_cand = pi.size

    # 4. Lateral acceleration v^2 |kappa| first (cheap), then compose only the pairs
    #    within the limit, both in chunks to bound memory.
    chunk = 20_000
    lat_max = np.empty(n_cand)
    for a in range(0, n_cand, chunk):
        b = min(a + chunk, n_cand)
        path = np.broadcast_to(pi[a:b, None], (b - a, n_steps + 1))
        kap = table.curvature_at(path, s_grid[ki[a:b]])
        lat_max[a:b] = np.max(v_grid[ki[a:b]] ** 2 * np.abs(kap), axis=1)
    lat_ok = lat_max <= veh.lat_accel_max_mps2 + _EPS
    pi, ki = pi[lat_ok], ki[lat_ok]
    n = pi.size
    out = {k: np.empty((n, n_steps + 1)) for k in ("x", "y", "heading", "course")}
    bar = tqdm(total=n, desc="compose trajectories", unit="traj", disable=not progress)
    for a in range(0, n, chunk):
        b = min(a + chunk, n)
        path = np.broadcast_to(pi[a:b, None], (b - a, n_steps + 1))
        x, y, th, yaw, _ = table.states(path, s_grid[ki[a:b]])
        out["x"][a:b], out["y"][a:b], out["course"][a:b], out["heading"][a:b] = x, y, th, yaw
        bar.update(b - a)
    bar.close()
    t_compose = time.perf_counter()

    conv = sol.converged
    summary: dict[str, Any] = {
        "end_nodes": {
            "total": int(ex.size),
            "not_converged": int((~conv).sum()),
            "loop": int(loop.sum()),
            "kept": int(n_p),
            "not_converged_nodes": [
                [float(a), float(b), float(np.rad2deg(c))]
                for a, b, c in zip(ex[~conv], ey[~conv], eh[~conv], strict=True)
            ],
        },
        "newton": {
            "max_iter": lat.newton_max_iter,
            "tol_m": lat.newton_tol_m,
            "iterations_mean": float(sol.iterations[conv].mean()) if conv.any() else None,
            "iterations_max": int(sol.iterations[conv].max()) if conv.any() else None,
            "residual_max_m": float(sol.residual_m[conv].max()) if conv.any() else None,
        },
        "profiles": {
            "total": int(v0.size),
            "speed_out_of_range": int(speed_bad.sum()),
            "accel_out_of_range": int(accel_bad.sum()),
            "kept": int(n_k),
        },
        "pairs": {
            "total": int(n_p * n_k),
            "beyond_path_end": int(beyond.sum()),
            "continued_straight": int((past_end & ~beyond).sum()),
            "short_of_path": int(short.sum()),
            "steering_limit": int((~steer_ok).sum()),
            "lateral_accel_limit": int((~lat_ok).sum()),
            "kept": int(n),
        },
        "trajectories": int(n),
        "steps_per_trajectory": int(n_steps),
        "dt_s": veh.dt_s,
        "limits": {
            "max_slip_rad": veh.max_slip_rad,
            "max_curvature_per_m": veh.max_curvature_per_m,
            "speed_mps": [veh.speed_min_mps, veh.speed_max_mps],
            "accel_max_mps2": veh.accel_max_mps2,
            "lat_accel_max_mps2": veh.lat_accel_max_mps2,
        },
        "seconds": {
            "solve_and_tabulate": round(t_solve - t_start, 3),
            "compose": round(t_compose - t_solve, 3),
        },
    }
    return RawTrajectories(
        t=t_grid,
        path_id=node_ids[pi].astype(np.int32),
        profile_id=prof_ids[ki].astype(np.int32),
        x=out["x"],
        y=out["y"],
        heading=out["heading"],
        course=out["course"],
        v=v_grid[ki],
        s=s_grid[ki],
        summary=summary,
        end_nodes=end_nodes,
    )


RAW_COLUMNS = ("traj_id", "step", "t", "x", "y", "heading", "course", "v", "s", "path_id")


def raw_to_frame(raw: RawTrajectories) -> pd.DataFrame:
    """Long-format table, one row per (trajectory, step); floats stored as float32.

    Columns: traj_id, step, t [s], x, y [m], heading (yaw), course [rad], v [m/s],
    s (arc length driven) [m], path_id (the end node).
    """
    n, m = raw.x.shape
    return pd.DataFrame(
        {
            "traj_id": np.repeat(np.arange(n, dtype=np.int32), m),
            "step": np.tile(np.arange(m, dtype=np.int16), n),
            "t": np.tile(raw.t.astype(np.float32), n),
            "x": raw.x.astype(np.float32).ravel(),
            "y": raw.y.astype(np.float32).ravel(),
            "heading": raw.heading.astype(np.float32).ravel(),
            "course": raw.course.astype(np.float32).ravel(),
            "v": raw.v.astype(np.float32).ravel(),
            "s": raw.s.astype(np.float32).ravel(),
            "path_id": np.repeat(raw.path_id, m),
        }
    )


def raw_from_frame(df: pd.DataFrame) -> RawTrajectories:
    """Inverse of :func:`raw_to_frame` (float64 arrays); rows must be sorted by id, step."""
    m = int(df["step"].max()) + 1
    n = len(df) // m
    if n * m != len(df):
        raise ValueError("raw trajectories table is not rectangular (missing steps?)")

    def grid(col: str) -> np.ndarray:
        return df[col].to_numpy(np.float64).reshape(n, m)

    return RawTrajectories(
        t=df["t"].to_numpy(np.float64)[:m],
        path_id=df["path_id"].to_numpy()[::m],
        profile_id=np.full(n, -1, dtype=np.int32),
        x=grid("x"),
        y=grid("y"),
        heading=grid("heading"),
        course=grid("course"),
        v=grid("v"),
        s=grid("s"),
    )
