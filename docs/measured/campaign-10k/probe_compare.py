"""A one-factor probe against its campaign, run by run (the probe folder's README).

    python docs/measured/campaign-10k/probe_compare.py --probe docs/measured/lr_probe \
        --labels constant decay [--baseline docs/measured/campaign-c4] [--scenario intersection] \
        [--at 2000 5000 10000] [--same-until 10000]

For each method and seed that both the probe (``PROBE/runs/``) and the baseline campaign
(``BASELINE/runs/``) have finished, prints success at the ``--at`` iterations (2k, 5k and
10k by default; blank where a run stopped before), the learning-curve
mean (success averaged over the evaluations after 0), the final window (mean of the last
3 evaluations), the crash and off-road rates of that window, the wobble (mean change of
success between consecutive evaluations from 5k on: the evaluation episodes are fixed, so
it is the policy that moves), α at the end, and the simulator steps (thousands) and wall
minutes the run took; then the seed means of the two, with the 95 % Wilson interval of
the final window's pooled episodes.

With ``--same-until N`` it first checks, run by run, that the probe's evaluations up to
iteration ``N`` equal the baseline's (every evaluation column but the wall time): a probe
whose change acts only later (a longer run, a late decay) must repeat its campaign to
there, and any difference means the two did not run the same code on the same data.
"""

from __future__ import annotations

import argparse
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pandas as pd

from taec.curves import final_window
from taec.report.tables import wilson_interval

MEASURED = Path(__file__).resolve().parents[1]
WINDOW = 3
AT = (2000, 5000, 10_000)
WOBBLE_FROM = 5000


def summary(curve: pd.DataFrame, at_iterations: tuple[int, ...] = AT) -> dict[str, float]:
    """One run's figures (module docstring), from its ``curve.csv`` rows; success at each
    of ``at_iterations`` under keys such as ``"10k"`` (NaN where the curve has no row)."""
    at = curve.set_index("iteration")["success_rate"]
    out = {f"{i / 1000:g}k": float(at.get(i, float("nan"))) for i in at_iterations}
    out["mean"] = float(at[at.index > 0].mean())
    for metric, name in (
        ("success_rate", "final"),
        ("crash_rate", "crash"),
        ("off_road_rate", "off road"),
    ):
        out[name] = final_window(curve, WINDOW, metric)
    late = at[at.index >= WOBBLE_FROM].to_numpy()
    out["wobble"] = float(np.abs(np.diff(late)).mean()) if len(late) > 1 else float("nan")
    out["alpha"] = float(curve["ent_coef"].iloc[-1])
    out["env k"] = float(curve["env_steps"].iloc[-1]) / 1000  # simulator steps, thousands
    out["wall min"] = float(curve["wall_time_s"].iloc[-1]) / 60
    return out


def paired_runs(
    scenario: str, probe: Path, baseline: Path
) -> Iterator[tuple[str, str, Path, Path]]:
    """``(method, seed, probe curve.csv, baseline curve.csv)`` for every run of
    ``scenario`` that both folders finished, in the probe's sorted order."""
    for curve in sorted((probe / "runs").glob(f"{scenario}/*/seed*/curve.csv")):
        method, seed = curve.parent.parent.name, curve.parent.name
        other = baseline / "runs" / scenario / method / seed / "curve.csv"
        if other.is_file():
            yield method, seed, curve, other


def table(
    scenario: str,
    probe: Path,
    baseline: Path,
    labels: tuple[str, str],
    at_iterations: tuple[int, ...] = AT,
) -> pd.DataFrame:
    """One row per (method, seed, label) for every seed both folders finished."""
    rows = []
    for method, seed, curve, other in paired_runs(scenario, probe, baseline):
        for label, path in zip(labels, (other, curve), strict=True):
            rows.append(
                {
                    "method": method,
                    "seed": seed,
                    "run": label,
                    **summary(pd.read_csv(path), at_iterations),
                }
            )
    return pd.DataFrame(rows)


SAME_COLUMNS_EXCLUDED = ("wall_time_s",)
"""Columns a repeated run may differ in: the machine's speed, not the learning."""


def same_until(scenario: str, probe: Path, baseline: Path, until: int) -> pd.DataFrame:
    """Per (method, seed) both folders finished: how many evaluations up to ``until`` the
    two runs share, and whether they are equal in every column but
    :data:`SAME_COLUMNS_EXCLUDED` (to float precision ``1e-9``)."""
    rows = []
    for method, seed, curve, other in paired_runs(scenario, probe, baseline):
        a, b = (pd.read_csv(x) for x in (curve, other))
        a, b = (c[c["iteration"] <= until].reset_index(drop=True) for c in (a, b))
        cols = [c for c in a.columns if c in b.columns and c not in SAME_COLUMNS_EXCLUDED]
        equal = len(a) == len(b) and bool(
            np.allclose(a[cols].to_numpy(float), b[cols].to_numpy(float), rtol=0, atol=1e-9)
        )
        rows.append({"method": method, "seed": seed, "evaluations": len(a), "equal": equal})
    return pd.DataFrame(rows)


def seed_means(t: pd.DataFrame, episodes: int) -> pd.DataFrame:
    """Seed means per (method, label), the final window's Wilson interval over its
    ``seeds x WINDOW x episodes`` pooled episodes, and the seed count."""
    keys = ["method", "run"]
    means = t.drop(columns="seed").groupby(keys, sort=False).mean().reset_index()
    means["seeds"] = t.groupby(keys, sort=False).size().to_numpy()
    n = means["seeds"] * WINDOW * episodes
    lo_hi = [wilson_interval(f * k, k) for f, k in zip(means["final"], n, strict=True)]
    means["final 95%"] = [f"[{lo:.2f}, {hi:.2f}]" for lo, hi in lo_hi]
    return means


def main() -> None:
    """Command line (module docstring)."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--probe", type=Path, required=True)
    ap.add_argument("--baseline", type=Path, default=MEASURED / "campaign-c4")
    ap.add_argument("--labels", nargs=2, default=("baseline", "probe"), metavar=("BASE", "PROBE"))
    ap.add_argument("--scenario", default="intersection")
    ap.add_argument("--episodes", type=int, default=20, help="evaluation episodes per evaluation")
    ap.add_argument("--at", type=int, nargs="+", default=list(AT), help="iterations to show")
    ap.add_argument("--same-until", type=int, default=None, metavar="N")
    a = ap.parse_args()
    if a.same_until is not None:
        same = same_until(a.scenario, a.probe, a.baseline, a.same_until)
        print(f"evaluations up to {a.same_until:,} equal to the baseline's:")
        print(same.to_string(index=False) if len(same) else "no run in both")
        print()
    t = table(a.scenario, a.probe, a.baseline, tuple(a.labels), tuple(a.at))
    if t.empty:
        raise SystemExit(f"no run of {a.scenario} in both {a.probe} and {a.baseline}")
    fmt = {"float_format": lambda x: f"{x:.2f}", "index": False}
    print(t.to_string(**fmt))
    print()
    print(seed_means(t, a.episodes).to_string(**fmt))


if __name__ == "__main__":
    main()
