"""Skill diversity: the coverage measure, the reference manoeuvre set, the decoder sampling."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from taec.kinematics import Bicycle
from taec.params import VehicleParams
from taec.skills import diversity as D
from taec.skills.library import Skills
from taec.vae.model import SkillVAE, VaeConfig
from tests.helpers import load_script

VEH = VehicleParams()
TOL_H = math.radians(5.0)


def _brute_force(t: np.ndarray, p: np.ndarray, xy: float, h: float, v: float) -> np.ndarray:
    d_xy = np.hypot(t[:, None, 0] - p[None, :, 0], t[:, None, 1] - p[None, :, 1])
    dh = np.angle(np.exp(1j * (t[:, None, 2] - p[None, :, 2])))
    dv = np.abs(t[:, None, 3] - p[None, :, 3])
    return ((d_xy <= xy) & (np.abs(dh) <= h) & (dv <= v)).any(axis=1)


@pytest.fixture(scope="module")
def ref8() -> D.ReferenceSet:
    return D.reference_set(VEH, 8.0, 10, 31, 31, 21)


# --- coverage ---------------------------------------------------------------------------


def test_coverage_of_a_set_by_itself_is_one_and_by_a_far_copy_zero(ref8) -> None:  # type: ignore[no-untyped-def]
    e = ref8.end
    assert D.coverage(e, e) == 1.0
    # Shifted beyond the set's own extent in any one dimension: nothing is covered.
    extent = e.max(axis=0) - e.min(axis=0) + 0.01
    for dim in range(4):
        shift = np.zeros(4)
        shift[dim] = extent[dim]
        assert D.coverage(e, e + shift) == 0.0, dim
        assert D.coverage(e, e - shift) == 0.0, dim
    # A whole turn of heading is the same heading.
    assert D.coverage(e, e + np.array([0.0, 0.0, 2.0 * np.pi, 0.0])) == 1.0


def test_coverage_is_a_fraction_of_targets() -> None:
    t = np.array([[0.0, 0, 0, 5], [3.0, 0, 0, 5], [6.0, 0, 0, 5], [9.0, 0, 0, 5]])
    assert D.coverage(t, t[:1] + [0.1, 0, 0, 0]) == 0.25
    assert D.coverage(t, np.zeros((0, 4))) == 0.0
    assert math.isnan(D.coverage(np.zeros((0, 4)), t))


_T = np.array([[5.0, 1.0, 0.3, 6.0]])
_E = 1e-6


@pytest.mark.parametrize(
    ("offset", "inside"),
    [
        ((0.5 - _E, 0, 0, 0), True),
        ((0.5 + _E, 0, 0, 0), False),
        ((0, -(0.5 - _E), 0, 0), True),
        ((0, -(0.5 + _E), 0, 0), False),
        ((0.35, 0.35, 0, 0), True),  # hypot 0.495: Euclidean, not a box
        ((0.36, 0.36, 0, 0), False),  # hypot 0.509, though each |d| < 0.5
        ((0, 0, TOL_H - _E, 0), True),
        ((0, 0, -(TOL_H + _E), 0), False),
        ((0, 0, 0, 0.5 - _E), True),
        ((0, 0, 0, -(0.5 + _E)), False),
        ((0.49, 0, TOL_H - _E, 0.49), True),
        ((0.49, 0, TOL_H + _E, 0.49), False),
    ],
)
def test_point_just_inside_or_outside_each_tolerance(offset, inside: bool) -> None:  # type: ignore[no-untyped-def]
    p = _T + np.array(offset)
    assert D.coverage(_T, p) == float(inside)
    assert D.coverage(p, _T) == float(inside)  # symmetric


def test_heading_tolerance_wraps_around_pi() -> None:
    t = np.array([[0.0, 0.0, np.pi - 0.01, 3.0]])
    assert D.coverage(t, np.array([[0.0, 0.0, -np.pi + 0.01, 3.0]])) == 1.0
    assert D.coverage(t, np.array([[0.0, 0.0, -np.pi + 0.08, 3.0]])) == 0.0  # 5.2 deg


def test_custom_tolerances_are_used() -> None:
    t = np.array([[0.0, 0.0, 0.0, 0.0]])
    p = np.array([[0.9, 0.0, 0.15, 0.9]])
    assert D.coverage(t, p) == 0.0
    assert D.coverage(t, p, tol_xy_m=1.0, tol_heading_rad=0.2, tol_v_mps=1.0) == 1.0
    with pytest.raises(ValueError, match="> 0"):
        D.coverage(t, p, tol_xy_m=0.0)


@pytest.mark.parametrize("tol_h", [TOL_H, math.radians(150.0), 4.0])
def test_grid_hash_matches_brute_force_on_cell_boundaries(tol_h: float) -> None:
    rng = np.random.default_rng(3)

    # Values on multiples of a quarter tolerance put many pairs exactly on cell edges
    # and exactly at the tolerance.
    def sample(n: int) -> np.ndarray:
        q = rng.integers(-16, 17, size=(n, 4)) * np.array([0.125, 0.125, tol_h / 4, 0.125])
        q[:, 2] = rng.integers(-24, 25, size=n) * tol_h / 4
        q[: n // 4] += rng.normal(0.0, 0.05, size=(n // 4, 4))
        q[:, 2] = np.mod(q[:, 2] + np.pi, 2 * np.pi) - np.pi
        return q

    t, p = sample(600), sample(400)
    got = D.covered_mask(t, p, 0.5, tol_h, 0.5, max_pairs=257)  # many small chunks
    np.testing.assert_array_equal(got, _brute_force(t, p, 0.5, tol_h, 0.5))
    assert 0.05 < got.mean() < 0.95  # the test exercises both outcomes


# --- reference set ----------------------------------------------------------------------


def test_lateral_accel_matches_hand_computed_values() -> None:
    # Straight wheel turning at 1 rad/s: beta' = l_r / L * 1 = 0.5 rad/s; a = v beta'.
    assert D.lateral_accel(np.array(4.0), np.array(0.0), np.array(1.0), VEH) == pytest.approx(2.0)
    assert D.lateral_accel(np.array(4.0), np.array(0.0), np.array(1.0), VEH, "yaw") == 0.0
    # Steady steering with beta = 30 deg: v^2 sin(beta) / l_r = 25 * 0.5 / 2.5.
    delta = math.atan(2.0 * math.tan(math.pi / 6))
    a = D.lateral_accel(np.array(5.0), np.array(delta), np.array(0.0), VEH)
    assert a == pytest.approx(5.0)
    assert D.lateral_accel(np.array(5.0), np.array(-delta), np.array(0.0), VEH) == pytest.approx(
        -5.0
    )
    with pytest.raises(ValueError, match="course"):
        D.lateral_accel(np.array(1.0), np.array(0.0), np.array(0.0), VEH, "path")  # type: ignore[arg-type]


@pytest.mark.parametrize("v0", [0.0, 2.0, 8.0, 12.0, 15.0])
def test_reference_set_respects_every_limit(v0: float) -> None:
    r = D.reference_set(VEH, v0, 10, 25, 25, 21)
    assert r.n > 0
    assert r.states.shape == (r.n, 11, 4) and r.controls.shape == (r.n, 10, 2)
    v = r.states[..., 3]
    assert v.min() >= VEH.speed_min_mps - 1e-9 and v.max() <= VEH.speed_max_mps + 1e-9
    assert np.abs(r.controls[..., 0]).max() <= VEH.accel_max_mps2 + 1e-12
    assert np.abs(r.controls[..., 1]).max() <= VEH.steer_max_rad + 1e-12
    assert np.abs(r.steer_end).max() <= VEH.steer_max_rad + 1e-12
    # The bicycle's speed clip never fired: speed changes by exactly a dt each step.
    np.testing.assert_allclose(np.diff(v, axis=1), r.controls[..., 0] * VEH.dt_s, atol=1e-9)
    # Steering is linear in time, from steer0 towards steer_end at t = T dt.
    t = np.arange(10) * VEH.dt_s
    line = r.steer0[:, None] + (r.steer_end - r.steer0)[:, None] * t / 1.0
    np.testing.assert_allclose(r.controls[..., 1], line, atol=1e-12)
    # Lateral acceleration, written out here: v^2 sin(beta)/l_r + v dbeta/dt at k = 0..T.
    tt = np.arange(11) * VEH.dt_s
    delta = r.steer0[:, None] + (r.steer_end - r.steer0)[:, None] * tt
    rate = (r.steer_end - r.steer0)[:, None] / 1.0
    speed = v0 + r.accel[:, None] * tt
    beta = np.arctan(0.5 * np.tan(delta))
    dbeta = 0.5 / np.cos(delta) ** 2 / (1.0 + 0.25 * np.tan(delta) ** 2) * rate
    a_lat = speed**2 * np.sin(beta) / 2.5 + speed * dbeta
    assert np.abs(a_lat).max() <= VEH.lat_accel_max_mps2 + 1e-9
    # Physically: the finite-difference v d(course)/dt of the integrated states stays near
    # the limit too (course = direction of motion = heading + beta).
    moving = v[:, :-1].min(axis=1) > 0.1
    if moving.any():
        st = r.states[moving]
        course = np.arctan2(np.diff(st[..., 1], axis=1), np.diff(st[..., 0], axis=1))
        fd = st[:, 1:-1, 3] * np.diff(course, axis=1) / VEH.dt_s
        assert np.abs(fd).max() <= 1.1 * VEH.lat_accel_max_mps2


def test_limits_bind_where_expected() -> None:
    slow = D.reference_set(VEH, 2.0, 10, 21, 21, 21)
    assert slow.dropped["speed_range"] > 0  # braking to below 0 m/s
    assert slow.accel.min() >= -2.0 - 1e-9
    fast = D.reference_set(VEH, 12.0, 10, 41, 41, 21)
    assert fast.dropped["lateral_accel"] > fast.n  # most steering is too much at 12 m/s
    assert fast.dropped["speed_range"] > 0  # a > 3 m/s^2 exceeds 15 m/s
    # Steady-state full lock at 12 m/s would be 4 x the limit; only counter-steering
    # (a rate term of the opposite sign) lets delta(0) exceed the steady-state 0.21 rad.
    assert np.abs(fast.steer0).max() < 0.35
    yaw = D.reference_set(VEH, 12.0, 10, 41, 41, 21, curvature="yaw")
    assert yaw.n != fast.n  # the definition matters
    with pytest.raises(ValueError, match="outside"):
        D.reference_set(VEH, 16.0, 10, 3, 3, 3)


def test_reference_contains_straight_driving_and_s_curves(ref8) -> None:  # type: ignore[no-untyped-def]
    e = ref8.end
    # Straight at constant speed: 8 m in 1 s, y = heading = 0.
    straight = np.all(np.abs(e - np.array([8.0, 0.0, 0.0, 8.0])) < 1e-9, axis=1)
    assert straight.sum() == 1
    # Lane-change-like S-curves: a lateral offset with the heading back to ~0. They need
    # a counter-steer: delta(0) towards the offset, delta(T dt) the other way.
    s = (np.abs(e[:, 2]) < math.radians(1.0)) & (np.abs(e[:, 1]) > 0.5)
    assert s.sum() >= 4
    assert np.all(ref8.steer0[s] * ref8.steer_end[s] < 0)
    assert np.all(np.sign(e[s, 1]) == np.sign(ref8.steer0[s]))
    assert np.any(e[s, 1] > 0) and np.any(e[s, 1] < 0)  # both directions
    # Mirror symmetry of the grid: (y, heading) -> (-y, -heading).
    mirrored = e * np.array([1.0, -1.0, -1.0, 1.0])
    assert D.coverage(mirrored, e, 1e-3, 1e-3, 1e-3) == 1.0


def test_reference_size_responds_to_the_grids() -> None:
    sizes = {
        g: D.reference_set(VEH, 5.0, 10, *g).n for g in [(11, 11, 7), (21, 21, 7), (21, 21, 15)]
    }
    assert sizes[(11, 11, 7)] < sizes[(21, 21, 7)] < sizes[(21, 21, 15)]
    r = D.reference_set(VEH, 5.0, 10, 1, 1, 1)  # a single candidate: straight, a = 0
    assert r.candidates == 1 and r.n == 1
    np.testing.assert_allclose(r.end, [[5.0, 0.0, 0.0, 5.0]], atol=1e-12)
    assert D.reference_set(VEH, 5.0, 10, 5, 3, 4).candidates == 60
    e = D.reference_manoeuvres(VEH, 5.0, 10, 5, 3, 4)
    assert e.shape == (D.reference_set(VEH, 5.0, 10, 5, 3, 4).n, 4)
    # Longer horizon, same grid: end states lie further ahead.
    assert D.reference_manoeuvres(VEH, 5.0, 20, 5, 5, 5)[:, 0].max() > e[:, 0].max()


# --- library and decoder ----------------------------------------------------------------


def test_library_end_states_are_grouped_by_initial_speed() -> None:
    v0 = np.array([1.9, 2.5, 2.51, 5.0, 7.6, 8.0])
    n = v0.size
    x = np.linspace(0.0, 1.0, 3)[None, :] * v0[:, None]
    skills = Skills(
        x=x,
        y=np.zeros((n, 3)),
        heading=np.zeros((n, 3)),
        v=np.repeat(v0[:, None], 3, axis=1),
        s=x,
        source_traj=np.arange(n),
        source_step=np.zeros(n, dtype=np.int16),
        dt_s=0.5,
    )
    g = D.end_states_of_library(skills, (2.0, 5.0, 8.0, 12.0))
    np.testing.assert_allclose(g[2.0][:, 3], [1.9, 2.5])
    np.testing.assert_allclose(g[5.0][:, 0], [5.0])
    np.testing.assert_allclose(g[8.0][:, 3], [7.6, 8.0])
    assert g[12.0].shape == (0, 4)
    np.testing.assert_allclose(
        D.end_states_of_library(skills, (2.0,), window_mps=0.1)[2.0][:, 3], [1.9]
    )


def test_latent_samples_fill_the_box() -> None:
    z = D.latent_samples(5, 2.0, 1000, seed=1)
    assert z.shape == (1000, 5) and np.abs(z).max() <= 2.0 and np.abs(z).max() > 1.9
    np.testing.assert_array_equal(z, D.latent_samples(5, 2.0, 1000, seed=1))
    g = D.latent_samples(3, 2.0, 0, grid_per_dim=3)
    assert g.shape == (27, 3)
    assert {tuple(r) for r in g} >= {(-2.0, -2.0, -2.0), (0.0, 0.0, 0.0), (2.0, 2.0, 2.0)}


def test_decoder_skills_are_the_models_own_integrated_in_float64() -> None:
    torch.manual_seed(0)
    model = SkillVAE(VaeConfig(10, 3, 16, 16, Bicycle.from_params(VEH))).eval()
    z = D.latent_samples(3, 2.0, 300, seed=0)
    controls, states = D.decoder_skills(model, VEH, 6.0, z, batch_size=128)
    ref_u, ref_s = model.decode(torch.as_tensor(z, dtype=torch.float32), torch.full((300,), 6.0))
    np.testing.assert_allclose(controls, ref_u.numpy(), atol=1e-6)
    np.testing.assert_allclose(states, ref_s.numpy(), atol=1e-3)
    np.testing.assert_allclose(states[:, 0], np.tile([0.0, 0.0, 0.0, 6.0], (300, 1)))
    end = D.decoder_end_states(model, VEH, 6.0, z, batch_size=128)
    assert end.shape == (300, 4) and np.abs(end[:, 2]).max() <= np.pi
    np.testing.assert_allclose(end[:, :2], states[:, -1, :2])
    lat = D.max_lateral_accel(controls, states, VEH)
    assert lat.shape == (300,) and np.all(lat >= 0)


def test_max_lateral_accel_of_reference_controls_respects_the_limit(ref8) -> None:  # type: ignore[no-untyped-def]
    # Forward-difference rates equal the reference's exact rate (linear steering).
    lat = D.max_lateral_accel(ref8.controls, ref8.states, VEH)
    assert lat.max() <= VEH.lat_accel_max_mps2 + 1e-9
    assert lat.max() > 0.9 * VEH.lat_accel_max_mps2


def test_benchmark_exits_with_one_line_when_inputs_are_missing(tmp_path, capsys) -> None:  # type: ignore[no-untyped-def]
    mod = load_script("benchmarks/diversity.py", "bench_diversity")
    assert mod.main(["--data", str(tmp_path), "--out", str(tmp_path / "out")]) == 1
    err = capsys.readouterr().err.strip()
    assert err.startswith("error:") and "skills.parquet" in err and "\n" not in err
    assert not (tmp_path / "out").exists()


def test_diversity_rows_a_library_of_the_reference_covers_it_and_a_slow_one_does_not() -> None:
    from taec.params import DiversityParams

    div = DiversityParams(v0_mps=[8.0], steer_grid=7, accel_grid=5, decoder_samples=200)
    ref = D.reference_set(VEH, 8.0, 10, 7, 7, 5)
    st = ref.states

    def skills_of(states: np.ndarray) -> Skills:
        n = states.shape[0]
        return Skills(
            x=states[..., 0],
            y=states[..., 1],
            heading=states[..., 2],
            v=states[..., 3],
            s=np.zeros(states.shape[:2]),
            source_traj=np.arange(n),
            source_step=np.zeros(n, dtype=np.int16),
            dt_s=VEH.dt_s,
        )

    rows, sets = D.diversity_rows(VEH, div, skills_of(st))
    assert rows[0]["library_covers_reference"] == 1.0 and rows[0]["reference"] == ref.n
    assert set(sets[8.0]) == {"reference", "library"} and "decoder_covers_reference" not in rows[0]
    # only the skills that keep their speed: the braking and accelerating ones are missed
    steady = st[np.abs(ref.accel) < 1e-9]
    rows, _ = D.diversity_rows(VEH, div, skills_of(steady))
    assert 0.0 < rows[0]["library_covers_reference"] < 0.5
    torch.manual_seed(0)
    model = SkillVAE(VaeConfig(10, 3, 16, 16, Bicycle.from_params(VEH))).eval()
    rows, sets = D.diversity_rows(VEH, div, skills_of(st), model, 2.0, seed=0)
    assert sets[8.0]["decoder"].shape == (200, 4) and rows[0]["decoder_samples"] == 200
    assert 0.0 <= rows[0]["decoder_covers_reference"] <= 1.0
    assert list(D.diversity_metrics(div, rows)) == ["tolerance", "v0_8mps"]


def test_grid_hash_matches_brute_force_where_cells_are_crowded() -> None:
    # a T = 1 library's end states: thousands of points in a few cells, covering and not
    rng = np.random.default_rng(5)
    t = rng.normal(0.0, 1.0, size=(300, 4)) * np.array([1.0, 1.0, 0.1, 1.0])
    p = rng.normal(0.0, 0.4, size=(5000, 4)) * np.array([1.0, 1.0, 0.1, 1.0])
    p[::2, 3] += 3.0  # half the points out of every target's speed: long misses before hits
    for max_pairs in (1, 97, 2_000_000):  # one pair a round, uneven blocks, one round
        got = D.covered_mask(t, p, 0.5, TOL_H, 0.05, max_pairs=max_pairs)
        np.testing.assert_array_equal(got, _brute_force(t, p, 0.5, TOL_H, 0.05))
    assert 0.05 < got.mean() < 0.95
