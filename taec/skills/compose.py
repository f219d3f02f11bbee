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
from pathlib import Path
from typing import Any

import numba
import numpy as np
import pandas as pd
from tqdm import tqdm

from taec.io import atomic_path, write_parquet
from taec.params import Params
from taec.skills import lattice, speed_profile

__all__ = [
    "RawTrajectories",
    "generate_raw",
    "raw_to_frame",
    "write_raw_parquet",
    "raw_from_frame",
    "raw_from_parquet",
]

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
    course: np.ndarray | None  # [rad]; None when read without it (raw_from_parquet)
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


def generate_raw(
    params: Params, progress: bool = True, dtype: type[np.floating] = np.float64
) -> RawTrajectories:
    """Build every feasible raw trajectory for ``params``; deterministic, no randomness.

    States are computed in float64 and stored as ``dtype``: ``np.float32`` gives the
    values :func:`raw_to_frame` writes (the ``generate`` stage), at half the memory.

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
    # Blocks of 1024 pairs keep the temporaries in cache (and out of fresh pages).
    chunk, block = 20_000, 1024
    lat_max = np.empty(n_cand)
    for a in range(0, n_cand, block):
        b = min(a + block, n_cand)
        lat_max[a:b] = _max_lateral_accel(table, pi[a:b], ki[a:b], s_grid, v_grid)
    lat_ok = lat_max <= veh.lat_accel_max_mps2 + _EPS
    pi, ki = pi[lat_ok], ki[lat_ok]
    n = pi.size
    out = {k: np.empty((n, n_steps + 1), dtype) for k in ("x", "y", "heading", "course")}
    bar = tqdm(total=n, desc="compose trajectories", unit="traj", disable=not progress)
    # The chunks of 20000 pairs are part of the result: a chunk continues straight past
    # the path end (PathTable.poses) all of its points or none, as one call did.
    for a in range(0, n, chunk):
        b = min(a + chunk, n)
        past = table.any_past_end(pi[a:b], s_grid[ki[a:b]])
        for a2 in range(a, b, block):
            b2 = min(a2 + block, b)
            path = np.broadcast_to(pi[a2:b2, None], (b2 - a2, n_steps + 1))
            x, y, th, yaw = table.poses(path, s_grid[ki[a2:b2]], continue_past=past)
            out["x"][a2:b2], out["y"][a2:b2] = x, y
            out["course"][a2:b2], out["heading"][a2:b2] = th, yaw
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
        v=v_grid.astype(dtype, copy=False)[ki],
        s=s_grid.astype(dtype, copy=False)[ki],
        summary=summary,
        end_nodes=end_nodes,
    )


@numba.njit(cache=True)
def _lateral_accel_kernel(
    pairs: tuple[np.ndarray, np.ndarray],
    grids: tuple[np.ndarray, np.ndarray],
    sigma3: np.ndarray,
    paths: tuple[np.ndarray, np.ndarray, np.ndarray],
) -> np.ndarray:
    """Max over steps of v^2 |kappa| [m/s^2] per pair ``(k,)``, with NumPy's rules.

    ``pairs``: path and profile indices ``(k,)``; ``grids``: s and v ``(K, N + 1)`` per
    profile; ``sigma3``: ``clip(s / L, 0, 1) ** 3`` ``(k * (N + 1),)`` from NumPy;
    ``paths``: heading_end, p and length ``(n_paths,)``. Curvature as
    :func:`taec.skills.lattice.curvature`; the max propagates NaN as ``np.max`` does.
    """
    path, prof = pairs
    s_grid, v_grid = grids
    heading_end, p, length = paths
    m = s_grid.shape[1]
    out = np.empty(path.size)
    for r in range(path.size):
        j, k = path[r], prof[r]
        L = length[j]
        mx = 0.0
        for c in range(m):
            sg = lattice.clip01(s_grid[k, c] / L)
            kappa = lattice.curvature1(sg, sigma3[r * m + c], heading_end[j], p[j], L)
            v = v_grid[k, c]
            a_lat = v * v * abs(kappa)
            if c == 0 or (mx == mx and (a_lat > mx or a_lat != a_lat)):
                mx = a_lat
        out[r] = mx
    return out


def _max_lateral_accel(
    table: lattice.PathTable,
    path: np.ndarray,
    prof: np.ndarray,
    s_grid: np.ndarray,
    v_grid: np.ndarray,
) -> np.ndarray:
    """``max_t v^2 |kappa|`` [m/s^2] of the pairs ``(path, prof)`` ``(k,)``: the floats of
    ``np.max(v_grid[prof] ** 2 * np.abs(table.curvature_at(path, s_grid[prof])), 1)``,
    with NumPy's own ``sigma ** 3`` (its power is SVML, not libm)."""
    s = s_grid[prof]
    sigma = np.clip(s / table.length[path][:, None], 0.0, 1.0)
    return _lateral_accel_kernel(
        (path, prof),
        (s_grid, v_grid),
        (sigma**3).reshape(-1),
        (table.heading_end, table.p, table.length),
    )


RAW_COLUMNS = ("traj_id", "step", "t", "x", "y", "heading", "course", "v", "s", "path_id")


def raw_to_frame(raw: RawTrajectories) -> pd.DataFrame:
    """Long-format table, one row per (trajectory, step); floats stored as float32.

    Columns: traj_id, step, t [s], x, y [m], heading (yaw), course [rad], v [m/s],
    s (arc length driven) [m], path_id (the end node).
    """
    n, m = raw.x.shape
    if raw.course is None:
        raise ValueError("raw_to_frame needs the course (read with with_course=True)")

    def col(a: np.ndarray) -> np.ndarray:
        return a.astype(np.float32, copy=False).ravel()  # no copy of float32 states

    # copy=False: each column its own block; pandas would otherwise stack the seven float
    # columns into one block first (a copy of them all, 2 s for 22M rows).
    return pd.DataFrame(
        {
            "traj_id": np.repeat(np.arange(n, dtype=np.int32), m),
            "step": np.tile(np.arange(m, dtype=np.int16), n),
            "t": np.tile(raw.t.astype(np.float32), n),
            "x": col(raw.x),
            "y": col(raw.y),
            "heading": col(raw.heading),
            "course": col(raw.course),
            "v": col(raw.v),
            "s": col(raw.s),
            "path_id": np.repeat(raw.path_id, m),
        },
        copy=False,
    )


RAW_DTYPES = {
    "traj_id": np.int32,
    "step": np.int16,
    "t": np.float32,
    "x": np.float32,
    "y": np.float32,
    "heading": np.float32,
    "course": np.float32,
    "v": np.float32,
    "s": np.float32,
    "path_id": np.int32,
}
"""The columns of :func:`raw_to_frame` and their types."""

ROW_GROUP_ROWS = 1024 * 1024
"""pyarrow's default row group length: the row groups of the table write_parquet writes."""


def write_raw_parquet(
    raw: RawTrajectories, final: str | Path, row_group_rows: int = ROW_GROUP_ROWS
) -> None:
    """``write_parquet(raw_to_frame(raw), final)``, a row group at a time: the same bytes
    (``tests/test_compose.py``), without the frame (its traj_id, step, t and path_id
    columns alone are 300 MB for the default library; pandas copies the rest).

    Each row group's columns are built from the states (float32 views when ``raw``
    holds float32) and written by a ``ParquetWriter`` with write_parquet's settings
    (zstd, no dictionaries) and the schema pandas gives the frame. ``row_group_rows``
    must be pyarrow's row group length to give write_parquet's bytes.
    """
    import pyarrow as pa
    import pyarrow.parquet as pq

    n, m = raw.x.shape
    if n == 0 or raw.course is None:
        write_parquet(raw_to_frame(raw), final)  # raises for a missing course
        return
    schema = pa.Schema.from_pandas(
        pd.DataFrame({c: np.empty(0, d) for c, d in RAW_DTYPES.items()}), preserve_index=False
    )
    states = {
        c: getattr(raw, c).astype(np.float32, copy=False).reshape(-1)
        for c in ("x", "y", "heading", "course", "v", "s")
    }
    t = raw.t.astype(np.float32)
    with (
        atomic_path(final) as tmp,
        pq.ParquetWriter(tmp, schema, compression="zstd", use_dictionary=False) as writer,
    ):
        for a in range(0, n * m, row_group_rows):
            b = min(a + row_group_rows, n * m)
            traj, step = np.divmod(np.arange(a, b), m)
            cols = {
                "traj_id": traj.astype(np.int32),
                "step": step.astype(np.int16),
                "t": t[step],
                **{c: v[a:b] for c, v in states.items()},
                "path_id": raw.path_id[traj].astype(np.int32, copy=False),
            }
            writer.write_table(pa.Table.from_arrays([cols[c] for c in RAW_DTYPES], schema=schema))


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


def raw_from_parquet(path: str | Path, with_course: bool = True) -> RawTrajectories:
    """:func:`raw_from_frame` of the table at ``path``, states kept float32 as stored.

    Reads the columns it needs row group by row group with pyarrow into one array per
    state, without a DataFrame: pandas would hold the 22M rows twice (the Arrow table
    and its own copy), and float64 would double them again. Consumers that compute with
    the states (:mod:`taec.skills.library`) read them as float64, so their results are
    those of :func:`raw_from_frame`'s arrays. ``with_course=False`` leaves ``course``
    None (the library does not use it). Raises what pyarrow raises for an unreadable
    file, and ValueError for a table that is not rectangular.
    """
    import pyarrow.parquet as pq  # here: only readers of the raw table need it

    states = ["x", "y", "heading", "v", "s"] + (["course"] if with_course else [])
    f = pq.ParquetFile(path)
    rows = f.metadata.num_rows
    schema = f.schema_arrow
    flat = {c: np.empty(rows, schema.field(c).type.to_pandas_dtype()) for c in states}
    t0, path_ids, steps = [], [], []
    a = 0
    for g in range(f.num_row_groups):
        part = f.read_row_group(g, columns=["step", "t", "path_id", *states])
        b = a + part.num_rows
        for c in states:
            flat[c][a:b] = part.column(c).to_numpy()
        step = part.column("step").to_numpy()
        steps.append(int(step.max()) if step.size else -1)
        path_ids.append(part.column("path_id").to_numpy())  # strided once m is known
        if g == 0:
            t0.append(part.column("t").to_numpy())
        a = b
    m = max(steps, default=0) + 1
    n = rows // m
    if n * m != rows:
        raise ValueError("raw trajectories table is not rectangular (missing steps?)")
    if m > (t0[0].size if t0 else 0):  # a trajectory longer than the first row group
        t0 = [f.read(columns=["t"]).column("t").to_numpy()]

    def grid(col: str) -> np.ndarray:
        return flat[col].reshape(n, m)

    starts = np.cumsum([0] + [p.size for p in path_ids])
    return RawTrajectories(
        t=t0[0][:m].astype(np.float64) if t0 else np.zeros(m),
        path_id=np.concatenate(
            [p[(-int(s0)) % m :: m] for p, s0 in zip(path_ids, starts[:-1], strict=True)]
            or [np.zeros(0, np.int32)]
        ),
        profile_id=np.full(n, -1, dtype=np.int32),
        x=grid("x"),
        y=grid("y"),
        heading=grid("heading"),
        course=grid("course") if with_course else None,
        v=grid("v"),
        s=grid("s"),
    )
