"""Does the learners' own objective pay for success? The careful driver against trained
policies, on the same fixed evaluation episodes, under the discounted return each
learner maximises (issue 15 §1: "Q-values against real returns", per-term returns).

    python docs/measured/campaign-c4/probes/objective.py --params P RUN_DIR [RUN_DIR ...] \
        [--scenario intersection] [--from-iteration 8000] [--gamma-step 0.99 0.995 0.997 0.999 1] \
        [--without low_speed ...]

Each RUN_DIR is a finished run's directory (``<data>/runs/<scenario>/<method>/seed<k>``,
with ``recordings/index.parquet``). Its evaluation episodes at or after
``--from-iteration`` are read from their MCAP ``/reward`` topic, one message a simulator
step. ``P`` is the params file the runs were trained with; the careful driver
(:class:`taec.envs.scripted.CarefulDriver`, the scenario's reachable ceiling) drives the
same ``train.eval_episodes`` evaluation seeds on it.

For every policy and every ``gamma_step`` it prints the success rate, the mean return
and the mean discounted return ``sum_k gamma^k R_k``, where ``R_k`` sums the rewards of
decision ``k`` (``T`` steps: 10 for TaEc-RL and SAC-constant, 1 for SAC and Flat
TaEc-RL) and ``gamma = gamma_step ** T``: the semi-MDP return a learner's critic
estimates. The careful driver is scored with each learner's ``T``.

Then, per evaluation seed, the careful driver's steps and outcome beside the runs' pooled
success on that seed and their failures by termination.

``--without TERM ...`` scores every episode, the careful driver's too, as if the named
reward terms (``/reward``'s ``terms``: ``low_speed``, ``jerk``, ...) were zero: how much
of a gap one term makes. The episodes themselves are the same.
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pandas as pd
from mcap.reader import make_reader

from taec.envs.scenarios import make_scenario
from taec.envs.scripted import careful_driver
from taec.methods.evaluate import eval_seeds
from taec.params import load_params
from taec.recording.index import INDEX_NAME, read_index

DECISION_STEPS = {"taec": 10, "sac_constant": 10, "sac": 1, "flat_taec": 1, "ppo": 1}


def step_reward(total: float, terms: dict[str, float], without: Sequence[str] = ()) -> float:
    """One step's reward with the terms named in ``without`` left out."""
    return float(total) - sum(float(terms.get(t, 0.0)) for t in without)


def recorded_rewards(mcap: Path, without: Sequence[str] = ()) -> np.ndarray:
    """The per-step rewards of one recorded episode, ``(steps,)`` (the reset's row dropped),
    less the terms in ``without``."""
    with mcap.open("rb") as fh:
        msgs = [json.loads(m.data) for _, _, m in make_reader(fh).iter_messages(topics=["/reward"])]
    return np.asarray(
        [step_reward(m["total"], m["terms"], without) for m in msgs if m["step"] > 0],
        dtype=np.float64,
    )


def discounted(rewards: np.ndarray, steps_per_decision: int, gamma_step: float) -> float:
    """``sum_k (gamma_step ** T) ** k R_k``, ``R_k`` the sum of decision ``k``'s ``T`` rewards
    (``T = steps_per_decision``; the last decision may be shorter)."""
    n = -(-len(rewards) // steps_per_decision)
    per_decision = np.add.reduceat(
        rewards, np.arange(0, n * steps_per_decision, steps_per_decision)
    )
    return float(np.sum((gamma_step**steps_per_decision) ** np.arange(n) * per_decision))


def careful_episodes(
    params_path: Path, scenario: str, without: Sequence[str] = ()
) -> list[tuple[int, str, np.ndarray]]:
    """The careful driver on the evaluation seeds: (seed, termination, per-step rewards
    less the terms in ``without``)."""
    p = load_params(params_path)
    env, driver = make_scenario(scenario, p), careful_driver(scenario)
    out = []
    for seed in eval_seeds(p.train.eval_episodes):
        env.reset(seed=seed)
        rewards = []
        while True:
            _, r, term, trunc, info = env.step(driver(env))
            rewards.append(step_reward(r, info.get("reward_terms", {}), without))
            if term or trunc:
                break
        out.append((seed, str(info["termination"]), np.asarray(rewards)))
    return out


def run_episodes(
    run: Path, from_iteration: int, without: Sequence[str] = ()
) -> list[tuple[int, str, np.ndarray]]:
    """A run's recorded evaluation episodes from ``from_iteration`` on: (seed, termination,
    per-step rewards less the terms in ``without``) each."""
    rec = run / "recordings"
    index = read_index(rec / INDEX_NAME)
    ev = index[(index["kind"] == "eval") & (index["iteration"] >= from_iteration)]
    return [
        (int(r.episode_seed), str(r.termination), recorded_rewards(rec / r.mcap, without))
        for r in ev.itertuples()
    ]


def per_seed(
    careful: list[tuple[int, str, np.ndarray]], runs: list[list[tuple[int, str, np.ndarray]]]
) -> pd.DataFrame:
    """One row per evaluation seed: the careful driver's steps and termination, the runs'
    pooled success on it and their terminations counted; the hardest seeds first."""
    pooled = pd.DataFrame([(s, end) for run in runs for s, end, _ in run], columns=["seed", "end"])
    counts = pooled.groupby("seed")["end"].agg(lambda e: dict(e.value_counts()))
    rows = [
        {
            "seed": s,
            "careful steps": len(r),
            "careful": end,
            "runs' success": (pooled[pooled.seed == s].end == "success").mean(),
            "runs' ends": counts.get(s, {}),
        }
        for s, end, r in careful
    ]
    return pd.DataFrame(rows).sort_values(["runs' success", "seed"])


def score(
    label: str, episodes: list[tuple[int, str, np.ndarray]], t: int, gammas: list[float]
) -> dict[str, object]:
    """One table row: success, mean return and the mean discounted return at each γ_step."""
    row: dict[str, object] = {
        "policy": label,
        "T": t,
        "episodes": len(episodes),
        "success": np.mean([end == "success" for _, end, _ in episodes]),
        "return": np.mean([r.sum() for _, _, r in episodes]),
    }
    for g in gammas:
        row[f"G@{g:g}"] = np.mean([discounted(r, t, g) for _, _, r in episodes])
    return row


def main() -> None:
    """Command line (module docstring)."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", type=Path, nargs="+")
    ap.add_argument("--params", type=Path, required=True)
    ap.add_argument("--scenario", default="intersection")
    ap.add_argument("--from-iteration", type=int, default=8000)
    ap.add_argument("--gamma-step", type=float, nargs="+", default=[0.99, 0.995, 0.997, 0.999, 1.0])
    ap.add_argument("--without", nargs="+", default=[], metavar="TERM")
    a = ap.parse_args()
    careful = careful_episodes(a.params, a.scenario, a.without)
    rows, learned = [], []
    for run in a.runs:
        method = run.parent.name
        t = DECISION_STEPS[method]
        label = f"{run.parents[4].name}:{method}/{run.name}"  # <root>/seedK/runs/scen/method/seedK
        learned.append(run_episodes(run, a.from_iteration, a.without))
        as_method = f"careful (as {method})"
        if as_method not in {r["policy"] for r in rows}:  # once per method: the same episodes
            rows.append(score(as_method, careful, t, a.gamma_step))
        rows.append(score(label, learned[-1], t, a.gamma_step))
    fmt = {"index": False, "float_format": lambda x: f"{x:.2f}"}
    print(pd.DataFrame(rows).to_string(**fmt))
    print()
    print(per_seed(careful, learned).to_string(**fmt))


if __name__ == "__main__":
    main()
