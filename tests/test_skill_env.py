"""Skill execution: decoded controls run exactly; rewards sum; skills stop at episode end."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import torch
from gymnasium import spaces

from taec.envs.scenarios import make_scenario
from taec.kinematics import Bicycle
from taec.methods.skill_env import ActionRepeatWrapper, LatentSkillWrapper
from taec.params import Params, load_params
from taec.vae.model import SkillVAE, VaeConfig
from taec.vae.replay import replay_in_highway_env
from tests.helpers import REPO


def _params(duration_s: float = 30.0) -> Params:
    p = load_params(REPO / "params.yaml")
    hw = p.scenarios.highway.model_copy(update={"duration_s": duration_s})
    sc = p.scenarios.model_copy(update={"traffic_density": 0.0, "highway": hw})
    veh = p.vehicle.model_copy(update={"speed_max_mps": 15.0})  # the limits these tests drive
    return p.model_copy(update={"scenarios": sc, "vehicle": veh})


def _vae(p: Params) -> SkillVAE:
    # Always the seeded untrained decoder: a trained one in data/ (present or not on a
    # machine) may steer the ego off the road within 3 skills, ending them early.
    torch.manual_seed(0)
    return SkillVAE(VaeConfig.from_params(p, 10, 5)).eval()


class _Recorder:
    """Wraps ScenarioEnv.step to record the ego's world state and rewards per step."""

    def __init__(self, env) -> None:  # type: ignore[no-untyped-def]
        self.env, self.states, self.rewards = env, [], []
        self._step = env.step
        env.step = self.step

    def step(self, action):  # type: ignore[no-untyped-def]
        out = self._step(action)
        ego = self.env.ego
        self.states.append([*ego.position, ego.heading, ego.speed])
        self.rewards.append(out[1])
        return out


@pytest.fixture(scope="module")
def env():  # type: ignore[no-untyped-def]
    e = make_scenario("highway", _params())
    yield e
    e.close()


def test_ego_follows_the_decoded_trajectory(env) -> None:  # type: ignore[no-untyped-def]
    p = _params()
    w = LatentSkillWrapper(env, _vae(p), latent_box=2.0)
    rec = _Recorder(env)
    w.reset(seed=0)
    rng = np.random.default_rng(0)
    for _ in range(3):
        rec.states.clear()
        _, _, term, trunc, info = w.step(rng.uniform(-0.5, 0.5, 5).astype(np.float32))
        plan = info["skill_plan_world"]
        got = np.array(rec.states)
        assert info["skill_steps"] == 10 == len(got)
        np.testing.assert_allclose(got[:, :2], plan[1:, :2], atol=2e-3)
        np.testing.assert_allclose(got[:, 2], plan[1:, 2], atol=2e-4)
        np.testing.assert_allclose(got[:, 3], plan[1:, 3], atol=2e-4)
        assert not (term or trunc)


def test_rewards_are_summed_over_the_skill(env) -> None:  # type: ignore[no-untyped-def]
    w = LatentSkillWrapper(env, _vae(_params()), latent_box=2.0)
    rec = _Recorder(env)
    w.reset(seed=1)
    rec.rewards.clear()
    _, r, *_, info = w.step(np.zeros(5, dtype=np.float32))
    assert r == pytest.approx(sum(rec.rewards))
    assert sum(info["skill_reward_terms"].values()) == pytest.approx(r)


def test_skill_stops_when_the_episode_ends_inside_it() -> None:
    p = _params(duration_s=0.5)  # 5 steps: the first skill of 10 steps times out at 5
    e = make_scenario("highway", p)
    w = LatentSkillWrapper(e, _vae(p), latent_box=2.0)
    w.reset(seed=0)
    _, _, term, trunc, info = w.step(np.zeros(5, dtype=np.float32))
    assert trunc and not term and info["termination"] == "timeout"
    assert info["skill_steps"] == 5
    e.close()


def _ends(ending: str) -> Params:
    """Params under which a held action ends a highway episode by ``ending`` within 2 s."""
    p = _params(duration_s=0.5 if ending == "timeout" else 30.0)
    if ending == "success":  # 15 m ahead: reached in the second skill at 10 m/s
        hw = p.scenarios.highway.model_copy(update={"route_length_m": 15.0})
        p = p.model_copy(update={"scenarios": p.scenarios.model_copy(update={"highway": hw})})
    return p


@pytest.mark.parametrize(
    ("ending", "action"),
    [("timeout", [0.0, 0.0]), ("off_road", [0.0, 1.0]), ("success", [0.0, 0.0])],
)
def test_a_skill_that_ends_the_episode_returns_its_terminal_value(
    ending: str, action: list[float]
) -> None:
    # issue 20, planted bug 1: the terminal step's reward (the termination value alone,
    # terminal_replaces_step) must be in the skill's summed reward
    p = _ends(ending)
    e = make_scenario("highway", p)
    w, rec = ActionRepeatWrapper(e, 10), _Recorder(e)
    w.reset(seed=0)
    for _ in range(20):
        rec.rewards.clear()
        _, r, term, trunc, info = w.step(np.array(action, dtype=np.float32))
        assert r == pytest.approx(sum(rec.rewards)) and info["skill_steps"] == len(rec.rewards)
        if term or trunc:
            break
    e.close()
    assert info["termination"] == ending
    assert rec.rewards[-1] == getattr(p.reward, ending)
    assert info["skill_reward_terms"]["termination"] == getattr(p.reward, ending)


def test_driving_straight_earns_c1_v_dt_per_step(env) -> None:  # type: ignore[no-untyped-def]
    # issue 20, planted bug 2: the driving term is c1 * (progress this step), which on an
    # empty straight road at constant speed is c1 * v * dt (geometry, not the reward code)
    p = _params()
    env.reset(seed=0)
    v, dt = float(env.ego.speed), p.vehicle.dt_s
    assert v == pytest.approx(p.scenarios.highway.ego_speed_mps)
    for _ in range(30):
        *_, info = env.step(np.zeros(2, dtype=np.float32))
        assert env.ego.speed == pytest.approx(v)
        assert info["reward_terms"]["driving"] == pytest.approx(p.reward.driving * v * dt, rel=1e-3)


def test_flat_taec_runs_one_control_and_repeat_holds_t(env) -> None:  # type: ignore[no-untyped-def]
    flat = LatentSkillWrapper(env, _vae(_params()), latent_box=2.0, execute_steps=1)
    flat.reset(seed=0)
    assert flat.step(np.zeros(5, dtype=np.float32))[-1]["skill_steps"] == 1
    rep = ActionRepeatWrapper(env, 10)
    rec = _Recorder(env)
    rep.reset(seed=0)
    rec.states.clear()
    _, _, _, _, info = rep.step(np.array([0.2, 0.01], dtype=np.float32))
    assert info["skill_steps"] == 10 == len(rec.states)
    assert env.ego.action["steering"] == pytest.approx(0.01 * np.pi / 4)


def test_latent_action_space(env) -> None:  # type: ignore[no-untyped-def]
    # SAC's action box [-1, 1]^5 is the latent box scaled down: action a decodes as
    # z = latent_box * a, and actions beyond the box as its edge
    vae = _vae(_params())
    w = LatentSkillWrapper(env, vae, latent_box=2.0)
    assert w.action_space.shape == (5,)
    np.testing.assert_array_equal(w.action_space.low, -np.ones(5, dtype=np.float32))
    np.testing.assert_array_equal(w.action_space.high, np.ones(5, dtype=np.float32))
    env.reset(seed=0)
    a = np.array([0.5, -0.25, 1.0, 0.0, -1.0])
    v0 = torch.tensor([float(env.ego.speed)])
    want, _ = vae.decode(torch.tensor(2.0 * a, dtype=torch.float32)[None], v0)
    np.testing.assert_allclose(w.decode(a)[0], want[0].numpy(), atol=1e-6)
    beyond = np.array([0.5, -0.25, 3.0, 0.0, -7.0])
    np.testing.assert_allclose(w.decode(beyond)[0], w.decode(a)[0], atol=1e-6)
    assert not np.allclose(w.decode(a)[0], w.decode(np.zeros(5))[0])


def test_evaluation_rates_on_known_policies(env) -> None:  # type: ignore[no-untyped-def]
    from taec.envs.scripted import brake_action, pure_pursuit_action
    from taec.methods.evaluate import EVAL_SEED_OFFSET, eval_seeds, evaluate

    seeds = eval_seeds(2)
    assert seeds == [EVAL_SEED_OFFSET, EVAL_SEED_OFFSET + 1]
    good = evaluate(env, lambda obs: pure_pursuit_action(env, 11.0), seeds)
    assert good["success_rate"] == 1.0 and good["road_completion"] == 1.0
    assert good["crash_rate"] == good["off_road_rate"] == good["timeout_rate"] == 0.0
    assert good["mean_decisions"] == good["mean_env_steps"]  # raw controls: 1 step each
    assert "initial_value" not in good
    stop = evaluate(env, lambda obs: brake_action(), seeds[:1], gamma=0.5, value=lambda obs: 3.0)
    assert stop["timeout_rate"] == 1.0 and stop["success_rate"] == 0.0
    assert stop["mean_env_steps"] == stop["mean_decisions"] == env.max_steps
    assert stop["saturation"] == 1.0 and good["saturation"] < 1.0  # full brake: a = -1
    assert stop["initial_value"] == 3.0
    # gamma 0.5 over a timeout: the first rewards dominate, unlike the plain return
    assert stop["discounted_return"] != pytest.approx(stop["mean_return"])
    assert abs(stop["discounted_return"]) <= 2 * max(abs(stop["mean_return"]), 1.0)


def _saturated_decoder(p: Params, accel_bias: float, steer_bias: float) -> SkillVAE:
    """A decoder whose every control sits at a limit: head weights 0, biases at +-30
    (sigmoid / tanh saturate: full acceleration or braking, full lock)."""
    torch.manual_seed(0)
    model = SkillVAE(VaeConfig.from_params(p, 10, 5)).eval()
    with torch.no_grad():
        model.head.weight.zero_()
        model.head.bias.copy_(torch.tensor([accel_bias, steer_bias]))
    return model


@pytest.mark.parametrize(
    ("accel_bias", "steer_bias", "v0", "what"),
    [
        (-30.0, 30.0, 4.0, "full braking to a stop at full left lock"),
        (30.0, -30.0, 13.0, "full acceleration into the top speed at full right lock"),
        (30.0, 30.0, 0.0, "full acceleration from rest at full left lock"),
    ],
)
def test_skills_at_the_limits_replay_exactly_in_stock_highway_env(
    accel_bias: float, steer_bias: float, v0: float, what: str
) -> None:
    p = _params()
    veh = p.vehicle
    u, states = _saturated_decoder(p, accel_bias, steer_bias).decode(
        torch.zeros(1, 5), torch.tensor([v0])
    )
    u, states = u[0].double().numpy(), states[0].double().numpy()
    # the limits are reached: full lock throughout, and the speed range's ends
    np.testing.assert_allclose(np.abs(u[:, 1]), veh.steer_max_rad, rtol=1e-6)
    if accel_bias < 0:
        assert states[-1, 3] == pytest.approx(veh.speed_min_mps, abs=1e-6)  # stopped
        assert u[0, 0] == pytest.approx(-veh.accel_max_mps2, rel=1e-6)
    else:
        assert u[0, 0] == pytest.approx(min(veh.accel_max_mps2, (veh.speed_max_mps - v0) / 0.1))
        if v0 > 10:
            assert states[-1, 3] == pytest.approx(veh.speed_max_mps, abs=1e-5)  # top speed
    got = replay_in_highway_env(u, v0, Bicycle.from_params(veh))
    np.testing.assert_allclose(got[:, :2], states[:, :2], atol=1e-4, err_msg=what)
    np.testing.assert_allclose(got[:, 2], states[:, 2], atol=1e-5, err_msg=what)
    np.testing.assert_allclose(got[:, 3], states[:, 3], atol=1e-5, err_msg=what)


# Cases written for the survivors of `make mutate` (docs/measured/mutation/).


class _ActionLog(gym.Wrapper):
    """Below a skill wrapper: logs each action the env is given, and the decoded plan
    pending (:data:`~taec.recording.episode.PLAN_ATTR`, as for the recorder) at that step."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self.actions: list[np.ndarray] = []
        self.plans: list[object] = []
        self.pending_plan: object = None

    def step(self, action):  # type: ignore[no-untyped-def]
        self.actions.append(action)
        self.plans.append(self.pending_plan)
        return self.env.step(action)


def test_the_env_gets_controls_of_its_own_space_and_the_recorder_the_plan(env) -> None:  # type: ignore[no-untyped-def]
    p = _params()
    vae = _vae(p)
    log = _ActionLog(env)
    w = LatentSkillWrapper(gym.Wrapper(log), vae, latent_box=2.0)  # the plan goes two down
    assert w.last_plan is None  # nothing decided yet
    assert not any(q.requires_grad for q in vae.parameters())  # the decoder is frozen
    w.reset(seed=0)
    _, _, _, _, info = w.step(np.full(5, 0.3))  # a float64 action, as numpy callers pass
    assert len(log.actions) == 10
    assert all(env.action_space.contains(a) for a in log.actions)  # float32, in [-1, 1]
    assert log.plans[0] is w.last_plan is info["skill_plan_world"]
    bike = Bicycle.from_params(p.vehicle)
    scale = np.array([bike.accel_max_mps2, bike.steer_max_rad])
    controls = info["skill_controls"]
    assert controls.dtype == np.float64 and controls.shape == (10, 2)
    np.testing.assert_allclose(controls, np.array(log.actions) * scale, rtol=1e-6)
    assert w.decode(np.full(5, 0.3))[1].dtype == np.float64
    log.actions.clear()
    rep = ActionRepeatWrapper(log, 1)  # one step per decision is allowed
    rep.reset(seed=0)
    rep.step(np.array([0.2, -0.1]))  # float64
    assert len(log.actions) == 1 and env.action_space.contains(log.actions[0])


def test_decoding_clamps_the_ego_speed_to_the_decoders_range(env) -> None:  # type: ignore[no-untyped-def]
    vae = _vae(_params())
    w = LatentSkillWrapper(env, vae, latent_box=2.0)
    env.reset(seed=0)
    a = np.full(5, 0.4)
    z = torch.tensor(2.0 * a, dtype=torch.float32)[None]
    top = vae.config.bicycle.speed_max_mps
    for speed, v0 in [(-2.0, 0.0), (0.0, 0.0), (top + 5.0, top)]:
        env.ego.speed = speed
        want, _ = vae.decode(z, torch.tensor([v0]))
        np.testing.assert_allclose(w.decode(a)[0], want[0].numpy(), atol=1e-6)
    env.reset(seed=0)


def test_wrapper_arguments_are_checked_with_their_accepted_values(env) -> None:  # type: ignore[no-untyped-def]
    vae = _vae(_params())
    for bad in (0, 11):
        with pytest.raises(ValueError, match=r"^execute_steps must be in \[1, 10\]$"):
            LatentSkillWrapper(env, vae, latent_box=2.0, execute_steps=bad)
    with pytest.raises(ValueError, match=r"^repeat must be >= 1$"):
        ActionRepeatWrapper(env, 0)


def test_a_vae_for_another_vehicle_is_refused_with_every_difference() -> None:
    from taec.methods.skill_env import check_skill_env

    p = _params()
    vae = _vae(p)  # trained (here: built) for params.yaml's vehicle
    check_skill_env(vae, p)  # the same vehicle: accepted
    other = p.vehicle.model_copy(update={"speed_max_mps": 10.0, "accel_max_mps2": 4.0})
    with pytest.raises(ValueError) as err:
        check_skill_env(vae, p.model_copy(update={"vehicle": other}))
    have = vae.config.bicycle
    assert str(err.value) == (
        "the skill VAE T10_z5 was trained for another vehicle: "
        f"speed_max_mps {have.speed_max_mps} (model) vs 10.0 (params); "
        f"accel_max_mps2 {have.accel_max_mps2} (model) vs 4.0 (params)"
        " (rebuild it: dvc repro vae@10-5)"
    )


class _Counter(gym.Env):
    """An env without reward terms: step k returns reward k / 2."""

    observation_space = spaces.Box(-np.inf, np.inf, shape=(1,), dtype=np.float32)
    action_space = spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)

    def reset(self, *, seed=None, options=None):  # type: ignore[no-untyped-def]
        super().reset(seed=seed)
        self.n = 0
        return np.zeros(1, dtype=np.float32), {}

    def step(self, action):  # type: ignore[no-untyped-def]
        self.n += 1
        return np.array([self.n], dtype=np.float32), 0.5 * self.n, False, False, {}


def test_a_skill_over_an_env_without_reward_terms_sums_its_rewards() -> None:
    w = ActionRepeatWrapper(_Counter(), 3)
    w.reset(seed=0)
    _, r, term, trunc, info = w.step(np.zeros(2, dtype=np.float32))
    assert r == 0.5 + 1.0 + 1.5 and not (term or trunc)
    assert info["skill_steps"] == 3 and info["skill_reward_terms"] == {}


def test_skill_to_world_rotates_and_translates_by_hand() -> None:
    from taec.methods.skill_env import skill_to_world

    # ego at (10, 5) heading +y: the skill's +x is the world's +y, its +y the world's -x
    states = np.array([[0.0, 0.0, 0.0, 7.0], [2.0, 1.0, 0.25, 8.0]], dtype=np.float32)
    out = skill_to_world(states, 10.0, 5.0, np.pi / 2)
    assert out.dtype == np.float64
    np.testing.assert_allclose(
        out, [[10.0, 5.0, np.pi / 2, 7.0], [9.0, 7.0, np.pi / 2 + 0.25, 8.0]], atol=1e-7
    )
    np.testing.assert_array_equal(states[1], np.float32([2.0, 1.0, 0.25, 8.0]))  # untouched
