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

Usage: ``PYTHONPATH=. python benchmarks/train.py [--scenario highway] [--iterations 300]``
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable
from typing import Any

import numpy as np
import torch
from stable_baselines3 import SAC
from stable_baselines3.common.logger import configure

from taec.envs.scenarios import make_scenario
from taec.methods.agents import METHODS, make_agent, policy_kwargs_for
from taec.methods.sac_shared import SharedFeaturesSAC
from taec.params import Params, load_params
from taec.vae import SkillVAE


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


def method_speed(params: Params, scenario: str, method: str, iterations: int) -> None:
    """Part 2: one method learning for ``iterations`` gradient steps on ``scenario``."""
    env = make_scenario(scenario, params)
    vae = SkillVAE.load("data/vae/T10_z5/model.pt") if method in ("taec", "flat_taec") else None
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


def main() -> None:
    """Print both parts for the chosen scenario."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="highway")
    ap.add_argument("--iterations", type=int, default=300)
    ap.add_argument("--encoder-steps", type=int, default=100)
    ap.add_argument("--methods", nargs="*", default=list(METHODS))
    args = ap.parse_args()
    p = load_params("params.yaml")
    sac = p.methods.sac.model_copy(update={"learning_starts": 100})
    p = p.model_copy(update={"methods": p.methods.model_copy(update={"sac": sac})})
    print(f"torch {torch.__version__}, {torch.get_num_threads()} threads, CPU")
    print("Part 1: SAC gradient steps/s on a filled buffer (5x64x64 BEV, batch 128)")
    encoder_speed(p, args.scenario, args.encoder_steps)
    print(f"Part 2: learning on {args.scenario} (after {sac.learning_starts} random decisions)")
    for m in args.methods:
        method_speed(p, args.scenario, m, args.iterations)


if __name__ == "__main__":
    main()
