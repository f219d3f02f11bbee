"""Cubic spiral solver: end poses, symmetry, straight lines, non-convergence."""

from __future__ import annotations

import numpy as np

from taec.skills import lattice


def _grid() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    gx, gy, gh = np.meshgrid(
        np.linspace(4, 64, 16),
        np.linspace(-16, 16, 17),
        np.deg2rad(np.linspace(-90, 90, 13)),
        indexing="ij",
    )
    return gx.ravel(), gy.ravel(), gh.ravel()


def _integrate_end(sol: lattice.SpiralSolution, n: int = 4001) -> tuple[np.ndarray, ...]:
    """Independent fine trapezoid integration of the solved course, to the end."""
    sig = np.linspace(0.0, 1.0, n)
    th = lattice.course(sig[None], sol.end_heading[:, None], sol.p[:, None])
    dx = np.cos(th)
    dy = np.sin(th)
    x = np.trapezoid(dx, sig, axis=1) * sol.length
    y = np.trapezoid(dy, sig, axis=1) * sol.length
    return x, y, th[:, -1]


def test_end_pose_reached_within_1cm_and_0_1deg() -> None:
    x, y, h = _grid()
    sol = lattice.solve_spirals(x, y, h)
    ok = sol.converged
    assert ok.mean() > 0.95
    xe, ye, he = _integrate_end(
        lattice.SpiralSolution(**{k: getattr(sol, k)[ok] for k in sol.__dataclass_fields__})
    )
    assert np.max(np.hypot(xe - x[ok], ye - y[ok])) < 0.01
    assert np.max(np.abs(np.rad2deg(he - h[ok]))) < 0.1


def test_boundary_curvature_is_zero_and_cubic() -> None:
    sol = lattice.solve_spirals(np.array([20.0]), np.array([5.0]), np.array([0.6]))
    k = lattice.curvature(np.array([0.0, 1.0]), sol.end_heading, sol.p, sol.length)
    np.testing.assert_allclose(k, 0.0, atol=1e-12)
    # kappa(s) is a cubic in s: its 4th finite difference vanishes.
    s = np.linspace(0, 1, 9)
    ks = lattice.curvature(s, sol.end_heading, sol.p, sol.length)
    assert np.max(np.abs(np.diff(ks, 4))) < 1e-12


def test_straight_end_node_gives_straight_path() -> None:
    sol = lattice.solve_spirals(np.array([5.0, 30.0]), np.zeros(2), np.zeros(2))
    assert sol.converged.all()
    np.testing.assert_allclose(sol.p, 0.0, atol=1e-12)
    np.testing.assert_allclose(sol.length, [5.0, 30.0], rtol=1e-12)
    table = lattice.build_path_table(sol, cg_to_rear_m=2.5)
    s = np.linspace(0, 30.0, 7)
    x, y, course, yaw, kap = table.states(np.ones(7, dtype=int), s)
    np.testing.assert_allclose(x, s, atol=1e-9)
    np.testing.assert_allclose([y, course, yaw, kap], 0.0, atol=1e-12)


def test_mirrored_lateral_offsets_give_mirrored_paths() -> None:
    x = np.array([10.0, 24.0, 40.0])
    y = np.array([3.0, 6.0, -8.0])
    h = np.deg2rad([20.0, -15.0, 45.0])
    a = lattice.solve_spirals(x, y, h)
    b = lattice.solve_spirals(x, -y, -h)
    np.testing.assert_allclose(b.p, -a.p, atol=1e-12)
    np.testing.assert_allclose(b.length, a.length, rtol=1e-12)
    ta = lattice.build_path_table(a, 2.5)
    tb = lattice.build_path_table(b, 2.5)
    np.testing.assert_allclose(tb.x, ta.x, atol=1e-12)
    np.testing.assert_allclose(tb.y, -ta.y, atol=1e-12)
    np.testing.assert_allclose(tb.yaw, -ta.yaw, atol=1e-12)


def test_non_converging_nodes_are_reported() -> None:
    x, y, h = _grid()
    sol = lattice.solve_spirals(x, y, h, max_iter=1)
    assert (~sol.converged).sum() > 0
    bad = ~sol.converged
    assert np.all(sol.residual_m[bad] >= 1e-6)
    assert np.all(sol.iterations[bad] == 1)


def test_batched_equals_one_at_a_time() -> None:
    x, y, h = (a[::37] for a in _grid())
    a = lattice.solve_spirals(x, y, h)
    b = lattice.solve_spirals_one_at_a_time(x, y, h)
    np.testing.assert_array_equal(a.converged, b.converged)
    np.testing.assert_allclose(a.p, b.p, atol=1e-9)
    np.testing.assert_allclose(a.length, b.length, atol=1e-9)


def test_path_table_matches_independent_integration() -> None:
    sol = lattice.solve_spirals(
        np.array([12.0, 30.0]), np.array([6.0, -4.0]), np.deg2rad([60.0, -10.0])
    )
    table = lattice.build_path_table(sol, cg_to_rear_m=2.5)
    frac = np.array([0.13, 0.5, 0.77, 1.0])
    for i in range(2):
        s = frac * sol.length[i]
        x, y, course, _, _ = table.states(np.full(4, i), s)
        sig = np.linspace(0.0, 1.0, 40001)
        th = lattice.course(sig, sol.end_heading[i], sol.p[i])
        for j, f in enumerate(frac):
            m = sig <= f
            xe = np.trapezoid(np.cos(th[m]), sig[m]) * sol.length[i]
            ye = np.trapezoid(np.sin(th[m]), sig[m]) * sol.length[i]
            assert abs(x[j] - xe) < 1e-4 and abs(y[j] - ye) < 1e-4


def test_yaw_follows_the_bicycle_relation() -> None:
    """d psi / ds = sin(course - psi) / l_r along the path (highway-env's kinematics)."""
    sol = lattice.solve_spirals(np.array([20.0]), np.array([8.0]), np.deg2rad([75.0]))
    table = lattice.build_path_table(sol, cg_to_rear_m=2.5)
    s = np.linspace(0.5, sol.length[0] - 0.5, 200)
    ds = 1e-4
    _, _, course, yaw, _ = table.states(np.zeros_like(s, dtype=int), s)
    _, _, _, yaw2, _ = table.states(np.zeros_like(s, dtype=int), s + ds)
    np.testing.assert_allclose((yaw2 - yaw) / ds, np.sin(course - yaw) / 2.5, atol=1e-4)
    # The slip starts at zero (the path starts straight) and stays within full lock.
    assert abs(course[0] - yaw[0]) < 0.01
    assert np.max(np.abs(course - yaw)) < np.arctan(0.5 * np.tan(np.pi / 4))


def test_straight_continuation_follows_the_bicycle_past_the_end() -> None:
    """Past s = L: on the line along the end course, yaw by d psi/ds = sin(course - psi)/l_r."""
    sol = lattice.solve_spirals(np.array([10.0]), np.array([5.0]), np.deg2rad([60.0]))
    table = lattice.build_path_table(sol, cg_to_rear_m=2.5)
    length = sol.length[0]
    s = length + np.linspace(0.0, 12.0, 121)
    x, y, course, yaw, kappa = table.states(np.zeros_like(s, dtype=int), s)
    x_end, y_end, _, yaw_end, _ = table.states(np.zeros(1, dtype=int), np.array([length]))
    np.testing.assert_allclose(course, np.deg2rad(60.0), atol=1e-12)
    np.testing.assert_array_equal(kappa, 0.0)
    np.testing.assert_allclose(x, x_end + (s - length) * np.cos(np.deg2rad(60.0)), atol=1e-12)
    np.testing.assert_allclose(y, y_end + (s - length) * np.sin(np.deg2rad(60.0)), atol=1e-12)
    # An independent fine RK4 integration of the yaw from the end state.
    psi, h = float(yaw_end[0]), 1e-3
    f = lambda p: np.sin(np.deg2rad(60.0) - p) / 2.5  # noqa: E731
    ref = [psi]
    for _ in range(12000):
        k1 = f(psi)
        k2 = f(psi + h / 2 * k1)
        k3 = f(psi + h / 2 * k2)
        k4 = f(psi + h * k3)
        psi += h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        ref.append(psi)
    np.testing.assert_allclose(yaw, np.asarray(ref)[::100], atol=1e-9)
    # The slip at the end is not zero (the yaw lags the course) and decays towards it.
    slip = course - yaw
    assert slip[0] > 0.01 and np.all(np.diff(slip) < 0) and slip[-1] < 0.01 * slip[0]


# The NumPy expressions the compiled path tables and look-ups replace (the code before
# they were kernels); the kernels must give the same floats, bit for bit.


def _table_numpy(sol: lattice.SpiralSolution, cg_to_rear_m: float, m: int) -> tuple:
    he, pp, L = sol.end_heading, sol.p, sol.length
    n = he.shape[0]
    sig = np.linspace(0.0, 1.0, m + 1)
    nodes = sig[:-1, None] + (0.5 / m) * (np.polynomial.legendre.leggauss(4)[0] + 1.0)
    w4 = np.polynomial.legendre.leggauss(4)[1]
    th_n = lattice.course(nodes[None], he[:, None, None], pp[:, None, None])
    seg_x = (np.cos(th_n) * w4).sum(-1) * (0.5 / m) * L[:, None]
    seg_y = (np.sin(th_n) * w4).sum(-1) * (0.5 / m) * L[:, None]
    x = np.concatenate([np.zeros((n, 1)), np.cumsum(seg_x, axis=1)], axis=1)
    y = np.concatenate([np.zeros((n, 1)), np.cumsum(seg_y, axis=1)], axis=1)

    def f(sg: np.ndarray, psi: np.ndarray) -> np.ndarray:
        return L * np.sin(lattice.course(sg, he, pp) - psi) / cg_to_rear_m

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
    slip = lattice.course(sig[None], he[:, None], pp[:, None]) - yaw
    return x, y, yaw, np.sin(slip) / cg_to_rear_m, np.maximum.accumulate(np.abs(slip), axis=1)


def _states_numpy(table: lattice.PathTable, path: np.ndarray, s: np.ndarray) -> tuple:
    nodes4, w4 = np.polynomial.legendre.leggauss(4)
    m = table.segments
    L, he, pp = table.length[path], table.heading_end[path], table.p[path]
    sigma = np.clip(s / L, 0.0, 1.0)
    past = np.maximum(s - L, 0.0)
    k = np.minimum((sigma * m).astype(np.int64), m - 1)
    sig0 = k / m
    h = sigma - sig0
    th_n = lattice.course(
        sig0[..., None] + 0.5 * h[..., None] * (nodes4 + 1.0), he[..., None], pp[..., None]
    )
    x = table.x[path, k] + (np.cos(th_n) * w4).sum(-1) * 0.5 * h * L
    y = table.y[path, k] + (np.sin(th_n) * w4).sum(-1) * 0.5 * h * L
    th = lattice.course(sigma, he, pp)
    kap = lattice.curvature(sigma, he, pp, L)
    u = h * m
    d0 = table.dyaw_ds[path, k] * (L / m)
    d1 = table.dyaw_ds[path, k + 1] * (L / m)
    u2, u3 = u * u, u * u * u
    yaw = (
        (2 * u3 - 3 * u2 + 1) * table.yaw[path, k]
        + (u3 - 2 * u2 + u) * d0
        + (-2 * u3 + 3 * u2) * table.yaw[path, k + 1]
        + (u3 - u2) * d1
    )
    if np.any(past > 0.0):
        x, y, yaw = lattice.continue_straight(x, y, th, yaw, past, table.cg_to_rear_m)
    return x, y, th, yaw, kap


def _some_paths() -> tuple[lattice.SpiralSolution, lattice.PathTable]:
    x, y, h = (a[::5] for a in _grid())
    sol = lattice.solve_spirals(x, y, h)
    keep = np.flatnonzero(sol.converged)
    sol = lattice.SpiralSolution(
        **{k: getattr(sol, k)[keep] for k in lattice.SpiralSolution.__dataclass_fields__}
    )
    return sol, lattice.build_path_table(sol, cg_to_rear_m=2.5)


def test_path_table_is_the_numpy_integration_to_the_bit() -> None:
    sol, table = _some_paths()
    for got, want in zip(
        (table.x, table.y, table.yaw, table.dyaw_ds, table.max_slip),
        _table_numpy(sol, 2.5, table.segments),
        strict=True,
    ):
        np.testing.assert_array_equal(got, want)
    small = lattice.build_path_table(sol, cg_to_rear_m=1.7, segments=9)
    np.testing.assert_array_equal(small.yaw, _table_numpy(sol, 1.7, 9)[2])


def test_lookups_are_the_numpy_expressions_to_the_bit() -> None:
    """Points on and between grid nodes, at 0, at the end node and past it."""
    sol, table = _some_paths()
    rng = np.random.default_rng(4)
    path = rng.integers(0, sol.length.size, size=(300, 7))
    frac = rng.uniform(0.0, 1.6, size=path.shape)
    frac[:, 0], frac[:, 1], frac[:, 2] = 0.0, 1.0, np.round(frac[:, 2] * 512) / 512
    s = frac * table.length[path]
    for got, want in zip(table.states(path, s), _states_numpy(table, path, s), strict=True):
        assert got.shape == want.shape
        np.testing.assert_array_equal(got, want)
    # No point past the end: no straight continuation, as in NumPy; forcing it, as a
    # caller splitting a batch with points past the end asks for.
    inside = s[:, :2]
    for got, want in zip(  # poses: the states without the curvature
        table.poses(path[:, :2], inside), _states_numpy(table, path[:, :2], inside), strict=False
    ):
        np.testing.assert_array_equal(got, want)
    x, y, th, yaw = table.poses(path[:, :2], inside, continue_past=True)
    want = lattice.continue_straight(
        *_states_numpy(table, path[:, :2], inside)[:4], 0.0 * inside, 2.5
    )
    np.testing.assert_array_equal(yaw, want[2])
    rows = path[:, 0]  # one path a row, as the pairs of taec.skills.compose
    s_rows = frac * table.length[rows][:, None]
    assert table.any_past_end(rows, s_rows) and not table.any_past_end(rows, s_rows[:, :2])
