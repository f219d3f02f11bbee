"""Does open-loop skill execution limit TaEc-RL at the intersection? (issue 15 §1)

    python docs/measured/campaign-c4/probes/replan.py RUN_DIR --params PARAMS --vae MODEL_PT
        [--scenario intersection] [--episodes 100] [--execute 10 5 2 1]

RUN_DIR is a finished TaEc-RL run (``model.zip``), PARAMS the params file it ran on and
MODEL_PT its skill VAE. The trained policy is evaluated deterministically, as the
training's evaluations do, but each decoded skill runs only its first ``k`` controls
before the policy decides again (receding horizon; ``k`` = T is how it was trained and
evaluated, ``k`` = 1 is Flat TaEc-RL's execution). Nothing is retrained: if success rises
as ``k`` falls, the policy's choices were right and committing to them for the whole
skill is what fails.

The first ``train.eval_episodes`` seeds are the training's own evaluation episodes, so at
``k`` = T those must reproduce the run's last curve row; the rest are fresh episodes
from the same seed range. Prints one line per ``k``: success with its Wilson 95 %
interval, crash / off-road / timeout rates, decisions per episode, and the wall time.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from taec.envs.scenarios import make_scenario
from taec.methods.evaluate import eval_seeds, evaluate
from taec.methods.sac_shared import SharedFeaturesSAC
from taec.methods.skill_env import LatentSkillWrapper
from taec.params import load_params
from taec.report.tables import wilson_interval
from taec.vae.model import SkillVAE


def main() -> None:
    """Command line (module docstring)."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run", type=Path)
    ap.add_argument("--params", type=Path, required=True)
    ap.add_argument("--vae", type=Path, required=True)
    ap.add_argument("--scenario", default="intersection")
    ap.add_argument("--episodes", type=int, default=100)
    ap.add_argument("--execute", type=int, nargs="+", default=[10, 5, 2, 1])
    a = ap.parse_args()
    params = load_params(a.params)
    vae = SkillVAE.load(a.vae)
    model = SharedFeaturesSAC.load(a.run / "model.zip", device="cpu")

    def policy(obs: object) -> np.ndarray:
        return np.asarray(model.predict(obs, deterministic=True)[0])

    seeds = eval_seeds(a.episodes)
    for k in a.execute:
        env = LatentSkillWrapper(
            make_scenario(a.scenario, params), vae, params.methods.latent_box, execute_steps=k
        )
        t0 = time.perf_counter()
        first = evaluate(env, policy, seeds[: params.train.eval_episodes])
        rest = evaluate(env, policy, seeds[params.train.eval_episodes :])
        env.close()
        n1, n2 = params.train.eval_episodes, a.episodes - params.train.eval_episodes
        rate = {
            key: (first[key] * n1 + rest[key] * n2) / a.episodes
            for key in (
                "success_rate",
                "crash_rate",
                "off_road_rate",
                "timeout_rate",
                "mean_decisions",
            )
        }
        wins = round(rate["success_rate"] * a.episodes)
        lo, hi = wilson_interval(wins, a.episodes)
        print(
            f"k {k:>2}: success {rate['success_rate']:.2f} [{lo:.2f}, {hi:.2f}] of {a.episodes}"
            f" (first {n1}: {first['success_rate']:.2f}) | crash {rate['crash_rate']:.2f}"
            f" off road {rate['off_road_rate']:.2f} timeout {rate['timeout_rate']:.2f}"
            f" | {rate['mean_decisions']:.1f} decisions/episode | {time.perf_counter() - t0:.0f} s",
            flush=True,
        )


if __name__ == "__main__":
    main()
