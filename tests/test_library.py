"""Slicing into ego-frame windows and the 5-D one-per-key filter."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from taec.params import Params
from taec.skills import diversity
from taec.skills.compose import generate_raw
from taec.skills.library import (
    bin_sizes,
    build_library,
    filter_one_per_key,
    occupancy_edges,
    skills_from_frame,
    skills_to_frame,
    slice_windows,
    stride_for,
    terminal_features,
    window_features,
    windows_per_trajectory,
)
from taec.skills.library_kernels import histogram2d, wrap_angle
from tests.helpers import tiny_dict


@pytest.fixture(scope="module")
def params() -> Params:
    return Params.model_validate(tiny_dict())


@pytest.fixture(scope="module")
def raw(params):  # type: ignore[no-untyped-def]
    return generate_raw(params, progress=False)


@pytest.mark.parametrize(
    ("n", "t", "expected"),
    [(40, 1, 40), (40, 10, 7), (40, 20, 3), (20, 20, 1), (20, 10, 3), (9, 10, 0)],
)
def test_window_count_formula(n: int, t: int, expected: int) -> None:
    assert windows_per_trajectory(n, t) == expected


@pytest.mark.parametrize(("t", "stride"), [(1, 1), (2, 1), (10, 5), (20, 10), (15, 7)])
def test_stride_is_half_the_window(t: int, stride: int) -> None:
    # the paper's stride T/2 (at least one step), by hand per case
    assert stride_for(t) == stride


@pytest.mark.parametrize("horizon", [1, 10, 20])
def test_slicing_count_and_every_skill_starts_at_origin(raw, horizon: int) -> None:  # type: ignore[no-untyped-def]
    w = slice_windows(raw, horizon)
    n_steps = raw.x.shape[1] - 1
    assert w.n == raw.n * windows_per_trajectory(n_steps, horizon)
    assert w.x.shape == (w.n, horizon + 1)
    np.testing.assert_allclose(w.x[:, 0], 0.0, atol=1e-12)
    np.testing.assert_allclose(w.y[:, 0], 0.0, atol=1e-12)
    np.testing.assert_allclose(w.heading[:, 0], 0.0, atol=1e-12)
    np.testing.assert_allclose(w.s[:, 0], 0.0, atol=1e-12)
    # Speeds keep their raw values (v0 is not re-based).
    np.testing.assert_array_equal(w.v[:, 0], raw.v[w.source_traj, w.source_step])


def test_ego_frame_round_trips_to_world(raw) -> None:  # type: ignore[no-untyped-def]
    w = slice_windows(raw, 10)
    i, k = w.source_traj, w.source_step.astype(int)
    x0, y0, h0 = raw.x[i, k], raw.y[i, k], raw.heading[i, k]
    c, s = np.cos(h0)[:, None], np.sin(h0)[:, None]
    xw = x0[:, None] + c * w.x - s * w.y
    yw = y0[:, None] + s * w.x + c * w.y
    cols = k[:, None] + np.arange(11)
    np.testing.assert_allclose(xw, raw.x[i[:, None], cols], atol=1e-9)
    np.testing.assert_allclose(yw, raw.y[i[:, None], cols], atol=1e-9)


def test_filter_keeps_exactly_one_per_key_closest_to_mean(raw, params) -> None:  # type: ignore[no-untyped-def]
    w = slice_windows(raw, 10)
    feat = terminal_features(w)
    cell = bin_sizes(params.library.bins, 10, 0.1)
    kept, stats = filter_one_per_key(feat, cell)
    keys = np.floor(feat / cell).astype(np.int64)
    all_keys = {tuple(k) for k in keys}
    kept_keys = [tuple(k) for k in keys[kept]]
    assert len(kept_keys) == len(set(kept_keys)) == len(all_keys) == stats["keys"]
    # Brute force on a sample of cells: the kept member is nearest to the cell mean.
    by_key: dict[tuple, list[int]] = {}
    for idx, k in enumerate(map(tuple, keys)):
        by_key.setdefault(k, []).append(idx)
    kept_of = dict(zip(kept_keys, kept.tolist(), strict=True))
    for k in list(by_key)[:: max(1, len(by_key) // 200)]:
        members = np.array(by_key[k])
        mean = feat[members].mean(axis=0)
        d = np.sum(((feat[members] - mean) / cell) ** 2, axis=1)
        chosen = int(np.flatnonzero(members == kept_of[k])[0])
        assert d[chosen] <= d.min() + 1e-9


def test_filter_is_idempotent_and_order_independent(raw, params) -> None:  # type: ignore[no-untyped-def]
    w = slice_windows(raw, 10)
    feat = terminal_features(w)
    cell = bin_sizes(params.library.bins, 10, 0.1)
    kept, _ = filter_one_per_key(feat, cell)
    again, _ = filter_one_per_key(feat[kept], cell)
    np.testing.assert_array_equal(again, np.arange(len(kept)))
    rng = np.random.default_rng(0)
    perm = rng.permutation(len(feat))
    kept_perm, _ = filter_one_per_key(feat[perm], cell)

    # The same cells keep the same features; only exact ties (duplicate windows) may pick
    # a different but identical member.
    def by_key(f: np.ndarray) -> np.ndarray:
        k = np.floor(f / cell)
        return f[np.lexsort(k.T[::-1])]

    np.testing.assert_allclose(by_key(feat[perm][kept_perm]), by_key(feat[kept]), atol=1e-9)


def test_filter_thins_the_straight_line_glut(raw, params) -> None:  # type: ignore[no-untyped-def]
    _, kept, m = build_library(raw, 10, params.library.bins)
    assert 0 < m["kept"] < m["sliced"]
    assert m["straight_fraction_kept"] < m["straight_fraction_sliced"]
    assert m["occupancy"]["keys"] == m["kept"]


def test_skills_frame_round_trip(raw, params) -> None:  # type: ignore[no-untyped-def]
    _, kept, _ = build_library(raw, 10, params.library.bins)
    df = skills_to_frame(kept)
    for col in ("skill_id", "step", "x", "y", "heading", "v"):
        assert col in df.columns
    assert df["step"].max() == 10
    back = skills_from_frame(df)
    np.testing.assert_allclose(back.x, kept.x, atol=1e-4)
    np.testing.assert_array_equal(back.source_traj, kept.source_traj)


def test_filter_matches_the_full_lexsort_rule_with_many_exact_ties() -> None:
    rng = np.random.default_rng(3)
    # Coarse values make many equal distances inside a key, so every tie-break fires.
    feat = rng.integers(0, 6, size=(20_000, 5)).astype(np.float64) * 0.25
    cell = np.full(5, 0.5)
    kept, stats = filter_one_per_key(feat, cell)
    keys = np.floor(feat / cell).astype(np.int64)
    _, inverse, counts = np.unique(keys, axis=0, return_inverse=True, return_counts=True)
    inverse = inverse.ravel()
    means = np.zeros((counts.size, 5))
    np.add.at(means, inverse, feat)
    means /= counts[:, None]
    dist = np.round(np.sum(((feat - means[inverse]) / cell) ** 2, axis=1), 9)
    order = np.lexsort((np.arange(len(feat)), *feat.T[::-1], dist, inverse))
    first = np.ones(len(feat), dtype=bool)
    first[1:] = inverse[order][1:] != inverse[order][:-1]
    np.testing.assert_array_equal(kept, np.sort(order[first]))
    assert stats["keys"] == counts.size < len(feat)


# The compiled window kernels (taec.skills.library_kernels) replace NumPy expressions;
# these are those expressions (the code before the kernels), to the bit.


def _wrap_numpy(a: np.ndarray) -> np.ndarray:
    return np.pi - np.mod(np.pi - a, 2.0 * np.pi)


def _features_numpy(raw, horizon: int) -> np.ndarray:  # type: ignore[no-untyped-def]
    n_steps = raw.x.shape[1] - 1
    stride = stride_for(horizon)
    first, last = slice(0, n_steps - horizon + 1, stride), slice(horizon, n_steps + 1, stride)
    x, y, h, v, s = (
        np.asarray(a, dtype=np.float64) for a in (raw.x, raw.y, raw.heading, raw.v, raw.s)
    )
    c, sn = np.cos(h[:, first]), np.sin(h[:, first])
    dx, dy = x[:, last] - x[:, first], y[:, last] - y[:, first]
    cols = (
        c * dx + sn * dy,
        c * dy - sn * dx,
        _wrap_numpy(h[:, last] - h[:, first]),
        v[:, last],
        s[:, last] - s[:, first],
    )
    return np.stack([a.ravel() for a in cols], axis=1)


def _filter_numpy(feat: np.ndarray, cell: np.ndarray) -> np.ndarray:
    """The filter's rule by NumPy: nearest the key's mean (np.bincount sums), rounded to
    1e-9, then the smallest features, then the lowest index."""
    keys = np.floor(feat / cell).astype(np.int64)
    _, inverse, counts = np.unique(keys, axis=0, return_inverse=True, return_counts=True)
    inverse = inverse.ravel()
    sums = np.stack([np.bincount(inverse, feat[:, j], counts.size) for j in range(5)], 1)
    dist = np.round(np.sum(((feat - (sums / counts[:, None])[inverse]) / cell) ** 2, axis=1), 9)
    order = np.lexsort((np.arange(len(feat)), *feat.T[::-1], dist, inverse))
    first = np.ones(len(feat), dtype=bool)
    first[1:] = inverse[order][1:] != inverse[order][:-1]
    return np.sort(order[first])


def _float32(raw):  # type: ignore[no-untyped-def]
    """``raw`` with its states as the raw table stores them (float32)."""
    return replace(
        raw,
        **{
            k: getattr(raw, k).astype(np.float32) for k in ("x", "y", "heading", "course", "v", "s")
        },
    )


def test_wrap_is_numpys_modulo_to_the_bit() -> None:
    rng = np.random.default_rng(1)
    a = np.concatenate(
        [
            rng.uniform(-20, 20, 200_000),
            np.arange(-8, 9) * np.pi,
            [0.0, -0.0, 2 * np.pi, -2 * np.pi, 1e-300, 1e6],
        ]
    )
    got = np.array([wrap_angle(v) for v in a[:2000]] + list(map(wrap_angle, a[-23:])))
    want = np.concatenate([_wrap_numpy(a[:2000]), _wrap_numpy(a[-23:])])
    np.testing.assert_array_equal(got.view(np.int64), want.view(np.int64))  # zeros' signs too


@pytest.mark.parametrize("horizon", [1, 10, 20])
def test_window_features_and_slices_are_the_numpy_expressions(raw, horizon: int) -> None:  # type: ignore[no-untyped-def]
    want = _features_numpy(raw, horizon)
    for r in (raw, _float32(raw)):
        np.testing.assert_array_equal(window_features(r, horizon), _features_numpy(r, horizon))
    np.testing.assert_array_equal(window_features(raw, horizon), want)
    # The features of sliced windows are the windows' own (the same arithmetic).
    np.testing.assert_array_equal(terminal_features(slice_windows(raw, horizon)), want)


@pytest.mark.parametrize("horizon", [1, 10, 20])
def test_build_library_is_the_filter_of_every_window(raw, params, horizon: int) -> None:  # type: ignore[no-untyped-def]
    """Two passes without stored features choose what the filter of the stored ones
    chooses; float32 states (as stored) give the library of their float64 values."""
    feat = window_features(raw, horizon)
    cell = bin_sizes(params.library.bins, horizon, 0.1)
    kept_idx, stats = filter_one_per_key(feat, cell)
    np.testing.assert_array_equal(kept_idx, _filter_numpy(feat, cell))
    occ, kept, m = build_library(raw, horizon, params.library.bins)
    want = slice_windows(raw, horizon, kept_idx)
    for k in ("x", "y", "heading", "v", "s", "source_traj", "source_step"):
        np.testing.assert_array_equal(getattr(kept, k), getattr(want, k))
    assert m["occupancy"] == stats and m["sliced"] == len(feat) == occ.windows
    lo, hi = feat[:, :2].min(axis=0), feat[:, :2].max(axis=0)
    for got, edges in zip(
        (occ.edges_x, occ.edges_y), occupancy_edges(lo, hi, (cell[0], cell[1])), strict=True
    ):
        np.testing.assert_array_equal(got, edges)
    hist = np.histogram2d(feat[:, 0], feat[:, 1], bins=(occ.edges_x, occ.edges_y))[0]
    np.testing.assert_array_equal(occ.counts, hist)
    straight = np.mean((np.abs(feat[:, 1]) < cell[1]) & (np.abs(feat[:, 2]) < cell[2]))
    assert m["straight_fraction_sliced"] == float(straight)
    occ32, kept32, m32 = build_library(_float32(raw), horizon, params.library.bins)
    occ64, kept64, m64 = build_library(
        replace(
            _float32(raw),
            **{
                k: getattr(_float32(raw), k).astype(np.float64)
                for k in ("x", "y", "heading", "v", "s")
            },
        ),
        horizon,
        params.library.bins,
    )
    assert m32 == m64
    np.testing.assert_array_equal(occ32.counts, occ64.counts)
    for k in ("x", "y", "heading", "v", "s"):
        np.testing.assert_array_equal(getattr(kept32, k), getattr(kept64, k))


def test_filter_grows_its_key_table_and_hashes_every_key_apart() -> None:
    """Over 2048 keys (the table grows), runs of one key and keys seen again later."""
    rng = np.random.default_rng(8)
    feat = rng.integers(-40, 40, size=(30_000, 5)).astype(np.float64) * 0.37
    feat[1000:1500] = feat[1000]  # a run of one key
    feat[-300:] = feat[:300]  # keys seen again
    cell = np.array([0.5, 0.5, 0.7, 0.9, 2.0])
    kept, stats = filter_one_per_key(feat, cell)
    np.testing.assert_array_equal(kept, _filter_numpy(feat, cell))
    assert stats["keys"] == len(np.unique(np.floor(feat / cell), axis=0)) > 2048
    with pytest.raises(ValueError, match="5 features"):
        filter_one_per_key(feat[:, :4], cell[:4])


def test_histogram_is_numpys_with_points_on_the_edges() -> None:
    rng = np.random.default_rng(2)
    bx, by = np.arange(-1.0, 1.01, 0.25), np.linspace(0.0, 3.0, 7)
    x = np.concatenate([rng.uniform(-1.5, 1.5, 5000), bx, bx])
    y = np.concatenate(
        [rng.uniform(-0.5, 3.5, 5000), by[:1].repeat(bx.size), by[-1:].repeat(bx.size)]
    )
    np.testing.assert_array_equal(histogram2d(x, y, bx, by), np.histogram2d(x, y, bins=(bx, by))[0])


def test_reference_lateral_accel_is_the_numpy_expression() -> None:
    """The diversity check's reference set: its lateral-acceleration maximum without
    the (candidates, T + 1) arrays is that of lateral_accel on them."""
    veh = Params.model_validate(tiny_dict()).vehicle
    for horizon, curvature in ((1, "course"), (10, "course"), (20, "yaw")):
        d0, d1, acc = (
            a.ravel()
            for a in np.meshgrid(
                np.linspace(-0.7, 0.7, 9),
                np.linspace(-0.7, 0.7, 5),
                np.linspace(-5, 5, 7),
                indexing="ij",
            )
        )
        rate = (d1 - d0) / (horizon * veh.dt_s)
        t = np.arange(horizon + 1) * veh.dt_s
        lat = diversity.lateral_accel(
            5.0 + acc[:, None] * t, d0[:, None] + rate[:, None] * t, rate[:, None], veh, curvature
        )
        got = diversity._max_abs_lateral_accel(d0, rate, acc, 7, 5.0, t, veh, curvature)
        np.testing.assert_array_equal(got, np.max(np.abs(lat), axis=1))
