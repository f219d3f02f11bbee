"""Compiled kernels of the skill library (:mod:`taec.skills.library`): window features,
the 5-D one-per-key filter and the end-point occupancy, in passes over the raw states.

Every kernel replays the NumPy expressions it replaces operation by operation, so each
float is the same to the bit (the library's bytes do not change):

* only IEEE-exact arithmetic, ``floor``, ``fmod``, ``rint`` and cos/sin, which give the
  same bits under numba (libm) as under NumPy on this machine (``tests/test_library.py``
  checks them against the NumPy expressions);
* sums in NumPy's order: ``np.bincount`` adds a key's members in row order from 0.0,
  ``np.sum`` over an axis of fewer than 8 terms adds them in order from 0.0;
* ``np.round(x, 9)`` is ``rint(x * 1e9) / 1e9``; ``np.mod`` of floats is ``npy_divmod``'s.

At T = 1 there are 12-22M windows: their features are computed again in each pass
instead of being stored (storing them took up to 0.9 GB of fresh memory, seconds of page
faults on a VM), and keys are hashed, not sorted (a few thousand keys). The loops keep features and
keys in 5-tuples, not in small arrays: that made them five times slower.

Shapes: ``states`` is the tuple of raw x, y, heading, v, s ``(n_raw, N + 1)`` (float32 as
stored, or float64); windows are numbered raw trajectory first, then start, as
:func:`taec.skills.library.slice_windows` orders them; ``cell`` is a 5-tuple of cell
sizes; the key table is ``(slots, keys)``: a power-of-two array of slots, at most half
full, each holding a key's number (-1: empty), and the keys ``(g, 5)`` by number.
"""

from __future__ import annotations

import math

import numba
import numpy as np

__all__ = [
    "wrap_angle",
    "window_features_into",
    "slice_into",
    "group_windows",
    "group_rows",
    "nearest_windows",
    "nearest_rows",
    "histogram2d",
    "count_straight",
]


@numba.njit(cache=True)
def wrap_angle(a: float) -> float:
    """``np.pi - np.mod(np.pi - a, 2 pi)`` of one angle [rad], with NumPy's float
    modulo (``npy_divmod``): fmod, then the divisor's sign; a zero takes its sign."""
    b = 2.0 * math.pi
    r = math.pi - a
    mod = r if -b < r < b else np.fmod(r, b)  # fmod is exact: r itself when |r| < b
    if mod != 0.0:
        if (b < 0.0) != (mod < 0.0):
            mod += b
    else:
        mod = math.copysign(0.0, b)
    return math.pi - mod


@numba.njit(cache=True)
def _window_feature(states, i, first, last):  # type: ignore[no-untyped-def]
    """The 5 key features of raw trajectory ``i`` from step ``first`` to ``last``, in
    float64: c dx + s dy, c dy - s dx, wrap(heading_T - heading_0), v_T, s_T - s_0, with
    c, s the cos and sin of heading_0."""
    x, y, heading, v, s = states
    h0 = np.float64(heading[i, first])
    c = math.cos(h0)
    sn = math.sin(h0)
    dx = np.float64(x[i, last]) - np.float64(x[i, first])
    dy = np.float64(y[i, last]) - np.float64(y[i, first])
    return (
        c * dx + sn * dy,
        c * dy - sn * dx,
        wrap_angle(np.float64(heading[i, last]) - h0),
        np.float64(v[i, last]),
        np.float64(s[i, last]) - np.float64(s[i, first]),
    )


@numba.njit(cache=True)
def window_features_into(states, horizon: int, stride: int, out: np.ndarray) -> None:  # type: ignore[no-untyped-def]
    """Every window's features into ``out (5, n_raw * w)``, in window order."""
    n_raw, m = states[0].shape
    w = (m - 1 - horizon) // stride + 1
    for i in range(n_raw):
        for k in range(w):
            f = _window_feature(states, i, k * stride, k * stride + horizon)
            for j in range(5):
                out[j, i * w + k] = f[j]


@numba.njit(cache=True)
def slice_into(states, traj: np.ndarray, start: np.ndarray, out) -> None:  # type: ignore[no-untyped-def]
    """Cut the windows of raw trajectories ``traj (k,)`` from steps ``start (k,)`` into
    ``out`` (x, y, heading, v, s, each ``(k, T + 1)``) in the frame of their first state:
    ``c dx + s dy``, ``-s dx + c dy``, wrap(h - h0), v and s - s0 (NumPy's order)."""
    x, y, heading, v, s = states
    ox, oy, oh, ov, os_ = out
    m = ox.shape[1]
    for r in range(traj.size):
        i, a = traj[r], start[r]
        x0, y0 = np.float64(x[i, a]), np.float64(y[i, a])
        h0, s0 = np.float64(heading[i, a]), np.float64(s[i, a])
        c = math.cos(h0)
        sn = math.sin(h0)
        for j in range(m):
            dx = np.float64(x[i, a + j]) - x0
            dy = np.float64(y[i, a + j]) - y0
            ox[r, j] = c * dx + sn * dy
            oy[r, j] = -sn * dx + c * dy
            oh[r, j] = wrap_angle(np.float64(heading[i, a + j]) - h0)
            ov[r, j] = v[i, a + j]
            os_[r, j] = np.float64(s[i, a + j]) - s0


@numba.njit(cache=True)
def _cell_key(f, cell):  # type: ignore[no-untyped-def]
    """``floor(f / cell)`` of 5-tuples, as int64."""
    return (
        np.int64(math.floor(f[0] / cell[0])),
        np.int64(math.floor(f[1] / cell[1])),
        np.int64(math.floor(f[2] / cell[2])),
        np.int64(math.floor(f[3] / cell[3])),
        np.int64(math.floor(f[4] / cell[4])),
    )


@numba.njit(cache=True)
def _key_hash(key) -> np.uint64:  # type: ignore[no-untyped-def]
    """A 64-bit hash of a key (multiply-xorshift, with splitmix64's constants)."""
    h = np.uint64(0x9E3779B97F4A7C15)
    for k in key:
        h = (h ^ np.uint64(k)) * np.uint64(0xBF58476D1CE4E5B9)
        h = h ^ (h >> np.uint64(29))
    h = (h ^ (h >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    return h ^ (h >> np.uint64(31))


@numba.njit(cache=True)
def _slot(slots, keys, key):  # type: ignore[no-untyped-def]
    """The slot of ``key``: where it is, or the empty slot where it belongs (linear
    probing; hand-written: numba's typed dict is several times slower, and sorting 22M
    packed keys, the NumPy way, costs seconds)."""
    mask = np.uint64(slots.size - 1)
    pos = _key_hash(key) & mask
    while True:
        e = slots[pos]
        if e < 0 or (
            keys[e, 0] == key[0]
            and keys[e, 1] == key[1]
            and keys[e, 2] == key[2]
            and keys[e, 3] == key[3]
            and keys[e, 4] == key[4]
        ):
            return pos
        pos = (pos + np.uint64(1)) & mask


def _new_table() -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """An empty key table with room for 2048 keys: slots, keys, members, sums."""
    cap = 1 << 12
    return (
        np.full(cap, -1, np.int64),
        np.empty((cap // 2, 5), np.int64),
        np.zeros(cap // 2, np.int64),
        np.zeros((cap // 2, 5)),
    )


@numba.njit(cache=True)
def _grow(slots, keys, counts, sums, g):  # type: ignore[no-untyped-def]
    """The table with twice the slots and its ``g`` keys re-inserted, with room for as
    many keys again."""
    cap = 2 * slots.size
    keys2 = np.empty((cap // 2, 5), np.int64)
    counts2 = np.zeros(cap // 2, np.int64)
    sums2 = np.zeros((cap // 2, 5))
    keys2[:g] = keys[:g]
    counts2[:g] = counts[:g]
    sums2[:g] = sums[:g]
    slots2 = np.full(cap, -1, np.int64)
    for q in range(g):
        key = (keys2[q, 0], keys2[q, 1], keys2[q, 2], keys2[q, 3], keys2[q, 4])
        slots2[_slot(slots2, keys2, key)] = q
    return slots2, keys2, counts2, sums2


@numba.njit(cache=True)
def _group_windows_part(states, horizon, stride, cell, i0, table, g, stats):  # type: ignore[no-untyped-def]
    """Pass 1 over the windows of raw trajectories ``i0, i0 + 1, ...`` while ``table``
    has room for a trajectory of new keys; returns ``(next trajectory, keys)``.

    Adds each window to its key's members and sums (in window order from 0.0, as
    ``np.bincount``; a key's sums stay in registers while consecutive windows share it:
    the same additions, four times faster than through memory), and updates ``stats``
    ``(5,)``: smallest and largest end point x, y [m] (``np.min`` / ``np.max``, up to
    the sign of a zero) and the number of windows with |y_T| < cell_y and
    |heading_T| < cell_heading.
    """
    slots, keys, counts, sums = table
    n_raw, m = states[0].shape
    w = (m - 1 - horizon) // stride + 1
    lo0, lo1, hi0, hi1, straight = stats[0], stats[1], stats[2], stats[3], stats[4]
    e = -1
    key = (np.int64(0), np.int64(0), np.int64(0), np.int64(0), np.int64(0))
    run = 0  # members of key e in this run of windows
    s0 = s1 = s2 = s3 = s4 = 0.0  # key e's sums during the run
    i = i0
    while i < n_raw and 2 * (g + w) <= slots.size:
        for k in range(w):
            f = _window_feature(states, i, k * stride, k * stride + horizon)
            new = _cell_key(f, cell)
            if e < 0 or new != key:  # consecutive windows often share their key
                if e >= 0:  # the run ends: its sums back to the table
                    counts[e] += run
                    sums[e, 0], sums[e, 1], sums[e, 2], sums[e, 3], sums[e, 4] = s0, s1, s2, s3, s4
                key = new
                pos = _slot(slots, keys, key)
                e = slots[pos]
                if e < 0:
                    e = g
                    g += 1
                    slots[pos] = e
                    for j in range(5):
                        keys[e, j] = key[j]
                run = 0
                s0, s1, s2, s3, s4 = sums[e, 0], sums[e, 1], sums[e, 2], sums[e, 3], sums[e, 4]
            run += 1
            s0 += f[0]
            s1 += f[1]
            s2 += f[2]
            s3 += f[3]
            s4 += f[4]
            lo0, hi0 = min(lo0, f[0]), max(hi0, f[0])
            lo1, hi1 = min(lo1, f[1]), max(hi1, f[1])
            if abs(f[1]) < cell[1] and abs(f[2]) < cell[2]:
                straight += 1.0
        i += 1
    if e >= 0:
        counts[e] += run
        sums[e, 0], sums[e, 1], sums[e, 2], sums[e, 3], sums[e, 4] = s0, s1, s2, s3, s4
    stats[0], stats[1], stats[2], stats[3], stats[4] = lo0, lo1, hi0, hi1, straight
    return i, g


def group_windows(
    states: tuple[np.ndarray, ...], horizon: int, stride: int, cell: tuple[float, ...]
):  # type: ignore[no-untyped-def]
    """Pass 1 of the filter over every window: the keys, and per key the members and
    the sums of their features.

    Returns ``(slots, keys (g, 5), members (g,), sums (g, 5), lo (2,), hi (2,),
    straight)``: the key table (keys numbered in order of first appearance); lo and hi
    the smallest and largest end point x, y [m]; straight, the number of windows with
    |y_T| < cell_y and |heading_T| < cell_heading (:func:`_group_windows_part`). The
    table grows here, between kernel calls (growing it inside the loop made the kernel
    take 10 s to compile).
    """
    table = _new_table()
    stats = np.array([np.inf, np.inf, -np.inf, -np.inf, 0.0])
    i, g = 0, 0
    while True:
        i, g = _group_windows_part(states, horizon, stride, cell, i, table, g, stats)
        if i >= states[0].shape[0]:
            break
        table = _grow(*table, g)
    slots, keys, counts, sums = table
    return (
        slots,
        keys[:g].copy(),
        counts[:g].copy(),
        sums[:g].copy(),
        stats[:2],
        stats[2:4],
        int(stats[4]),
    )


@numba.njit(cache=True)
def _group_rows_part(cols, cell, i0, table, g):  # type: ignore[no-untyped-def]
    """Pass 1 over the rows ``i0, i0 + 1, ...`` of ``cols (5, n)`` while ``table`` has
    room for a new key: as :func:`_group_windows_part`; returns ``(next row, keys)``."""
    slots, keys, counts, sums = table
    n = cols.shape[1]
    e = -1
    key = (np.int64(0), np.int64(0), np.int64(0), np.int64(0), np.int64(0))
    i = i0
    while i < n and 2 * (g + 1) <= slots.size:
        f = (cols[0, i], cols[1, i], cols[2, i], cols[3, i], cols[4, i])
        new = _cell_key(f, cell)
        if e < 0 or new != key:
            key = new
            pos = _slot(slots, keys, key)
            e = slots[pos]
            if e < 0:
                e = g
                g += 1
                slots[pos] = e
                for j in range(5):
                    keys[e, j] = key[j]
        counts[e] += 1
        for j in range(5):
            sums[e, j] += f[j]
        i += 1
    return i, g


def group_rows(cols: np.ndarray, cell: tuple[float, ...]):  # type: ignore[no-untyped-def]
    """Pass 1 of the filter over the rows of ``cols (5, n)``: :func:`group_windows`'
    first four results for given features."""
    table = _new_table()
    i, g = 0, 0
    while True:
        i, g = _group_rows_part(cols, cell, i, table, g)
        if i >= cols.shape[1]:
            break
        table = _grow(*table, g)
    slots, keys, counts, sums = table
    return slots, keys[:g].copy(), counts[:g].copy(), sums[:g].copy()


@numba.njit(cache=True)
def _distance(f, means, e, cell):  # type: ignore[no-untyped-def]
    """``np.round(np.sum(((f - mean) / cell) ** 2), 9)`` for key ``e``'s mean: the
    terms added from 0.0 in order, then ``rint(x * 1e9) / 1e9`` (written out: a loop
    over a tuple indexes it at run time)."""
    t0 = (f[0] - means[e, 0]) / cell[0]
    t1 = (f[1] - means[e, 1]) / cell[1]
    t2 = (f[2] - means[e, 2]) / cell[2]
    t3 = (f[3] - means[e, 3]) / cell[3]
    t4 = (f[4] - means[e, 4]) / cell[4]
    acc = 0.0 + t0 * t0
    acc += t1 * t1
    acc += t2 * t2
    acc += t3 * t3
    acc += t4 * t4
    return np.rint(acc * 1e9) / 1e9


@numba.njit(cache=True)
def _before(f, dist, best_f, best_dist):  # type: ignore[no-untyped-def]
    """Whether features ``f`` at ``dist`` come before the current choice ``best_f`` at
    ``best_dist``: a smaller distance, then smaller features in lexicographic order (as
    ``np.lexsort``: -0.0 equals 0.0); equals do not (the earlier row stays)."""
    if dist != best_dist:
        return dist < best_dist
    if f[0] != best_f[0]:
        return f[0] < best_f[0]
    if f[1] != best_f[1]:
        return f[1] < best_f[1]
    if f[2] != best_f[2]:
        return f[2] < best_f[2]
    if f[3] != best_f[3]:
        return f[3] < best_f[3]
    if f[4] != best_f[4]:
        return f[4] < best_f[4]
    return False


@numba.njit(cache=True)
def nearest_windows(states, horizon, stride, table, means, cell, edges):  # type: ignore[no-untyped-def]
    """Pass 2 of the filter over every window: per key the window nearest its mean
    (:func:`_before`'s order, the lowest window among equals), ``(g,)`` window numbers;
    and the end-point occupancy ``(len(bx) - 1, len(by) - 1)`` of every window on
    ``edges`` (bx, by), as :func:`histogram2d`. ``table``: slots and keys of
    :func:`group_windows`. A key's choice stays in registers during a run of windows
    that share it."""
    slots, keys = table
    bx, by = edges
    n_raw, m = states[0].shape
    w = (m - 1 - horizon) // stride + 1
    g = means.shape[0]
    best = np.full(g, -1, np.int64)
    best_dist = np.empty(g)
    best_f = np.empty((g, 5))
    hist = np.zeros((bx.size - 1, by.size - 1), np.int64)
    e = -1
    key = (np.int64(0), np.int64(0), np.int64(0), np.int64(0), np.int64(0))
    b, bd, bf = np.int64(-1), 0.0, (0.0, 0.0, 0.0, 0.0, 0.0)  # key e's choice in a run
    for i in range(n_raw):
        for k in range(w):
            f = _window_feature(states, i, k * stride, k * stride + horizon)
            new = _cell_key(f, cell)
            if e < 0 or new != key:
                if e >= 0:
                    best[e], best_dist[e] = b, bd
                    for j in range(5):
                        best_f[e, j] = bf[j]
                key = new
                e = slots[_slot(slots, keys, key)]
                b, bd = best[e], best_dist[e]
                bf = (best_f[e, 0], best_f[e, 1], best_f[e, 2], best_f[e, 3], best_f[e, 4])
            dist = _distance(f, means, e, cell)
            if b < 0 or _before(f, dist, bf, bd):
                b, bd, bf = np.int64(i * w + k), dist, f
            _histogram_add(hist, bx, by, f[0], f[1])
    if e >= 0:
        best[e], best_dist[e] = b, bd
        for j in range(5):
            best_f[e, j] = bf[j]
    return best, hist.astype(np.float64)


@numba.njit(cache=True)
def nearest_rows(cols, table, means, cell):  # type: ignore[no-untyped-def]
    """Pass 2 of the filter over the rows of ``cols (5, n)``: per key its row nearest
    the mean, ``(g,)``. ``table``: slots and keys of :func:`group_rows`."""
    slots, keys = table
    n = cols.shape[1]
    g = means.shape[0]
    best = np.full(g, -1, np.int64)
    best_dist = np.empty(g)
    best_f = np.empty((g, 5))
    e = -1
    key = (np.int64(0), np.int64(0), np.int64(0), np.int64(0), np.int64(0))
    for i in range(n):
        f = (cols[0, i], cols[1, i], cols[2, i], cols[3, i], cols[4, i])
        new = _cell_key(f, cell)
        if e < 0 or new != key:
            key = new
            e = slots[_slot(slots, keys, key)]
        dist = _distance(f, means, e, cell)
        if best[e] < 0 or _before(f, dist, best_f[e], best_dist[e]):
            best[e], best_dist[e] = i, dist
            for j in range(5):
                best_f[e, j] = f[j]
    return best


@numba.njit(cache=True)
def _bin_right(edges: np.ndarray, v: float) -> int:
    """``np.searchsorted(edges, v, side="right")`` (the number of edges <= v) for finite
    sorted edges and v: a guess from the mean spacing (the edges here are even), then
    corrected against the edges themselves, so the result is exact for any edges."""
    n = edges.size
    span = edges[n - 1] - edges[0]
    idx = 0
    if span > 0.0:
        idx = int(min(max((v - edges[0]) / span * (n - 1) + 1.0, 0.0), float(n)))
    while idx > 0 and v < edges[idx - 1]:
        idx -= 1
    while idx < n and v >= edges[idx]:
        idx += 1
    return idx


@numba.njit(cache=True)
def _histogram_add(h, bx, by, x, y):  # type: ignore[no-untyped-def]
    """Count the point (x, y) into ``h`` by ``np.histogram2d``'s rules: a bin holds its
    left edge, the last bin its right edge too; points outside are dropped."""
    ix = _bin_right(bx, x)
    if x == bx[-1]:
        ix -= 1
    iy = _bin_right(by, y)
    if y == by[-1]:
        iy -= 1
    if 1 <= ix <= bx.size - 1 and 1 <= iy <= by.size - 1:
        h[ix - 1, iy - 1] += 1  # int64 counts, as np.histogram2d's bincount


@numba.njit(cache=True)
def histogram2d(x: np.ndarray, y: np.ndarray, bx: np.ndarray, by: np.ndarray) -> np.ndarray:
    """``np.histogram2d(x, y, bins=(bx, by))[0]`` for finite points ``(n,)`` and edges:
    float64 counts ``(len(bx) - 1, len(by) - 1)``."""
    h = np.zeros((bx.size - 1, by.size - 1), np.int64)
    for i in range(x.size):
        _histogram_add(h, bx, by, x[i], y[i])
    return h.astype(np.float64)


@numba.njit(cache=True)
def count_straight(y: np.ndarray, heading: np.ndarray, cell_y: float, cell_h: float) -> int:
    """Number of skills with |y| < cell_y and |heading| < cell_h (arrays ``(n,)``)."""
    count = 0
    for i in range(y.size):
        if abs(y[i]) < cell_y and abs(heading[i]) < cell_h:
            count += 1
    return count
