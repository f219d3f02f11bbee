"""Benchmark: decoded skills/s on CPU, against one stock highway-env step, same run.

Prints skills/s of ``SkillVAE.decode`` at batch 1 and batch 256 (T = 10, z = 5, the
trained main model (``data/vae/T{T}_z{z}/model.pt``) if it exists, else an untrained one of the same
size: decode cost does not depend on the weights), the mean wall time of one
``highway-v0`` step (stock, Kinematics observation, 10 Hz, random actions), and the ratio
decode-one-skill / one-env-step. Goal: below 10 %.

    python benchmarks/decoder.py
"""

from __future__ import annotations

import time
from pathlib import Path

import gymnasium as gym
import highway_env  # noqa: F401
import numpy as np
import torch

from taec.layout import DataLayout
from taec.params import load_params
from taec.vae.model import SkillVAE, VaeConfig

REPO = Path(__file__).resolve().parents[1]


def _time_decode(model: SkillVAE, batch: int, seconds: float = 2.0) -> float:
    z = torch.randn(batch, model.config.latent_dim)
    v0 = torch.full((batch,), 8.0)
    model.decode(z, v0)  # warm-up
    n, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        model.decode(z, v0)
        n += 1
    return n * batch / (time.perf_counter() - t0)


def _time_env_step(steps: int = 300) -> float:
    env = gym.make(
        "highway-v0",
        config={
            "action": {"type": "ContinuousAction"},
            "simulation_frequency": 10,
            "policy_frequency": 10,
        },
    )
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    total, n = 0.0, 0
    while n < steps:
        t0 = time.perf_counter()
        _, _, term, trunc, _ = env.step(rng.uniform(-1, 1, 2) * [0.3, 0.05])
        total += time.perf_counter() - t0
        n += 1
        if term or trunc:
            env.reset(seed=n)
    env.close()
    return total / n


def main() -> int:
    """Run the benchmark and print its figures."""
    torch.set_num_threads(1)
    params = load_params(REPO / "params.yaml")
    t, z = params.vae.main_horizon, params.vae.main_latent_dim
    path = DataLayout(REPO / "data").vae_model(t, z)
    if path.exists():
        model, which = SkillVAE.load(path), "trained"
    else:
        model, which = SkillVAE(VaeConfig.from_params(params, t, z)).eval(), "untrained"
    b1 = _time_decode(model, 1)
    b256 = _time_decode(model, 256)
    step_s = _time_env_step()
    one_skill_s = 1.0 / b1
    print(f"decoder ({which}, T={t}, z={z}, CPU, 1 thread)")
    print(f"  batch 1:    {b1:10,.0f} skills/s  ({one_skill_s * 1e3:.3f} ms per skill)")
    print(f"  batch 256:  {b256:10,.0f} skills/s  ({1e6 / b256:.1f} us per skill)")
    print(f"highway-v0 step (stock, Kinematics obs): {step_s * 1e3:.2f} ms")
    print(f"decode one skill (batch 1) / one env step: {one_skill_s / step_s:.1%}  (goal < 10%)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
