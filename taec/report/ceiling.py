"""The reachable ceiling of each scenario: the reference drivers the ``scenario`` stage
measured (``data/scenarios/{name}/summary.json``, ``reference_drivers``): the privileged
careful driver, the same driver on a learner's information (``sighted``,
:mod:`taec.envs.sighted`) and the route follower."""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path

import pandas as pd

from taec.layout import DataLayout

__all__ = ["load_ceiling", "CEILING_COLUMNS"]

CEILING_COLUMNS = [
    "scenario",
    "careful_success",
    "careful_completion",
    "sighted_success",
    "sighted_completion",
    "follower_success",
    "follower_completion",
    "episodes",
    "careful_success_eval_seeds",
    "sighted_success_eval_seeds",
    "eval_episodes",
]

_NAN = float("nan")


def load_ceiling(data: Path, scenarios: Sequence[str]) -> tuple[pd.DataFrame, list[str]]:
    """One row per scenario with the careful, sighted and follower drivers' success rate
    and mean road completion (fractions) over ``episodes`` seeds (0, 1, ...), and the
    careful and sighted drivers' success on the learners' ``eval_episodes`` evaluation
    seeds (NaN where a summary predates that measurement).

    Returns the table (columns ``CEILING_COLUMNS``) and one line per scenario whose
    summary is absent or has no reference drivers.
    """
    rows, missing = [], []
    for name in scenarios:
        path = DataLayout(data).scenario(name) / "summary.json"
        ref = json.loads(path.read_text()).get("reference_drivers") if path.is_file() else None
        if not ref or "careful" not in ref or "follower" not in ref:
            missing.append(f"ceiling {name}: no reference drivers in {path}")
            continue
        careful, follower, sighted = ref["careful"], ref["follower"], ref.get("sighted", {})
        on_eval = ref.get("careful_on_eval_seeds", {})
        rows.append(
            {
                "scenario": name,
                "careful_success": careful["success_rate"],
                "careful_completion": careful["road_completion"],
                "sighted_success": sighted.get("success_rate", _NAN),
                "sighted_completion": sighted.get("road_completion", _NAN),
                "follower_success": follower["success_rate"],
                "follower_completion": follower["road_completion"],
                "episodes": careful["episodes"],
                "careful_success_eval_seeds": on_eval.get("success_rate", _NAN),
                "sighted_success_eval_seeds": ref.get("sighted_on_eval_seeds", {}).get(
                    "success_rate", _NAN
                ),
                "eval_episodes": on_eval.get("episodes", 0),
            }
        )
    return pd.DataFrame(rows, columns=CEILING_COLUMNS), missing
