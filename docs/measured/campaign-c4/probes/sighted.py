"""The careful driver held to what the learners see: how much of its ceiling is privilege?

    python docs/measured/campaign-c4/probes/sighted.py --scenario intersection \
        [--campaign docs/measured/campaign-c4 | --params P] [--seeds 100]

The params are the campaign's (params.yaml since issue 44, which is its protocol), or the
file ``P``.

The careful driver (:class:`taec.envs.scripted.CarefulDriver`) is the ceiling the report
compares the learners against. It is privileged twice over: it reacts to every car on the
road, and it knows each car's planned route, so it knows which cars will cross its path.
A learner sees the bird's-eye view: the cars whose centres are inside a ``size_px x
m_per_px`` square (51.2 m) centred on the ego and turned with it, at t, t-1 and t-2, and
nothing of their plans. This probe drives the careful driver four ways on the same
episodes (:class:`taec.envs.sighted.SightedDriver`; the scenario stage measures the last
of them as ``reference_drivers.sighted``):

- ``careful``: as the scenario stage does;
- ``no plans``: every car whose next junction is still ahead may take any of its
  branches; the driver gives way as if it would take each of them;
- ``in view``: the cars outside the BEV's square do not exist for it;
- ``in view, no plans``: both, the information a learner has (less the 0.3 s history
  it could read speeds from, which the driver reads exactly).

It prints each one's success rate, 95 % Wilson interval and terminations, on the
learners' evaluation seeds and on seeds ``0..N-1`` (none with ``--seeds 0``), then the
evaluation seeds that a driver did not finish, with each driver's termination there.
The traffic itself is unchanged: the hidden cars and plans are hidden from the driver's
decision only, and every other car decides on the whole road as before.
"""

from __future__ import annotations

import argparse
from collections import Counter
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np
import pandas as pd
from tqdm import tqdm

from taec.envs.preview import drive_episode
from taec.envs.scenarios import ScenarioEnv, make_scenario
from taec.envs.scripted import careful_driver
from taec.envs.sighted import SightedDriver
from taec.methods.evaluate import eval_seeds
from taec.params import Params, load_params
from taec.report.tables import wilson_interval

Driver = Callable[[ScenarioEnv], np.ndarray]
MEASURED = Path(__file__).resolve().parents[2]


def campaign_params(results: Path) -> Params:
    """The validated params of the campaign whose results are in ``results``: the
    repository's params.yaml, which is campaign-c4's protocol since issue 44 (the drift
    test, tests/test_profiles.py, keeps the two equal). ``results`` names the campaign
    for the output only."""
    del results
    return load_params(MEASURED.parents[1] / "params.yaml")


def episode_outcomes(
    env: ScenarioEnv, driver: Driver, seeds: Sequence[int], label: str
) -> list[str]:
    """The termination of one episode per seed (``"success"``, ``"crash"``, ...)."""
    return [
        str(drive_episode(env, env, seed, driver)[0]["termination"])
        for seed in tqdm(seeds, desc=label, unit="episode", leave=False)
    ]


def row(label: str, seeds_label: str, ends: list[str]) -> dict[str, object]:
    """One table row: success rate, its 95 % Wilson interval and the terminations."""
    n, k = len(ends), sum(e == "success" for e in ends)
    lo, hi = wilson_interval(k, n)
    counts = Counter(e for e in ends if e != "success")
    return {
        "driver": label,
        "seeds": seeds_label,
        "episodes": n,
        "success": k / n,
        "95%": f"[{lo:.2f}, {hi:.2f}]",
        "failures": ", ".join(f"{c} {e}" for e, c in sorted(counts.items())) or "-",
    }


def main() -> None:
    """Command line (module docstring)."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    source = ap.add_mutually_exclusive_group()
    source.add_argument("--campaign", type=Path, default=MEASURED / "campaign-c4")
    source.add_argument("--params", type=Path)
    ap.add_argument("--scenario", default="intersection")
    ap.add_argument("--seeds", type=int, default=100, help="also drive seeds 0..N-1")
    a = ap.parse_args()
    p = load_params(a.params) if a.params else campaign_params(a.campaign)
    env, base = make_scenario(a.scenario, p), careful_driver(a.scenario)
    drivers: dict[str, Driver] = {
        "careful": base,
        "no plans": SightedDriver(base, view=False, plans=False),
        "in view": SightedDriver(base, view=True, plans=True),
        "in view, no plans": SightedDriver(base, view=True, plans=False),
    }
    eval_list = list(eval_seeds(p.train.eval_episodes))
    seed_sets = {f"eval ({len(eval_list)})": eval_list}
    if a.seeds > 0:
        seed_sets[f"0-{a.seeds - 1}"] = list(range(a.seeds))
    rows, on_eval = [], {}
    for label, driver in drivers.items():
        for seeds_label, seeds in seed_sets.items():
            ends = episode_outcomes(env, driver, seeds, label)
            rows.append(row(label, seeds_label, ends))
            if seeds is eval_list:
                on_eval[label] = ends
    print(f"{a.scenario}, {a.params or a.campaign}, BEV {env.bev_spec.view_m:.1f} m across")
    print(pd.DataFrame(rows).to_string(index=False, float_format=lambda x: f"{x:.2f}"))
    by_seed = pd.DataFrame(on_eval, index=pd.Index(eval_list, name="eval seed"))
    failed = by_seed[(by_seed != "success").any(axis=1)]
    print()
    print("evaluation seeds that a driver did not finish:")
    print(failed.to_string() if len(failed) else "none")


if __name__ == "__main__":
    main()
