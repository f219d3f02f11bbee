"""α auto-tuned against campaign-c4's fixed 0.2, run by run (this folder's README).

    python docs/measured/alpha_probe/compare.py [--scenario intersection]

For each method and seed that both this probe (``runs/``) and campaign-c4
(``../campaign-c4/runs/``) have finished, prints success at 2k, 5k and 10k, the final
window (mean of the last 3 evaluations), the crash and off-road rates of that window and
the probe's α at the end; then the seed means of the two.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import pandas as pd

from taec.curves import final_window

HERE = Path(__file__).resolve().parent
FIXED = HERE.parent / "campaign-c4" / "runs"
AUTO = HERE / "runs"
WINDOW = 3
AT = (2000, 5000, 10_000)


def summary(curve: pd.DataFrame) -> dict[str, float]:
    """Success at :data:`AT`, the final window's success, crash and off-road rates, and
    the last α, of one run's curve."""
    at = curve.set_index("iteration")["success_rate"]
    out = {f"{i // 1000}k": float(at.get(i, float("nan"))) for i in AT}
    for metric, name in (
        ("success_rate", "final"),
        ("crash_rate", "crash"),
        ("off_road_rate", "off road"),
    ):
        out[name] = final_window(curve, WINDOW, metric)
    out["alpha"] = float(curve["ent_coef"].iloc[-1])
    return out


def table(scenario: str, auto: Path = AUTO, fixed: Path = FIXED) -> pd.DataFrame:
    """One row per (method, seed, α) for every seed both folders finished."""
    rows = []
    for curve in sorted(auto.glob(f"{scenario}/*/seed*/curve.csv")):
        method, seed = curve.parent.parent.name, curve.parent.name
        other = fixed / scenario / method / seed / "curve.csv"
        if not other.is_file():
            continue
        for label, path in (("0.2", other), ("auto", curve)):
            rows.append({"method": method, "seed": seed, "α": label, **summary(pd.read_csv(path))})
    return pd.DataFrame(rows)


def main() -> None:
    """Command line (module docstring)."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="intersection")
    a = ap.parse_args()
    t = table(a.scenario)
    if t.empty:
        raise SystemExit(f"no run of {a.scenario} in both {AUTO} and {FIXED}")
    fmt = {"float_format": lambda x: f"{x:.2f}", "index": False}
    print(t.to_string(**fmt))
    print()
    means = t.drop(columns="seed").groupby(["method", "α"], sort=False).mean().reset_index()
    means["seeds"] = t.groupby(["method", "α"], sort=False).size().to_numpy()
    print(means.to_string(**fmt))


if __name__ == "__main__":
    main()
