"""Benchmark: TaEc-RL decisions per second of n highway envs in one process, as the
training loop steps them (SB3 ``DummyVecEnv``), on the reference traffic path and on the
compiled traffic core, in one run.

A decision is one latent skill: z uniform in [-1, 1]^d, decoded by the skill VAE into
T = 10 controls that the env runs (``LatentSkillWrapper``), so a decision is T simulation
steps plus one decoder call. The VAE is untrained unless ``--vae`` names one (the
decoder's cost is the same). n = 20 is the authors' profile (``profiles/authors.yaml``:
20 collector envs).

    python benchmarks/vector_env.py [--decisions 300] [--n 1 4 20] [--vae data/vae/T10_z5/model.pt]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

REPO = Path(__file__).resolve().parents[1]


def _one(core: str, n: int, decisions: int, vae_path: str | None) -> dict[str, float]:
    import torch
    from stable_baselines3.common.vec_env import DummyVecEnv

    from taec.envs.scenarios import make_scenario
    from taec.methods.skill_env import LatentSkillWrapper
    from taec.params import load_params
    from taec.vae.model import SkillVAE, VaeConfig

    torch.set_num_threads(1)
    params = load_params(REPO / "params.yaml")
    params = params.model_copy(
        update={"scenarios": params.scenarios.model_copy(update={"sim_core": core})}
    )
    if vae_path:
        vae = SkillVAE.load(vae_path)
    else:
        torch.manual_seed(0)
        vae = SkillVAE(VaeConfig.from_params(params, 10, 5)).eval()

    def make(k: int) -> Any:
        return lambda: LatentSkillWrapper(make_scenario("highway", params), vae, 1.0)

    venv = DummyVecEnv([make(k) for k in range(n)])
    venv.seed(0)
    venv.reset()
    rng = np.random.default_rng(0)
    d = vae.config.latent_dim
    for _ in range(3):  # load the compiled kernels before timing
        venv.step(rng.uniform(-1, 1, (n, d)).astype(np.float32))
    steps = 0
    t0, c0 = time.perf_counter(), time.process_time()
    for _ in range(max(1, decisions // n)):
        _, _, _, infos = venv.step(rng.uniform(-1, 1, (n, d)).astype(np.float32))
        steps += sum(int(i.get("skill_steps", 0)) for i in infos)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    made = max(1, decisions // n) * n
    return {"decisions_per_s": made / wall, "cpu_ms_per_decision": 1e3 * cpu / made,
            "sim_steps_per_decision": steps / made}  # fmt: skip


def main() -> int:
    """Print decisions/s for each n and core, each in its own process on one core."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--decisions", type=int, default=300)
    ap.add_argument("--n", type=int, nargs="+", default=[1, 4, 20])
    ap.add_argument("--vae", default=None)
    ap.add_argument("--one", nargs=2, default=None, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.one:
        core, n = args.one[0], int(args.one[1])
        print(json.dumps(_one(core, n, args.decisions, args.vae)))
        return 0
    env = dict(os.environ, OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1", MKL_NUM_THREADS="1")
    pin = ["taskset", "-c", "0"] if sys.platform.startswith("linux") else []
    print(f"highway, {args.decisions} TaEc-RL decisions (T = 10) per cell, one process, one core")
    print(f"{'n envs':>6}{'reference /s':>14}{'fast /s':>10}{'fast/ref':>10}{'steps/decision':>16}")
    for n in args.n:
        row = {}
        for core in ("reference", "fast"):
            cmd = [*pin, sys.executable, __file__, "--one", core, str(n)]
            cmd += ["--decisions", str(args.decisions)] + (["--vae", args.vae] if args.vae else [])
            r = subprocess.run(cmd, capture_output=True, text=True, check=True, cwd=REPO, env=env)
            row[core] = json.loads(r.stdout.strip().splitlines()[-1])
        ref, fast = row["reference"]["decisions_per_s"], row["fast"]["decisions_per_s"]
        spd = row["fast"]["sim_steps_per_decision"]
        print(f"{n:>6}{ref:>14.1f}{fast:>10.1f}{fast / ref:>9.1f}x{spd:>16.1f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
