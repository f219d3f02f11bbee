"""Kill rate per module of the last ``mutmut run`` (``make mutate``), and its survivors.

    python scripts/mutation_report.py [--out docs/measured/mutation]

Reads ``mutmut results --all true`` (mutmut's own record in ``mutants/``), prints one row
per module: mutants, killed (including timeouts: the test run never ended), survived,
"no tests" (no selected test reaches the mutated function) and the kill rate over all
mutants checked. Writes ``mutation.csv`` and ``survivors.txt`` to ``--out``.
"""

from __future__ import annotations

import argparse
import re
import subprocess
import sys
from collections import Counter
from pathlib import Path

_ROW = re.compile(r"^\s*(?P<name>\S+)__mutmut_\d+: (?P<status>.+?)\s*$")
_KILLED = {"killed", "timeout"}


def module_of(mutant: str) -> str:
    """``taec.envs.reward.x_reward_terms`` or ``taec.kinematics.xǁBicycleǁf`` -> module."""
    return re.sub(r"\.x[_ǁ].*$", "", mutant)


def main() -> int:
    """Print the table; write mutation.csv and survivors.txt."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("docs/measured/mutation"))
    args = ap.parse_args()
    mutmut = Path(sys.executable).with_name("mutmut")
    text = subprocess.run(
        [str(mutmut), "results", "--all", "true"], capture_output=True, text=True, check=True
    ).stdout
    counts: dict[str, Counter[str]] = {}
    survivors: list[str] = []
    for line in text.splitlines():
        m = _ROW.match(line)
        if m is None:
            continue
        module, status = module_of(m["name"]), m["status"]
        counts.setdefault(module, Counter())[status] += 1
        if status == "survived":
            survivors.append(line.strip().split(":")[0])
    rows = ["module,mutants,killed,survived,no_tests,not_checked,kill_rate"]
    print(f"{'module':<26} {'mutants':>7} {'killed':>6} {'surv.':>5} {'no test':>7} {'rate':>6}")
    total = Counter()
    for module in sorted(counts):
        c = counts[module]
        total.update(c)
        killed = sum(c[s] for s in _KILLED)
        checked = killed + c["survived"] + c["no tests"]
        rate = killed / checked if checked else float("nan")
        n = sum(c.values())
        print(f"{module:<26} {n:>7} {killed:>6} {c['survived']:>5} {c['no tests']:>7} {rate:>6.1%}")
        rows.append(
            f"{module},{n},{killed},{c['survived']},{c['no tests']},{c['not checked']},{rate:.4f}"
        )
    killed = sum(total[s] for s in _KILLED)
    checked = killed + total["survived"] + total["no tests"]
    print(f"{'all':<26} {sum(total.values()):>7} {killed:>6} {total['survived']:>5}"
          f" {total['no tests']:>7} {killed / max(checked, 1):>6.1%}")  # fmt: skip
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "mutation.csv").write_text("\n".join(rows) + "\n")
    (args.out / "survivors.txt").write_text("\n".join(survivors) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
