"""Slicing into ego-frame windows and the 5-D one-per-key filter."""

from __future__ import annotations

import numpy as np
import pytest

from taec.params import Params
from taec.skills.compose import generate_raw
from taec.skills.library import (
    bin_sizes,
    build_library,
    filter_one_per_key,
    skills_from_frame,
    skills_to_frame,
    slice_windows,
    stride_for,
    terminal_features,
    windows_per_trajectory,
)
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
