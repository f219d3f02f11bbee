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


def _wrap(a: np.ndarray) -> np.ndarray:
    """Wrap angles to (-pi, pi]."""
    return np.pi - np.mod(np.pi - a, 2.0 * np.pi)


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
    rows, cols = traj[:, None], start[:, None] + np.arange(horizon + 1)[None, :]

    def cut(a: np.ndarray) -> np.ndarray:
        return a[rows, cols]  # (n_windows, T + 1)

    x, y, h, v, s = (cut(a) for a in (raw.x, raw.y, raw.heading, raw.v, raw.s))
    x0, y0, h0, s0 = x[:, :1], y[:, :1], h[:, :1], s[:, :1]
    c, sn = np.cos(h0), np.sin(h0)
    dx, dy = x - x0, y - y0
    return Skills(
        x=c * dx + sn * dy,
        y=-sn * dx + c * dy,
        heading=_wrap(h - h0),
        v=v,
        s=s - s0,
        source_traj=traj.astype(np.int32),
        source_step=start.astype(np.int16),
        dt_s=float(raw.t[1] - raw.t[0]),
    )


def window_features(raw: RawTrajectories, horizon: int) -> np.ndarray:
    """The 5-D key features ``(n_raw * w, 5)`` of every window, in the order of
    :func:`slice_windows`, computed from each window's first and last states only
    (the same arithmetic as slicing, so the same floats, without the T - 1 steps
    between: at T = 1 there are 14.7M windows)."""
    n_steps = raw.x.shape[1] - 1
    stride = stride_for(horizon)
    first = slice(0, n_steps - horizon + 1, stride)  # the starts of _window_starts
    last = slice(horizon, n_steps + 1, stride)

    # On the (n_raw, w) views, each result is written once into its row of a (5, n)
    # array (no reshape copies: memory traffic dominates at T = 1's 14.7M windows).
    n = raw.n * _window_starts(n_steps, horizon).size
    out = np.empty((5, n))
    col = [o.reshape(raw.n, -1) for o in out]
    h0 = raw.heading[:, first]
    c, sn = np.cos(h0), np.sin(h0)
    dx = raw.x[:, last] - raw.x[:, first]
    dy = raw.y[:, last] - raw.y[:, first]
    np.add(c * dx, sn * dy, out=col[0])
    np.subtract(c * dy, sn * dx, out=col[1])
    col[2][...] = _wrap(raw.heading[:, last] - h0)
    col[3][...] = raw.v[:, last]
    np.subtract(raw.s[:, last], raw.s[:, first], out=col[4])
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
    set again keeps all of it.

    Args:
        features: ``(n, 5)`` terminal features.
        cell: ``(5,)`` cell sizes.

    Returns:
        ``(kept, stats)``: sorted indices into ``features`` and occupancy statistics.
    """
    n = features.shape[0]
    if n == 0:
        return np.zeros(0, dtype=np.int64), {"keys": 0}
    keys = np.floor(features / cell).astype(np.int64)
    inverse, counts, by_key = _group(keys)
    n_keys = counts.size
    sums = np.stack(
        [np.bincount(inverse, features[:, j], n_keys) for j in range(features.shape[1])], 1
    )
    means = sums / counts[:, None]
    dist = np.sum(((features - means[inverse]) / cell) ** 2, axis=1)
    dist = np.round(dist, 9)
    # The member nearest its key's mean; ties to the smallest features, then index. The
    # one full lexsort this rule needs (8 keys) took 22 s on the 14.7M windows at T = 1,
    # so only the tied minimum-distance members of each key are sorted in full.
    first = np.concatenate([[0], np.cumsum(counts)[:-1]])
    d_sorted = dist[by_key]
    nearest = d_sorted == np.repeat(np.minimum.reduceat(d_sorted, first), counts)
    cand = by_key[nearest]  # grouped by key
    cand_key = inverse[cand]
    tied = np.bincount(cand_key, minlength=n_keys) > 1
    single = cand[~tied[cand_key]]
    multi = cand[tied[cand_key]]
    order = np.lexsort((multi, *features[multi].T[::-1], inverse[multi]))
    multi = multi[order]
    head = np.ones(multi.size, dtype=bool)
    head[1:] = inverse[multi][1:] != inverse[multi][:-1]
    kept = np.sort(np.concatenate([single, multi[head]]))
    stats = {
        "keys": int(n_keys),
        "members_per_key_mean": float(counts.mean()),
        "members_per_key_median": float(np.median(counts)),
        "members_per_key_p90": float(np.percentile(counts, 90)),
        "members_per_key_max": int(counts.max()),
        "singleton_keys": int((counts == 1).sum()),
    }
    return kept, stats


def _group(keys: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Group rows of integer ``keys`` ``(n, d)``.

    Returns ``(group index (n,), counts (g,), order (n,))``: groups are numbered in
    lexicographic key order, and ``order`` lists the rows group by group. Rows are
    packed into one int64 by mixed radix when the key space fits (one 1-D argsort
    instead of ``np.unique(axis=0)``).
    """
    lo = keys.min(axis=0)
    span = keys.max(axis=0) - lo + 1
    if float(np.prod(span.astype(np.float64))) < 2.0**62:
        packed = np.zeros(keys.shape[0], dtype=np.int64)
        for j in range(keys.shape[1]):
            packed = packed * span[j] + (keys[:, j] - lo[j])
        order = np.argsort(packed)  # any order within a key: the filter does not use it
        sp = packed[order]
        new = np.ones(sp.size, dtype=bool)
        new[1:] = sp[1:] != sp[:-1]
        inverse = np.empty(sp.size, dtype=np.int64)
        inverse[order] = np.cumsum(new) - 1
        counts = np.diff(np.append(np.flatnonzero(new), sp.size))
        return inverse, counts, order
    _, inverse, counts = np.unique(keys, axis=0, return_inverse=True, return_counts=True)
    inverse = inverse.ravel()
    return inverse, counts, np.argsort(inverse, kind="stable")


def _straight_fraction(feat: np.ndarray, cell: np.ndarray) -> float:
    """Share of skills that end within one cell of straight ahead (|y|, |heading|)."""
    if feat.shape[0] == 0:
        return 0.0
    return float(np.mean((np.abs(feat[:, 1]) < cell[1]) & (np.abs(feat[:, 2]) < cell[2])))


def build_library(
    raw: RawTrajectories, horizon: int, bins: LibraryBins
) -> tuple[np.ndarray, Skills, dict[str, Any]]:
    """Slice, frame and filter.

    Returns:
        ``(features, kept_skills, metrics)``: the 5-D key features ``(n_windows, 5)`` of
        every window (:func:`window_features`), the skills kept, and the metrics.
    """
    feat = window_features(raw, horizon)
    cell = bin_sizes(bins, horizon, float(raw.t[1] - raw.t[0]))
    kept_idx, occupancy = filter_one_per_key(feat, cell)
    kept = slice_windows(raw, horizon, kept_idx)
    kfeat = feat[kept_idx]
    n_steps = raw.x.shape[1] - 1
    metrics: dict[str, Any] = {
        "horizon": horizon,
        "stride": stride_for(horizon),
        "raw_trajectories": raw.n,
        "windows_per_trajectory": windows_per_trajectory(n_steps, horizon),
        "sliced": int(feat.shape[0]),
        "kept": kept.n,
        "kept_fraction": kept.n / max(feat.shape[0], 1),
        "occupancy": occupancy,
        "cell": dict(zip(FEATURES, map(float, cell), strict=True)),
        "straight_fraction_sliced": _straight_fraction(feat, cell),
        "straight_fraction_kept": _straight_fraction(kfeat, cell),
        "terminal_range": {
            f: [float(kfeat[:, i].min()), float(kfeat[:, i].max())] if kept.n else None
            for i, f in enumerate(FEATURES)
        },
    }
    return feat, kept, metrics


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
