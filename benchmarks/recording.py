"""Benchmark: what recording costs, on the same rollouts with and without it, one run.

For each scenario the scripted route follower drives the same seeded episodes three
ways: not recorded, recorded lightweight (a training episode: boxes, trail, controls,
speed, reward terms; no BEV) and recorded in full (an evaluation episode: the same plus
the 5-channel BEV every step). Each way runs ``--repeats`` times, interleaved, and the
fastest is kept. It prints rollout wall time, the overhead of each recorded way against
the unrecorded one (goal: <= 10 %) and megabytes per episode of each format.

With ``--train-iterations N`` it then measures recording where it runs in practice:
``taec`` learning N iterations on highway (after 100 random decisions, not timed), its
training env recorded lightweight or not, interleaved, fastest of ``--repeats``. The
rollouts are identical either way (recording draws no random numbers).

    PYTHONPATH=. python benchmarks/recording.py [--episodes 3] [--repeats 3]
        [--train-iterations 200]
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from taec.envs.scenarios import make_scenario
from taec.envs.scripted import pure_pursuit_action
from taec.layout import DataLayout
from taec.params import load_params
from taec.recording.session import RunRecordings


def _rollouts(env, base, seeds: list[int]) -> int:  # type: ignore[no-untyped-def]
    """Drive one episode per seed; return the simulation steps."""
    steps = 0
    for seed in seeds:
        env.reset(seed=seed)
        while True:
            *_, term, trunc, _ = env.step(pure_pursuit_action(base))
            steps += 1
            if term or trunc:
                break
    return steps


def training_overhead(iterations: int, repeats: int) -> None:
    """taec learning on highway, training episodes recorded lightweight or not."""
    import torch

    from taec.methods.agents import make_agent
    from taec.vae.model import SkillVAE

    params = load_params("params.yaml")
    sac = params.methods.sac.model_copy(update={"learning_starts": 100})
    params = params.model_copy(update={"methods": params.methods.model_copy(update={"sac": sac})})
    vae = SkillVAE.load(
        DataLayout(Path("data")).vae_model(params.vae.main_horizon, params.vae.main_latent_dim)
    )
    meta = {"scenario": "highway", "method": "taec", "seed": 0, "params_hash": "bench"}
    best: dict[str, float] = {}
    episodes = 0
    for _ in range(repeats):
        for way in ("none", "light"):
            torch.manual_seed(0)
            tmp = Path(tempfile.mkdtemp(prefix="taec-bench-rec-"))
            env = make_scenario("highway", params)
            recs = RunRecordings(tmp, params.recording, meta)
            wrapped = env if way == "none" else recs.wrap_train(env)
            agent = make_agent("taec", wrapped, vae, params, seed=0, device="cpu")
            counter = agent.iterations
            recs.bind(lambda c=counter: c.count)  # type: ignore[misc]
            agent.model.learn(total_timesteps=sac.learning_starts)
            t0 = time.perf_counter()
            agent.model.learn(total_timesteps=iterations, reset_num_timesteps=False)
            best[way] = min(best.get(way, float("inf")), time.perf_counter() - t0)
            if way == "light":
                episodes = len(list(tmp.glob("*.mcap")))
            env.close()
            shutil.rmtree(tmp, ignore_errors=True)
    over = 100 * (best["light"] / best["none"] - 1)
    print(
        f"taec learning on highway, {iterations} iterations: not recorded {best['none']:.1f} s, "
        f"recorded {best['light']:.1f} s ({episodes} training episodes): overhead {over:+.1f}%"
    )


def main() -> None:
    """Print the table (see the module docstring)."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--episodes", type=int, default=3)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--scenarios", nargs="+", default=["highway", "roundabout", "intersection"])
    ap.add_argument("--header", action=argparse.BooleanOptionalAction, default=True)
    ap.add_argument("--train-iterations", type=int, default=0, help="0: skip the training part")
    args = ap.parse_args()
    if args.header:
        print(
            f"{'scenario':12s} {'way':12s} {'steps':>6s} {'wall s':>7s} {'ms/step':>8s} "
            f"{'overhead':>9s} {'MCAP MB/ep':>11s} {'RRD MB/ep':>10s}",
            flush=True,
        )
    if len(args.scenarios) > 1:  # highway-env allows one scenario per process
        for name in args.scenarios:
            cmd = [sys.executable, __file__, "--scenarios", name, "--no-header"]
            cmd += ["--episodes", str(args.episodes), "--repeats", str(args.repeats)]
            subprocess.run(cmd, check=True)
        if args.train_iterations:
            cmd = [sys.executable, __file__, "--scenarios", "highway", "--no-header"]
            cmd += ["--episodes", "0", "--repeats", str(args.repeats)]
            cmd += ["--train-iterations", str(args.train_iterations)]
            subprocess.run(cmd, check=True)
        return
    if args.train_iterations:
        training_overhead(args.train_iterations, args.repeats)
        return
    params = load_params("params.yaml")
    seeds = list(range(args.episodes))
    meta = {"scenario": "", "method": "scripted", "seed": 0, "params_hash": "bench"}
    for name in args.scenarios:
        base = make_scenario(name, params)
        best: dict[str, float] = {}
        sizes: dict[str, tuple[float, float]] = {}
        steps = 0
        for _ in range(args.repeats):
            for way in ("none", "light", "full"):
                tmp = Path(tempfile.mkdtemp(prefix="taec-bench-rec-"))
                if way == "none":
                    env = base
                else:
                    recs = RunRecordings(tmp, params.recording, {**meta, "scenario": name})
                    env = recs.wrap_train(base) if way == "light" else recs.wrap_eval(base)
                t0 = time.perf_counter()
                steps = _rollouts(env, base, seeds)
                wall = time.perf_counter() - t0
                best[way] = min(best.get(way, float("inf")), wall)
                if way != "none":
                    mb = {
                        fmt: sum(p.stat().st_size for p in tmp.glob(f"*.{fmt}")) / 1e6
                        for fmt in ("mcap", "rrd")
                    }
                    sizes[way] = (mb["mcap"] / len(seeds), mb["rrd"] / len(seeds))
                shutil.rmtree(tmp, ignore_errors=True)
        for way in ("none", "light", "full"):
            over = "" if way == "none" else f"{100 * (best[way] / best['none'] - 1):+8.1f}%"
            mc, rr = sizes.get(way, (float("nan"), float("nan")))
            size = "" if way == "none" else f"{mc:11.3f} {rr:10.3f}"
            print(
                f"{name:12s} {way:12s} {steps:6d} {best[way]:7.2f} "
                f"{1000 * best[way] / steps:8.2f} {over:>9s} {size}"
            )
        base.close()


if __name__ == "__main__":
    main()
