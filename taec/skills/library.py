"""The skill library: slicing raw trajectories into ego-centric windows, then 5-D filtering.

A skill of horizon T holds T + 1 states (steps 0..T). Windows start every
``stride = max(1, T // 2)`` steps, so a raw trajectory of N steps gives
``(N - T) // stride + 1`` windows. Each window is re-expressed in the frame of its own
first state: x forward, y left, heading 0 at step 0, speed unchanged.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd

from taec.params import LibraryBins
from taec.skills import library_kernels as kernels
from taec.skills.compose import RawTrajectories

__all__ = [
    "Skills",
    "stride_for",
    "windows_per_trajectory",
    "slice_windows",
    "window_features",
    "terminal_features",
    "bin_sizes",
    "filter_one_per_key",
    "WindowOccupancy",
    "occupancy_edges",
    "build_library",
    "skills_to_frame",
    "skills_from_frame",
]

FEATURES = ("x", "y", "heading", "v", "arc")
"""The five key dimensions: terminal x [m], y [m], heading [rad], speed [m/s], arc [m]."""


@dataclass
class Skills:
    """Ego-frame skills; state arrays are ``(n, T + 1)``."""

    x: np.ndarray  # [m]
    y: np.ndarray  # [m]
    heading: np.ndarray  # [rad], wrapped to (-pi, pi]
    v: np.ndarray  # [m/s]
    s: np.ndarray  # arc length from the skill's start [m]
    source_traj: np.ndarray  # (n,) raw trajectory id
    source_step: np.ndarray  # (n,) raw step of the skill's first state
    dt_s: float

    @property
    def n(self) -> int:
        """Number of skills."""
        return int(self.x.shape[0])

    @property
    def horizon(self) -> int:
        """T, steps per skill."""
        return int(self.x.shape[1] - 1)

    def take(self, idx: np.ndarray) -> Skills:
        """The skills at ``idx``, in that order."""
        return Skills(
            self.x[idx],
            self.y[idx],
            self.heading[idx],
            self.v[idx],
            self.s[idx],
            self.source_traj[idx],
            self.source_step[idx],
            self.dt_s,
        )


def stride_for(horizon: int) -> int:
    """Window stride max(1, T // 2) [steps]."""
    return max(1, horizon // 2)


def windows_per_trajectory(n_steps: int, horizon: int) -> int:
    """Number of windows of T steps in an N-step trajectory: (N - T) // stride + 1."""
    if horizon > n_steps:
        return 0
    return (n_steps - horizon) // stride_for(horizon) + 1


def _window_starts(n_steps: int, horizon: int) -> np.ndarray:
    """Window start steps ``(w,)`` of one raw trajectory of ``n_steps`` steps."""
    return np.arange(0, n_steps - horizon + 1, stride_for(horizon))


def slice_windows(raw: RawTrajectories, horizon: int, select: np.ndarray | None = None) -> Skills:
    """Cut raw trajectories into windows and re-express each in its own ego frame.

    Args:
        raw: the raw trajectories, ``n_raw`` of N steps.
        horizon: T [steps].
        select: indices into the full window order (raw trajectory, then start), or
            None for every window.

    Returns:
        :class:`Skills`, ordered by raw trajectory then window start (or as ``select``),
        with ``n_raw * windows_per_trajectory(N, T)`` entries (or ``len(select)``).
    """
    n_steps = raw.x.shape[1] - 1
    starts = _window_starts(n_steps, horizon)
    if select is None:
        select = np.arange(raw.n * starts.size)
    traj, start = np.divmod(np.asarray(select, dtype=np.int64), starts.size)
    start = starts[start]
    # x = c dx + s dy, y = -s dx + c dy, heading = wrap(h - h0), v, s - s0, with c, s the
    # cos and sin of h0, in float64 (float32 raw states are read as float64)
    out = tuple(np.empty((traj.size, horizon + 1)) for _ in range(5))
    kernels.slice_into(_states(raw), traj, start, out)
    return Skills(
        x=out[0],
        y=out[1],
        heading=out[2],
        v=out[3],
        s=out[4],
        source_traj=traj.astype(np.int32),
        source_step=start.astype(np.int16),
        dt_s=float(raw.t[1] - raw.t[0]),
    )


def _states(raw: RawTrajectories) -> tuple[np.ndarray, ...]:
    """The raw x, y, heading, v, s as the kernels take them: C-contiguous, as stored."""
    return tuple(np.ascontiguousarray(a) for a in (raw.x, raw.y, raw.heading, raw.v, raw.s))


def window_features(raw: RawTrajectories, horizon: int) -> np.ndarray:
    """The 5-D key features ``(n_raw * w, 5)`` of every window, in the order of
    :func:`slice_windows`, computed from each window's first and last states only
    (the same arithmetic as slicing, so the same floats, without the T - 1 steps
    between). Raw states may be float32 (as stored) or float64.

    Returns a transposed view of a ``(5, n)`` array: each feature is contiguous.
    """
    n_steps = raw.x.shape[1] - 1
    n = raw.n * _window_starts(n_steps, horizon).size
    out = np.empty((5, n))
    if n:
        kernels.window_features_into(_states(raw), horizon, stride_for(horizon), out)
    return out.T


def terminal_features(skills: Skills) -> np.ndarray:
    """The 5-D key features of each skill, ``(n, 5)``: x_T, y_T, heading_T, v_T, arc."""
    return np.stack(
        [skills.x[:, -1], skills.y[:, -1], skills.heading[:, -1], skills.v[:, -1], skills.s[:, -1]],
        axis=1,
    )


def bin_sizes(bins: LibraryBins, horizon: int, dt_s: float) -> np.ndarray:
    """Cell sizes ``(5,)`` in the units of :data:`FEATURES` for a skill of T steps.

    ``bins`` are given for a 1-s skill; x, y, heading and arc scale with T * dt.
    """
    scale = horizon * dt_s / 1.0
    return np.array(
        [
            bins.x_m * scale,
            bins.y_m * scale,
            np.deg2rad(bins.heading_deg) * scale,
            bins.v_mps,
            bins.arc_m * scale,
        ]
    )


def filter_one_per_key(features: np.ndarray, cell: np.ndarray) -> tuple[np.ndarray, dict[str, Any]]:
    """Keep one skill per 5-D lookup-table key.

    The key of a skill is ``floor(features / cell)``. Within each key the skill kept is
    the one closest to the mean of that key's members, in cell units
    (distance = ||(f - mean) / cell||, rounded to 1e-9). Ties (a two-member cell is
    always one) go to the lexicographically smallest feature vector, then to the lowest
    index, so the choice does not depend on the order of the input. Filtering the kept
    set again keeps all of it. Features must be finite.

    Two passes of compiled kernels (:mod:`taec.skills.library_kernels`: keys hashed, not
    sorted), with NumPy's floats: the means are each key's sums in input order, as
    ``np.bincount`` adds them, and the distances those of ``np.sum`` and ``np.round``.

    Args:
        features: ``(n, 5)`` terminal features (:data:`FEATURES`).
        cell: ``(5,)`` cell sizes.

    Returns:
        ``(kept, stats)``: sorted indices into ``features`` and occupancy statistics.
    """
    n, d = features.shape
    if d != len(FEATURES):
        raise ValueError(f"filter_one_per_key takes {len(FEATURES)} features, got {d}")
    if n == 0:
        return np.zeros(0, dtype=np.int64), {"keys": 0}
    cols = np.ascontiguousarray(np.asarray(features, dtype=np.float64).T)  # (5, n)
    cell5 = _cell_tuple(cell)
    slots, keys, counts, sums = kernels.group_rows(cols, cell5)
    best = kernels.nearest_rows(cols, (slots, keys), sums / counts[:, None], cell5)
    return np.sort(best), _occupancy_stats(counts)


def _cell_tuple(cell: np.ndarray) -> tuple[float, ...]:
    """The 5 cell sizes as the kernels take them: a tuple of floats."""
    return tuple(float(c) for c in np.asarray(cell, dtype=np.float64))


def _occupancy_stats(counts: np.ndarray) -> dict[str, Any]:
    """Statistics of the members per key ``(g,)`` (g >= 1), as ``metrics["occupancy"]``."""
    return {
        "keys": int(counts.size),
        "members_per_key_mean": float(counts.mean()),
        "members_per_key_median": float(np.median(counts)),
        "members_per_key_p90": float(np.percentile(counts, 90)),
        "members_per_key_max": int(counts.max()),
        "singleton_keys": int((counts == 1).sum()),
    }


def occupancy_edges(
    lo: np.ndarray, hi: np.ndarray, cell_xy: tuple[float, float]
) -> tuple[np.ndarray, np.ndarray]:
    """Histogram edges (x, y) [m] over end points from ``lo`` to ``hi`` ``(2,)``: the
    lookup table's own cells from lo, or 29 even bins when that gives a single edge."""
    bx = np.arange(lo[0], hi[0] + cell_xy[0], cell_xy[0])
    by = np.arange(lo[1], hi[1] + cell_xy[1], cell_xy[1])
    if len(bx) < 2 or len(by) < 2:
        bx, by = np.linspace(lo[0], hi[0] + 1e-6, 30), np.linspace(lo[1], hi[1] + 1e-6, 30)
    return bx, by


@dataclass(frozen=True)
class WindowOccupancy:
    """Where every window of a library ends: counts of end points (x_T, y_T) on the
    lookup table's x-y cells (Fig. 3c, before filtering)."""

    edges_x: np.ndarray  # (a + 1,) [m]
    edges_y: np.ndarray  # (b + 1,) [m]
    counts: np.ndarray  # (a, b) float64, np.histogram2d's
    windows: int  # windows counted


def _straight_fraction(feat: np.ndarray, cell: np.ndarray) -> float:
    """Share of skills that end within one cell of straight ahead (|y|, |heading|)."""
    if feat.shape[0] == 0:
        return 0.0
    y, heading = (np.ascontiguousarray(feat[:, j], dtype=np.float64) for j in (1, 2))
    # the float of np.mean of the mask: its count (exact in float64) over n
    return kernels.count_straight(y, heading, float(cell[1]), float(cell[2])) / feat.shape[0]


def build_library(
    raw: RawTrajectories, horizon: int, bins: LibraryBins
) -> tuple[WindowOccupancy, Skills, dict[str, Any]]:
    """Slice, frame and filter.

    Two passes over every window (:mod:`taec.skills.library_kernels`), its features
    computed in each: keys, their sums and the end-point range, then each key's nearest
    window and the end-point occupancy. The same choice as
    ``filter_one_per_key(window_features(raw, horizon), cell)``, without storing the
    features (0.9 GB at T = 1).

    Returns:
        ``(occupancy, kept_skills, metrics)``: where every window ends (Fig. 3c), the
        skills kept, and the metrics.
    """
    cell = bin_sizes(bins, horizon, float(raw.t[1] - raw.t[0]))
    n_steps = raw.x.shape[1] - 1
    n = raw.n * windows_per_trajectory(n_steps, horizon)
    if n:
        stride = stride_for(horizon)
        states = _states(raw)
        cell5 = _cell_tuple(cell)
        slots, keys, counts, sums, lo, hi, straight = kernels.group_windows(
            states, horizon, stride, cell5
        )
        edges = occupancy_edges(lo, hi, (float(cell[0]), float(cell[1])))
        best, hist = kernels.nearest_windows(
            states, horizon, stride, (slots, keys), sums / counts[:, None], cell5, edges
        )
        kept_idx, occupancy = np.sort(best), _occupancy_stats(counts)
    else:
        edges, hist, straight = (np.zeros(2), np.zeros(2)), np.zeros((1, 1)), 0
        kept_idx, occupancy = np.zeros(0, dtype=np.int64), {"keys": 0}
    kept = slice_windows(raw, horizon, kept_idx)
    kfeat = terminal_features(kept)  # the kept windows' features: the same arithmetic
    metrics: dict[str, Any] = {
        "horizon": horizon,
        "stride": stride_for(horizon),
        "raw_trajectories": raw.n,
        "windows_per_trajectory": windows_per_trajectory(n_steps, horizon),
        "sliced": n,
        "kept": kept.n,
        "kept_fraction": kept.n / max(n, 1),
        "occupancy": occupancy,
        "cell": dict(zip(FEATURES, map(float, cell), strict=True)),
        "straight_fraction_sliced": straight / n if n else 0.0,
        "straight_fraction_kept": _straight_fraction(kfeat, cell),
        "terminal_range": {
            f: [float(kfeat[:, i].min()), float(kfeat[:, i].max())] if kept.n else None
            for i, f in enumerate(FEATURES)
        },
    }
    return WindowOccupancy(edges[0], edges[1], hist, n), kept, metrics


SKILL_COLUMNS = ("skill_id", "step", "t", "x", "y", "heading", "v", "s")


def skills_to_frame(skills: Skills) -> pd.DataFrame:
    """Long-format skills table, one row per (skill, step).

    Columns: skill_id, step, t [s], x, y [m], heading [rad], v [m/s], s (arc length from
    the start) [m], source_traj, source_step. States are float32.
    """
    n, m = skills.x.shape
    return pd.DataFrame(
        {
            "skill_id": np.repeat(np.arange(n, dtype=np.int32), m),
            "step": np.tile(np.arange(m, dtype=np.int16), n),
            "t": np.tile((np.arange(m) * skills.dt_s).astype(np.float32), n),
            "x": skills.x.astype(np.float32).ravel(),
            "y": skills.y.astype(np.float32).ravel(),
            "heading": skills.heading.astype(np.float32).ravel(),
            "v": skills.v.astype(np.float32).ravel(),
            "s": skills.s.astype(np.float32).ravel(),
            "source_traj": np.repeat(skills.source_traj.astype(np.int32), m),
            "source_step": np.repeat(skills.source_step.astype(np.int16), m),
        }
    )


def skills_from_frame(df: pd.DataFrame) -> Skills:
    """Inverse of :func:`skills_to_frame` (float64 arrays); rows sorted by id, step."""
    m = int(df["step"].max()) + 1
    n = len(df) // m
    if n * m != len(df):
        raise ValueError("skills table is not rectangular (missing steps?)")

    def grid(col: str) -> np.ndarray:
        return df[col].to_numpy(np.float64).reshape(n, m)

    t = df["t"].to_numpy(np.float64)
    return Skills(
        x=grid("x"),
        y=grid("y"),
        heading=grid("heading"),
        v=grid("v"),
        s=grid("s"),
        source_traj=df["source_traj"].to_numpy()[::m],
        source_step=df["source_step"].to_numpy()[::m],
        dt_s=float(t[1] - t[0]) if m > 1 else 0.1,
    )
