"""Every method builds on a real scenario, learns a few steps and counts its iterations."""

from __future__ import annotations

import pytest
import torch

from taec.envs.scenarios import make_scenario
from taec.methods.agents import METHODS, make_agent, method_env
from taec.methods.skill_env import ActionRepeatWrapper, LatentSkillWrapper
from taec.params import Params, load_params
from taec.vae.model import SkillVAE, VaeConfig
from tests.helpers import REPO


def _params() -> Params:
    p = load_params(REPO / "params.yaml")
    m = p.methods.model_copy(
        update={
            "sac": p.methods.sac.model_copy(
                update={
                    "learning_starts": 10,
                    "batch_size": 8,
                    "buffer_size": 500,
                    "train_freq": 1,
                    "gradient_steps": 1,
                }
            ),
            "ppo": p.methods.ppo.model_copy(update={"n_steps": 16, "batch_size": 8, "n_epochs": 2}),
            "features_dim": 32,
        }
    )
    sc = p.scenarios.model_copy(update={"traffic_density": 0.0})
    tr = p.train.model_copy(update={"n_envs": 1})
    return p.model_copy(update={"methods": m, "scenarios": sc, "train": tr})


@pytest.fixture(scope="module")
def setting():  # type: ignore[no-untyped-def]
    p = _params()
    torch.manual_seed(0)
    vae = SkillVAE(VaeConfig.from_params(p, 10, 5)).eval()
    env = make_scenario("highway", p)
    yield p, vae, env
    env.close()


@pytest.mark.parametrize("method", METHODS)
def test_method_learns_and_counts_iterations(setting, method: str) -> None:  # type: ignore[no-untyped-def]
    p, vae, env = setting
    agent = make_agent(method, env, vae, p, seed=0, device="cpu")
    agent.model.learn(total_timesteps=32)
    if method == "ppo":
        # 2 rollouts of 16 steps x 2 epochs x 2 minibatches of 8.
        assert agent.iterations.count == 8
    else:
        # One gradient step per transition after the 10 random ones.
        assert agent.iterations.count == agent.model._n_updates == 22


def test_method_env_stacks(setting) -> None:  # type: ignore[no-untyped-def]
    p, vae, env = setting
    assert isinstance(method_env("taec", env, vae, p), LatentSkillWrapper)
    flat = method_env("flat_taec", env, vae, p)
    assert isinstance(flat, LatentSkillWrapper) and flat.execute_steps == 1
    rep = method_env("sac_constant", env, vae, p)
    assert isinstance(rep, ActionRepeatWrapper) and rep.repeat == 10
    assert method_env("sac", env, vae, p) is env
    with pytest.raises(ValueError, match="needs the skill VAE"):
        method_env("taec", env, None, p)
    with pytest.raises(ValueError, match="unknown method"):
        method_env("dqn", env, vae, p)


def test_learning_curve_rows_every_n_iterations(setting, tmp_path) -> None:  # type: ignore[no-untyped-def]
    from taec.methods.run import RunSpec, train_run

    p, vae, _ = setting
    vae.save(tmp_path / "model.pt")
    tr = p.train.model_copy(
        update={"eval_every": 10, "eval_episodes": 1, "checkpoint_every": 10**9}
    )
    p = p.model_copy(
        update={"train": tr, "recording": p.recording.model_copy(update={"enabled": False})}
    )
    vae = (tmp_path / "model.pt").read_bytes()
    spec = RunSpec("highway", "taec", 0, 20, str(tmp_path / "ckpt"), vae)
    curve = train_run(spec, p, progress=False).curve
    assert [r["iteration"] for r in curve] == [0, 10, 20]
    assert curve[0]["env_steps"] == 0
    assert all(b["env_steps"] > a["env_steps"] for a, b in zip(curve, curve[1:], strict=False))
    for r in curve:
        assert 0.0 <= r["success_rate"] <= 1.0 and 0.0 <= r["road_completion"] <= 1.0
        assert r["crash_rate"] + r["off_road_rate"] + r["timeout_rate"] + r["success_rate"] == 1.0
    walls = [r["wall_time_s"] for r in curve]
    assert walls[0] == 0.0 and all(b > a for a, b in zip(walls, walls[1:], strict=False))


def test_per_method_overrides_reach_the_learner(setting) -> None:  # type: ignore[no-untyped-def]
    p, vae, env = setting
    m = p.methods.model_copy(update={"overrides": {"sac_constant": {"gamma": 0.9, "tau": 0.01}}})
    q = p.model_copy(update={"methods": m})
    assert make_agent("sac_constant", env, vae, q, seed=0, device="cpu").model.gamma == 0.9
    model = make_agent("sac", env, vae, q, seed=0, device="cpu").model
    assert model.gamma == 0.99 and model.tau == 0.005  # type: ignore[attr-defined]


@pytest.mark.parametrize(
    ("method", "steps"),
    [("taec", 10), ("sac_constant", 10), ("flat_taec", 1), ("sac", 1), ("ppo", 1)],
)
def test_discount_per_decision_compounds_the_step_discount(
    setting, method: str, steps: int
) -> None:  # type: ignore[no-untyped-def]
    p, vae, env = setting
    gamma = make_agent(method, env, vae, p, seed=0, device="cpu").model.gamma
    assert gamma == pytest.approx(p.methods.sac.gamma_step**steps)


def test_entropy_coefficient_fixed_or_tuned(setting) -> None:  # type: ignore[no-untyped-def]
    p, vae, env = setting
    fixed = make_agent("sac", env, vae, p, seed=0, device="cpu").model
    assert fixed.ent_coef_optimizer is None  # type: ignore[attr-defined]
    assert float(fixed.ent_coef_tensor) == pytest.approx(0.2)  # type: ignore[attr-defined]
    sac = p.methods.sac.model_copy(update={"ent_coef": "auto", "target_entropy": -1.5})
    q = p.model_copy(update={"methods": p.methods.model_copy(update={"sac": sac})})
    tuned = make_agent("sac", env, vae, q, seed=0, device="cpu").model
    assert tuned.ent_coef_optimizer is not None and tuned.target_entropy == -1.5  # type: ignore[attr-defined]
    tuned.learn(total_timesteps=20)
    assert float(tuned.log_ent_coef.detach().exp()) != pytest.approx(0.2)  # type: ignore[attr-defined]
    fixed.learn(total_timesteps=20)
    assert float(fixed.ent_coef_tensor) == pytest.approx(0.2)  # type: ignore[attr-defined]


def test_update_ratio_and_parallel_envs(setting) -> None:  # type: ignore[no-untyped-def]
    p, vae, _ = setting
    sac = p.methods.sac.model_copy(
        update={"train_freq": 4, "gradient_steps": 3, "learning_starts": 0}
    )
    q = p.model_copy(update={"methods": p.methods.model_copy(update={"sac": sac})})
    envs = [make_scenario("highway", q) for _ in range(2)]
    agent = make_agent("sac", envs, vae, q, seed=0, device="cpu")
    assert agent.env.num_envs == 2
    agent.model.learn(total_timesteps=2 * 4 * 5)  # 5 rounds of 4 steps of both envs
    assert agent.model.num_timesteps == 40 and agent.model.replay_buffer.size() == 20  # type: ignore[union-attr]
    assert agent.iterations.count == 5 * 3  # 3 gradient steps per 8 decisions
    for e in envs:
        e.close()


def test_sac_methods_use_one_encoding_per_batch(setting) -> None:  # type: ignore[no-untyped-def]
    from taec.methods.sac_shared import SharedFeaturesSAC

    p, vae, env = setting
    model = make_agent("taec", env, vae, p, seed=0, device="cpu").model
    assert isinstance(model, SharedFeaturesSAC)
    assert model.actor.features_extractor is model.critic.features_extractor


def test_the_registry_is_the_one_method_list() -> None:
    from taec.methods.registry import REGISTRY, SKILL_METHODS, method_spec
    from taec.params import MethodParams
    from taec.report.figures import METHOD_LABELS

    assert list(REGISTRY) == MethodParams().names  # params' Literal list, same order
    assert set(METHOD_LABELS) == set(REGISTRY)
    assert SKILL_METHODS == ("taec", "flat_taec")
    assert len({s.colour for s in REGISTRY.values()}) == len(REGISTRY)
    with pytest.raises(ValueError, match="accepted: taec, flat_taec, sac, sac_constant, ppo"):
        method_spec("dqn")


@pytest.mark.parametrize(
    "method, steps, learner",
    [
        ("taec", 10, "SharedFeaturesSAC"),
        ("flat_taec", 1, "SharedFeaturesSAC"),
        ("sac", 1, "SharedFeaturesSAC"),
        ("sac_constant", 10, "SharedFeaturesSAC"),
        ("ppo", 1, "PPO"),
    ],
)
def test_each_entry_decides_steps_and_learner(
    setting, method: str, steps: int, learner: str
) -> None:  # type: ignore[no-untyped-def]
    from taec.methods.agents import steps_per_decision
    from taec.methods.registry import method_spec

    p, vae, _ = setting
    assert steps_per_decision(method, vae, p) == steps
    assert method_spec(method).learner.cls.__name__ == learner
    if method_spec(method).needs_vae:
        with pytest.raises(ValueError, match="needs the skill VAE"):
            method_env(method, make_scenario("highway", p), None, p)


def test_a_decoder_for_another_vehicle_is_refused(setting) -> None:  # type: ignore[no-untyped-def]
    import dataclasses

    p, vae, env = setting
    cfg = dataclasses.replace(
        vae.config, bicycle=dataclasses.replace(vae.config.bicycle, speed_max_mps=15.0)
    )
    other = SkillVAE(cfg).eval()
    for method in ("taec", "flat_taec"):
        with pytest.raises(ValueError, match=r"speed_max_mps 15.0 \(model\) vs 10.0 \(params\)"):
            method_env(method, env, other, p)
    with pytest.raises(ValueError, match=r"dvc repro vae@10-5"):
        make_agent("taec", env, other, p, seed=0, device="cpu")
    method_env("taec", env, vae, p)  # the matching decoder passes


@pytest.mark.parametrize("method", ["taec", "flat_taec", "sac", "sac_constant"])
def test_every_sac_method_takes_the_encoder_loss(setting, method: str) -> None:  # type: ignore[no-untyped-def]
    p, vae, env = setting
    sac = p.methods.sac.model_copy(update={"encoder_loss": "actor"})
    sb3 = p.model_copy(update={"methods": p.methods.model_copy(update={"sac": sac})})
    assert make_agent(method, env, vae, sb3, seed=0, device="cpu").model.encoder_loss == "actor"  # type: ignore[attr-defined]
    sac = p.methods.sac.model_copy(update={"encoder_loss": "critic"})
    q = p.model_copy(update={"methods": p.methods.model_copy(update={"sac": sac})})
    model = make_agent(method, env, vae, q, seed=0, device="cpu").model
    assert model.encoder_loss == "critic"  # type: ignore[attr-defined]
    held = {w for g in model.critic.optimizer.param_groups for w in g["params"]}  # type: ignore[attr-defined]
    assert set(model.actor.features_extractor.parameters()) <= held  # type: ignore[attr-defined]


def _changed(p: Params, section: str, **update: object) -> Params:
    return p.model_copy(update={section: getattr(p, section).model_copy(update=update)})


def _fingerprints(p: Params) -> dict[str, str]:
    from taec.methods.run import RunSpec, run_fingerprint

    spec = {m: RunSpec("highway", m, 0, 10, "/unused", vae=b"vae") for m in METHODS}
    return {m: run_fingerprint(s, p) for m, s in spec.items()}


def test_a_run_fingerprint_follows_only_the_params_its_method_reads() -> None:
    """The box moves the skill methods' runs alone, SAC-constant's hold moves it alone, a
    method's own override moves that method alone, and a shared param moves them all."""
    p = _params()
    base = _fingerprints(p)
    box = _fingerprints(_changed(p, "methods", latent_box=p.methods.latent_box * 2))
    assert {m for m in METHODS if box[m] != base[m]} == {"taec", "flat_taec"}
    hold = _fingerprints(_changed(p, "vae", main_horizon=p.vae.main_horizon + 10))
    assert {m for m in METHODS if hold[m] != base[m]} == {"sac_constant"}
    ov = {**p.methods.overrides, "sac": {"lr": 1e-4}}
    own = _fingerprints(_changed(p, "methods", overrides=ov))
    assert {m for m in METHODS if own[m] != base[m]} == {"sac"}
    shared = _fingerprints(_changed(p, "methods", features_dim=p.methods.features_dim + 1))
    assert all(shared[m] != base[m] for m in METHODS)
    ppo = _fingerprints(_changed(p, "methods", ppo=p.methods.ppo.model_copy(update={"lr": 1.0})))
    assert {m for m in METHODS if ppo[m] != base[m]} == {"ppo"}
