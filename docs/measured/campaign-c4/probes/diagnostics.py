"""The learners' own diagnostics over training, seed means from the committed curves
(issue 15 §1: "Q-values against real returns; the entropy coefficient α over training;
how often actions saturate at the latent box; decisions per episode").

    python docs/measured/campaign-c4/probes/diagnostics.py [--scenario intersection]

It reads ``runs/<scenario>/<method>/seed<k>/curve.csv`` beside this folder, so it needs
no data root and no recordings. For each method and evaluation it prints the seed means
of: success, decisions per evaluation episode, the share of decisions with an action
component at the box edge (``saturation``), the discounted return per decision ``G``
of the deterministic evaluation episodes, the critic's value ``Q`` of their first state
(SAC: the soft Q of the mean action, which counts the entropy bonus; PPO: V) and
``Q - G``, and SAC's α.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import pandas as pd

HERE = Path(__file__).resolve().parent
RUNS = HERE.parent / "runs"
COLUMNS = {
    "success_rate": "success",
    "mean_decisions": "decisions",
    "saturation": "saturation",
    "discounted_return": "G",
    "initial_value": "Q",
    "ent_coef": "alpha",
}


def seed_means(scenario: str, method: str, runs: Path = RUNS) -> pd.DataFrame:
    """Seed means of the diagnostics at each evaluation iteration, with ``Q - G`` and the
    number of seeds; one row per iteration. Empty if the cell has no finished run."""
    curves = [
        pd.read_csv(p).assign(seed=p.parent.name)
        for p in sorted((runs / scenario / method).glob("seed*/curve.csv"))
    ]
    if not curves:
        return pd.DataFrame()
    df = pd.concat(curves)
    out = df.groupby("iteration")[list(COLUMNS)].mean().rename(columns=COLUMNS)
    out["Q - G"] = out["Q"] - out["G"]
    out["seeds"] = df.groupby("iteration")["seed"].nunique()
    return out


def main() -> None:
    """Command line (module docstring)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="intersection")
    parser.add_argument("--runs", type=Path, default=RUNS)
    args = parser.parse_args()
    for method in ("taec", "flat_taec", "sac", "sac_constant", "ppo"):
        table = seed_means(args.scenario, method, args.runs)
        if table.empty:
            continue
        print(f"== {args.scenario} / {method} ({int(table['seeds'].max())} seeds)")
        print(table.drop(columns="seeds").to_string(float_format=lambda x: f"{x:.2f}"))
        print()


if __name__ == "__main__":
    main()
