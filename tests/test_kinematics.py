"""The bicycle model against highway-env's own Vehicle, stepped in a real env."""

from __future__ import annotations

import gymnasium as gym
import highway_env  # noqa: F401  (registers the envs)
import numpy as np
import pytest
import torch

from taec.kinematics import Bicycle, feasible_accel_bounds, rollout_np, rollout_torch

V_MAX = 15.0


def _drive_highway_env(
    seed: int, steps: int = 100, brake: bool = False
) -> tuple[np.ndarray, np.ndarray]:
    """Random ContinuousAction controls in highway-v0 with no traffic (``brake``: full
    braking, straight on, instead).

    Returns the ego states ``(steps + 1, 4)`` and the physical controls ``(steps, 2)``.
    """
    env = gym.make(
        "highway-v0",
        config={
            "action": {"type": "ContinuousAction", "speed_range": [0.0, V_MAX]},
            "vehicles_count": 0,
            "simulation_frequency": 10,
            "policy_frequency": 10,
            "duration": 1000,
        },
    )
    env.reset(seed=seed)
    ego = env.unwrapped.vehicle
    rng = np.random.default_rng(seed)
    states = [[*ego.position, ego.heading, ego.speed]]
    controls = []
    for _ in range(steps):
        act = rng.uniform(-1.0, 1.0, size=2)
        act[1] *= 0.3  # keep the car roughly on the road
        if brake:
            act = np.array([-1.0, 0.0])
        env.step(act)
        controls.append([act[0] * 5.0, act[1] * np.pi / 4])
        states.append([*ego.position, ego.heading, ego.speed])
    env.close()
    return np.array(states), np.array(controls)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_numpy_and_torch_match_highway_env(seed: int) -> None:
    ref, u = _drive_highway_env(seed)
    model = Bicycle(speed_max_mps=V_MAX)
    # The ego spawns above V_MAX here, so highway-env's speed clip is exercised too.
    assert ref[0, 3] > V_MAX
    ours = rollout_np(ref[None, 0], u[None], model)[0]
    assert np.max(np.abs(ours[:, :2] - ref[:, :2])) < 1e-5
    assert np.max(np.abs(ours[:, 2] - ref[:, 2])) < 1e-6
    assert np.max(np.abs(ours[:, 3] - ref[:, 3])) < 1e-6
    t = rollout_torch(
        torch.tensor(ref[None, 0], dtype=torch.float64),
        torch.tensor(u[None], dtype=torch.float64),
        model,
    )[0].numpy()
    assert np.max(np.abs(t[:, :2] - ref[:, :2])) < 1e-5
    assert np.max(np.abs(t[:, 2] - ref[:, 2])) < 1e-6


def test_braking_to_a_stop_matches_highway_env() -> None:
    # issue 20, planted bug 5: the lower speed clip. Full braking from the spawn speed
    # for 8 s: the stock vehicle stops within 5 s and then stays within one step's
    # braking of zero (highway-env clips by limiting the acceleration, as we do).
    ref, u = _drive_highway_env(0, steps=80, brake=True)
    assert ref[0, 3] > 20.0 and ref[-1, 3] > -0.51 and np.min(ref[:, 3]) > -0.51
    ours = rollout_np(ref[None, 0], u[None], Bicycle(speed_max_mps=V_MAX))[0]
    np.testing.assert_allclose(ours[:, 3], ref[:, 3], atol=1e-9)
    np.testing.assert_allclose(ours[:, :2], ref[:, :2], atol=1e-6)


def test_known_motion_straight_and_circle() -> None:
    model = Bicycle()
    # Straight at constant speed: x = v t.
    s = rollout_np(np.array([[0.0, 0.0, 0.0, 10.0]]), np.zeros((1, 10, 2)), model)[0]
    np.testing.assert_allclose(s[:, 0], 10.0 * np.arange(11) * 0.1)
    # Constant steering: heading rate v sin(beta) / l_r.
    d = 0.2
    s = rollout_np(np.array([[0.0, 0.0, 0.0, 5.0]]), np.tile([0.0, d], (1, 20, 1)), model)[0]
    beta = np.arctan(0.5 * np.tan(d))
    np.testing.assert_allclose(np.diff(s[:, 2]), 5.0 * np.sin(beta) / 2.5 * 0.1)


def test_feasible_accel_bounds_keep_speed_in_range() -> None:
    model = Bicycle()
    v = torch.linspace(0.0, V_MAX, 31)
    lo, hi = feasible_accel_bounds(v, model)
    assert torch.all(lo <= hi)
    for a in (lo, hi):
        v1 = v + a * model.dt_s
        assert torch.all(v1 >= -1e-6) and torch.all(v1 <= V_MAX + 1e-6)
    assert torch.all(hi <= model.accel_max_mps2) and torch.all(lo >= -model.accel_max_mps2)


# Cases written for the survivors of `make mutate` (docs/measured/mutation/).


def _stock_speeds(v0: float, accel: float, steps: int) -> list[float]:
    """highway-env's own Vehicle on a straight road, ``accel`` [m/s^2] held from ``v0``,
    with the speed range [0, V_MAX]: its speeds after each 0.1 s step."""
    from highway_env.road.road import Road, RoadNetwork
    from highway_env.vehicle.kinematics import Vehicle

    road = Road(RoadNetwork.straight_road_network(1), np_random=np.random.default_rng(0))
    veh = Vehicle(road, [0.0, 0.0], 0.0, v0)
    veh.MIN_SPEED, veh.MAX_SPEED = 0.0, V_MAX
    out = []
    for _ in range(steps):
        veh.act({"acceleration": accel, "steering": 0.0})
        veh.step(0.1)
        out.append(float(veh.speed))
    return out


@pytest.mark.parametrize(("v0", "accel"), [(V_MAX, 5.0), (0.0, -5.0)])
def test_speed_exactly_at_a_limit_moves_as_in_highway_env(v0: float, accel: float) -> None:
    # at exactly the top speed (or zero) the clip does not act yet: highway-env goes on
    # to 15.5 (or -0.5) m/s, then pulls back by (limit - v) per second
    stock = _stock_speeds(v0, accel, 3)
    assert stock[0] == pytest.approx(v0 + 0.1 * accel)
    model = Bicycle(speed_max_mps=V_MAX)
    u = np.tile([accel, 0.0], (1, 3, 1))
    s0 = np.array([[0.0, 0.0, 0.0, v0]])
    np.testing.assert_allclose(rollout_np(s0, u, model)[0, 1:, 3], stock, atol=1e-12)
    t = rollout_torch(torch.tensor(s0), torch.tensor(u), model)[0, 1:, 3].numpy()
    np.testing.assert_allclose(t, stock, atol=1e-12)


def test_controls_beyond_the_limits_act_as_the_limits_on_both_sides() -> None:
    model = Bicycle()
    a_max, d_max = model.accel_max_mps2, model.steer_max_rad
    # a batch of two (not of T = 3): full throttle and left lock, full braking and right
    # lock, asked for beyond the limits
    s0 = np.array([[0.0, 0.0, 0.0, 7.0], [5.0, 1.0, 0.3, 9.0]])
    beyond = np.array([[[9.0, 2.0]] * 3, [[-9.0, -2.0]] * 3])
    at = np.array([[[a_max, d_max]] * 3, [[-a_max, -d_max]] * 3])
    want = rollout_np(s0, at, model)
    assert want.shape == (2, 4, 4)
    np.testing.assert_allclose(rollout_np(s0, beyond, model), want, atol=1e-12)
    t = rollout_torch(torch.tensor(s0), torch.tensor(beyond), model).numpy()
    np.testing.assert_allclose(t, want, atol=1e-12)
    # float32 inputs are integrated in float64: the same states as float64 inputs
    np.testing.assert_allclose(
        rollout_np(s0.astype(np.float32), at.astype(np.float32), model),
        rollout_np(s0.astype(np.float32).astype(float), at.astype(np.float32).astype(float), model),
        rtol=0,
        atol=1e-12,
    )


def test_bicycle_from_params_takes_every_field() -> None:
    from taec.params import VehicleParams

    v = VehicleParams(
        length_m=4.0,
        cg_to_rear_m=1.5,
        speed_min_mps=1.0,
        speed_max_mps=12.0,
        accel_max_mps2=3.0,
        steer_max_rad=0.5,
        dt_s=0.05,
    )
    assert Bicycle.from_params(v) == Bicycle(4.0, 1.5, 1.0, 12.0, 3.0, 0.5, 0.05)
