"""Learning speed on this machine: encoder comparison, then every method end to end.

Part 1 — gradient steps/s of SAC alone on a filled replay buffer of 5 x 64 x 64 BEVs at
batch 128 (no simulation), SB3's default against ours, measured in the same run:

* SB3 SAC, ``MultiInputPolicy`` default (NatureCNN, separate actor/critic encoders);
* SB3 SAC, NatureCNN with ``share_features_extractor=True``;
* SB3 SAC with our lean ``BevSpeedExtractor``, shared;
* ``SharedFeaturesSAC`` with the lean encoder (what the methods use).

Part 2 — each method learning on a real scenario: iterations/s, env steps/s, and the
share of wall time in the simulator (``ScenarioEnv.step``: highway-env, BEV, reward),
in learning (``model.train``) and in the rest (SB3 bookkeeping, the skill decoder,
the replay buffer).

Part 3 — a real run (:func:`taec.methods.run.train_run`, recordings as in the params) of
each method for ``--project-iterations`` iterations, projected to a 10k-iteration run
under the params' own evaluation schedule (``train.eval_every``, ``eval_episodes``) and
update ratio, with the share of simulation, learning, evaluation (its simulation
included), recording and other (SB3, the skill decoder, the replay buffer). It runs
without random warm-up (``learning_starts`` 0, as the campaign does), so training time
scales with the iterations; evaluation is timed per simulator step and projected at
full-length episodes, an upper bound (a young policy's episodes end early).

Usage: ``PYTHONPATH=. python benchmarks/train.py [--scenario highway] [--iterations 300]
[--params params.yaml] [--parts 1 2 3]``
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import torch
from stable_baselines3 import SAC
from stable_baselines3.common.logger import configure

from taec.envs.scenarios import make_scenario
from taec.layout import DataLayout
from taec.methods.agents import METHODS, SKILL_METHODS, make_agent, policy_kwargs_for
from taec.methods.sac_shared import SharedFeaturesSAC
from taec.params import Params, load_params
from taec.vae.model import SkillVAE


def _timed(fn: Callable[..., Any], acc: dict[str, float], key: str) -> Callable[..., Any]:
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        t0 = time.perf_counter()
        try:
            return fn(*args, **kwargs)
        finally:
            acc[key] += time.perf_counter() - t0

    return wrapper


def encoder_speed(params: Params, scenario: str, steps: int) -> None:
    """Part 1: SAC gradient steps/s, SB3 defaults against the lean shared encoder."""
    env = make_scenario(scenario, params)  # only its spaces are used
    lean = policy_kwargs_for(params)
    variants: list[tuple[str, type[SAC], dict[str, Any]]] = [
        ("SB3 SAC default (NatureCNN, not shared)", SAC, {}),
        ("SB3 SAC, NatureCNN shared", SAC, {"share_features_extractor": True}),
        ("SB3 SAC, lean encoder shared", SAC, {**lean, "share_features_extractor": True}),
        (
            "SharedFeaturesSAC, lean (ours)",
            SharedFeaturesSAC,
            {**lean, "share_features_extractor": True},
        ),
    ]
    rng = np.random.default_rng(0)
    obs_space = env.observation_space
    shape = obs_space["bev"].shape  # type: ignore[index]
    rates = []
    for name, cls, kwargs in variants:
        model = cls(
            "MultiInputPolicy",
            env,
            batch_size=128,
            buffer_size=2000,
            policy_kwargs=kwargs,
            seed=0,
            device="cpu",
        )
        model.set_logger(configure(None, []))
        buf = model.replay_buffer
        assert buf is not None
        for _ in range(1000):  # sparse BEVs, like the real ones
            o = {
                "bev": (rng.random((1, *shape)) < 0.1).astype(np.uint8) * 255,
                "speed": rng.random((1, 1)).astype(np.float32) * 15,
            }
            buf.add(o, o, rng.uniform(-1, 1, (1, 2)), rng.normal(size=1), np.zeros(1), [{}])
        model.train(gradient_steps=5, batch_size=128)  # warm-up
        t0 = time.perf_counter()
        model.train(gradient_steps=steps, batch_size=128)
        rate = steps / (time.perf_counter() - t0)
        rates.append(rate)
        print(f"  {name:<42} {rate:6.1f} gradient steps/s")
    print(
        f"  ours / SB3 default: {rates[3] / rates[0]:.2f} x;  ours / SB3 shared NatureCNN: "
        f"{rates[3] / rates[1]:.2f} x"
    )
    env.close()


def method_speed(params: Params, scenario: str, method: str, iterations: int, data: Path) -> None:
    """Part 2: one method learning for ``iterations`` gradient steps on ``scenario``; the
    skill methods decode with ``data``'s main VAE."""
    env = make_scenario(scenario, params)
    main = DataLayout(data).vae_model(params.vae.main_horizon, params.vae.main_latent_dim)
    vae = SkillVAE.load(main) if method in SKILL_METHODS else None
    acc = {"sim": 0.0, "learn": 0.0}
    env.step = _timed(env.step, acc, "sim")  # type: ignore[method-assign]
    agent = make_agent(method, env, vae, params, seed=0, device="cpu")
    agent.model.train = _timed(agent.model.train, acc, "learn")  # type: ignore[method-assign]
    steps = [0]
    inner_step = env.step

    def counting_step(action: Any) -> Any:
        steps[0] += 1
        return inner_step(action)

    env.step = counting_step  # type: ignore[method-assign]
    # Warm-up (random transitions for SAC, one rollout for PPO) is not measured.
    warm = params.methods.sac.learning_starts if method != "ppo" else 0
    if warm:
        agent.model.learn(total_timesteps=warm)
    acc.update(sim=0.0, learn=0.0)
    steps[0] = 0
    start = agent.iterations.count
    t0 = time.perf_counter()
    if method == "ppo":
        while agent.iterations.count - start < iterations:
            agent.model.learn(total_timesteps=params.methods.ppo.n_steps, reset_num_timesteps=False)
    else:
        agent.model.learn(total_timesteps=iterations, reset_num_timesteps=False)
    wall = time.perf_counter() - t0
    its = agent.iterations.count - start
    other = wall - acc["sim"] - acc["learn"]
    print(
        f"  {method:<13} {its / wall:7.1f} it/s {steps[0] / wall:8.1f} env steps/s   "
        f"sim {acc['sim'] / wall:4.0%}  learn {acc['learn'] / wall:4.0%}  other {other / wall:4.0%}"
        f"   ({its} it, {steps[0]} steps, {wall:.0f} s)"
    )
    env.close()


class ExclusiveTimer:
    """Wall time per category, each call's own time only (nested calls are subtracted).

    Inside a call of category ``absorb`` (evaluation), a category ``c`` is booked as
    ``"{absorb}:{c}"`` (``eval:sim``, ``eval:record``), so that the evaluation's
    simulation and recording stay apart from training's. ``calls`` counts the calls of
    each booked category and function name (``"eval:sim.step"``).
    """

    def __init__(self, absorb: str = "eval") -> None:
        self.acc: dict[str, float] = {}
        self.calls: dict[str, int] = {}
        self.absorb = absorb
        self._stack: list[list[Any]] = []  # [category, children's time]

    def wrap(self, fn: Callable[..., Any], category: str) -> Callable[..., Any]:
        """``fn``, timed under ``category``."""

        def wrapper(*args: Any, **kwargs: Any) -> Any:
            absorbed = category != self.absorb and any(
                f[0].split(":")[0] == self.absorb for f in self._stack
            )
            booked = f"{self.absorb}:{category}" if absorbed else category
            key = f"{booked}.{fn.__name__}"
            self.calls[key] = self.calls.get(key, 0) + 1
            frame: list[Any] = [booked, 0.0]
            self._stack.append(frame)
            t0 = time.perf_counter()
            try:
                return fn(*args, **kwargs)
            finally:
                dt = time.perf_counter() - t0
                self._stack.pop()
                if self._stack:
                    self._stack[-1][1] += dt
                self.acc[booked] = self.acc.get(booked, 0.0) + dt - frame[1]

        return wrapper


def projected_run(params: Params, scenario: str, method: str, iterations: int, data: Path) -> None:
    """Part 3: a real ``train_run`` of ``iterations``, projected to 10k (module docstring).

    The skill methods decode with ``data``'s main VAE (``vae/T{main_horizon}_z{main_latent_dim}``).
    """
    import tempfile

    from stable_baselines3 import PPO

    from taec.envs.scenarios import ScenarioEnv
    from taec.methods import run as run_mod
    from taec.recording.episode import EpisodeRecorder
    from taec.recording.writer import RecordingWriter

    timer = ExclusiveTimer()
    eval_every = max(iterations // 2, 1)
    episodes = 2
    tr = params.train.model_copy(
        update={
            "eval_every": eval_every,
            "eval_episodes": episodes,
            "checkpoint_every": 10**9,
            "seeds": [0],
        }
    )
    # No random warm-up (the campaign's learning_starts 0): every decision of the measured
    # run is one that a 10k run makes too, so its time scales with the iterations.
    sac = params.methods.sac.model_copy(update={"learning_starts": 0})
    methods = params.methods.model_copy(update={"sac": sac})
    p = params.model_copy(update={"train": tr, "methods": methods})
    probe = make_scenario(scenario, p)
    max_steps = probe.max_steps
    probe.close()
    patches = [
        (ScenarioEnv, "step", "sim"),
        (ScenarioEnv, "reset", "reset"),
        (SharedFeaturesSAC, "train", "learn"),
        (PPO, "train", "learn"),
        (run_mod.EvalEveryIterations, "evaluate_now", "eval"),
        (EpisodeRecorder, "step", "record"),
        (EpisodeRecorder, "reset", "record"),
        (RecordingWriter, "__call__", "record"),
    ]
    originals = [(cls, name, getattr(cls, name)) for cls, name, _ in patches]
    for cls, name, cat in patches:
        setattr(cls, name, timer.wrap(getattr(cls, name), cat))
    try:
        with tempfile.TemporaryDirectory() as d:
            main = DataLayout(data).vae_model(params.vae.main_horizon, params.vae.main_latent_dim)
            vae = main.read_bytes() if method in SKILL_METHODS else None
            spec = run_mod.RunSpec(scenario, method, 0, iterations, f"{d}/ckpt", vae)
            t0 = time.perf_counter()
            result = run_mod.train_run(spec, p, progress=False)
            wall = time.perf_counter() - t0
    finally:
        for cls, name, fn in originals:
            setattr(cls, name, fn)
    acc = dict(timer.acc)
    evals = len(result.curve)
    eval_parts = {k: v for k, v in acc.items() if k.split(":")[0] == "eval"}
    eval_s = sum(eval_parts.values())
    eval_reset_s = acc.get("eval:reset", 0.0)
    train_parts = {
        "sim": acc.get("sim", 0.0) + acc.get("reset", 0.0),
        "learn": acc.get("learn", 0.0),
        "record": acc.get("record", 0.0),
    }
    train_parts["other"] = wall - eval_s - sum(train_parts.values())
    its = result.metrics["last_iteration"]
    scale = 10_000 / its
    full_evals = 10_000 // params.train.eval_every + 1
    proj = {k: v * scale for k, v in train_parts.items()}
    # A young policy's evaluation episodes end early, so the measured cost per episode
    # understates a trained one's. Project it per simulator step, at full-length episodes
    # (the time limit): an upper bound.
    # Evaluation = a cost per episode (the reset) + a cost per step (simulation, the
    # policy, recording): each measured, the steps projected at the time limit.
    eval_steps = max(timer.calls.get("eval:sim.step", 0), 1)
    eval_episodes = max(timer.calls.get("eval:reset.reset", 0), 1)
    per_step = (eval_s - eval_reset_s) / eval_steps
    per_reset = eval_reset_s / eval_episodes
    proj["eval"] = (per_step * max_steps + per_reset) * full_evals * params.train.eval_episodes
    total = sum(proj.values())
    shares = "  ".join(f"{k} {v / total:4.0%}" for k, v in proj.items())
    print(
        f"  {method:<13} 10k iterations ≈ {total / 60:5.1f} min   {shares}"
        f"   (measured {its} it in {wall:.0f} s with {evals} evaluations of {episodes}"
        f" episodes; projected {full_evals} x {params.train.eval_episodes} episodes of"
        f" {max_steps} steps at {per_step * 1000:.1f} ms/step + {per_reset * 1000:.0f} ms"
        f" per reset; evaluation's own split: "
        + ", ".join(f"{k} {v:.1f} s" for k, v in sorted(eval_parts.items()))
        + ")"
    )


def main() -> None:
    """Print the chosen parts for the chosen scenario."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="highway")
    ap.add_argument("--iterations", type=int, default=300)
    ap.add_argument("--encoder-steps", type=int, default=100)
    ap.add_argument("--methods", nargs="*", default=list(METHODS))
    ap.add_argument("--params", default="params.yaml")
    ap.add_argument("--parts", nargs="*", type=int, default=[1, 2, 3])
    ap.add_argument("--project-iterations", type=int, default=1000)
    ap.add_argument("--data", type=Path, default=Path("data"), help="root with vae/ (Parts 2, 3)")
    args = ap.parse_args()
    base = load_params(args.params)
    sac = base.methods.sac.model_copy(update={"learning_starts": 100})
    p = base.model_copy(update={"methods": base.methods.model_copy(update={"sac": sac})})
    print(f"torch {torch.__version__}, {torch.get_num_threads()} threads, CPU")
    if 1 in args.parts:
        print("Part 1: SAC gradient steps/s on a filled buffer (5x64x64 BEV, batch 128)")
        encoder_speed(p, args.scenario, args.encoder_steps)
    if 2 in args.parts:
        print(f"Part 2: learning on {args.scenario} (after {sac.learning_starts} random decisions)")
        for m in args.methods:
            method_speed(p, args.scenario, m, args.iterations, args.data)
    if 3 in args.parts:
        ratio = base.methods.sac.updates_per_decision(base.train.n_envs)
        print(
            f"Part 3: one run of 10k iterations on {args.scenario}, projected from"
            f" {args.project_iterations} ({args.params}: {ratio:g}"
            f" SAC updates per decision, evaluation every {base.train.eval_every} on"
            f" {base.train.eval_episodes} episodes, recording {base.recording.enabled})"
        )
        for m in args.methods:
            projected_run(base, args.scenario, m, args.project_iterations, args.data)


if __name__ == "__main__":
    main()
