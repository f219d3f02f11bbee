"""The paper's headline claims (REFERENCE §1), each checked against the measured runs.

Every claim gets a verdict and the figure it rests on:

* ``reproduced``: the measurement agrees with the paper;
* ``partly``: it agrees in direction but misses the paper's number or budget;
* ``not reproduced``: the runs contradict it;
* ``untested``: the runs are missing or too short to say either way (e.g. the quick
  profile's 500 iterations against a claim about 10k).

Claims about where methods *converge* are judged only on runs that every seed took to at
least ``CONVERGED_ITERATIONS``; below that a method that has not learnt yet would look
like one that never learns. Claims that bound a curve can be refuted sooner: "SAC and
PPO stay below 50 %" by either method passing 50 %, "Flat TaEc-RL is near 0 %" by its
seed-mean success passing 50 %. The ablation's claims are about how fast a setting
learns: they are judged on the mean of its learning curve over the budget, from the paper's
10k on (:func:`_ablation`). The thresholds below are the paper's, not parameters.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import pandas as pd

from taec.report.runs import CellRuns

__all__ = ["Claim", "Verdict", "check_claims", "VERDICTS", "CONVERGED_ITERATIONS"]

CONVERGED_ITERATIONS = 20_000
"""Runs shorter than this are not judged on claims about convergence (twice the 10k at
which the paper's TaEc-RL passes 90 %)."""

VERDICTS = ("reproduced", "partly", "not reproduced", "untested")

# Paper, Sec. IV: TaEc-RL passes these success rates by about 10k iterations ...
_EARLY = {"highway": 0.9, "intersection": 0.9, "roundabout": 0.6}
_EARLY_BY = 10_000
# ... and converges to about these.
_CONVERGED = {"highway": 1.0, "intersection": 1.0, "roundabout": 0.8}

_EPS = 1e-9
"""Rates are averaged in floating point (three 10 % evaluations average to 0.10000000000000002)
and thresholds are differences of decimals (0.9 - 0.3 = 0.6000000000000001): a bound is
met when it is met to within this, so that a rate shown as 60 % passes a 60 % bar."""


def _at_least(x: float, bound: float) -> bool:
    return x >= bound - _EPS


def _at_most(x: float, bound: float) -> bool:
    return x <= bound + _EPS


@dataclass(frozen=True)
class Verdict:
    """One claim's outcome."""

    claim: str
    """The paper's statement, in short."""
    paper: str
    """The paper's figure."""
    measured: str
    """What we measured, with the numbers."""
    verdict: str
    """One of :data:`VERDICTS`."""


Claim = Callable[[dict[tuple[str, str], CellRuns], int], list[Verdict]]


def _final(runs: CellRuns, window: int) -> float:
    """Seed-mean of each seed's mean over its last ``window`` evaluations."""
    return float(np.mean(runs.final_per_seed(window)))


def _first_reach(runs: CellRuns, threshold: float) -> int | None:
    hit = runs.first_reaching(threshold)
    return None if hit is None else int(hit["iteration"])


def _seeds(runs: CellRuns) -> str:
    n = len(runs.curves)
    return f"{n} seed" if n == 1 else f"{n} seeds"


def _its(iteration: int | None) -> str:
    return "never" if iteration is None else f"at {iteration:,}"


def _best(runs: CellRuns) -> float:
    return float(runs.mean["success_rate"].max())


def _oscillation(runs: CellRuns) -> float:
    """Mean |change| of the seed-mean success between evaluations, second half of the run."""
    s = runs.mean["success_rate"].to_numpy()
    half = s[len(s) // 2 :]
    return float(np.abs(np.diff(half)).mean()) if len(half) > 1 else 0.0


def _loaded(cells: dict[tuple[str, str], CellRuns], scenario: str, method: str) -> CellRuns | None:
    """The cell of ``scenario`` x ``method`` if at least one of its seeds loaded."""
    cell = cells.get((scenario, method))
    return cell if cell is not None and cell.curves else None


def _early_success(cells: dict[tuple[str, str], CellRuns], window: int) -> list[Verdict]:
    out = []
    for scenario, target in _EARLY.items():
        label = f"{scenario}: TaEc-RL passes {target:.0%} success by ~{_EARLY_BY:,} iterations"
        paper = f">= {target:.0%} by ~{_EARLY_BY // 1000}k"
        if (cell := _loaded(cells, scenario, "taec")) is None:
            out.append(Verdict(label, paper, "no runs", "untested"))
            continue
        at = _first_reach(cell, target)
        covered = cell.covered_iterations
        if at is not None and at <= _EARLY_BY:
            v, m = "reproduced", f"reached {target:.0%} at {at:,} iterations"
        elif at is not None:
            v, m = "partly", f"reached {target:.0%} at {at:,} iterations, later than {_EARLY_BY:,}"
        elif covered < _EARLY_BY:
            v, m = "untested", f"best {_best(cell):.0%} in runs that end at {covered:,} iterations"
        else:
            v = "partly" if _at_least(_best(cell), target - 0.3) else "not reproduced"
            m = f"never reached {target:.0%} in {covered:,} iterations (best {_best(cell):.0%})"
        out.append(Verdict(label, paper, f"{m} [{_seeds(cell)}]", v))
    return out


def _converged_success(cells: dict[tuple[str, str], CellRuns], window: int) -> list[Verdict]:
    out = []
    for scenario, target in _CONVERGED.items():
        label = f"{scenario}: TaEc-RL converges to ~{target:.0%} success"
        if (cell := _loaded(cells, scenario, "taec")) is None:
            out.append(Verdict(label, f"~{target:.0%}", "no runs", "untested"))
            continue
        final, covered = _final(cell, window), cell.covered_iterations
        m = f"final {final:.0%} at {covered:,} iterations [{_seeds(cell)}]"
        if covered < CONVERGED_ITERATIONS:
            v = "untested"
            m += f" (< {CONVERGED_ITERATIONS:,}: not converged)"
        elif _at_least(final, target - 0.1):
            v = "reproduced"
        elif _at_least(final, target - 0.3):
            v = "partly"
        else:
            v = "not reproduced"
        out.append(Verdict(label, f"~{target:.0%}", m, v))
    return out


def _sac_constant(cells: dict[tuple[str, str], CellRuns], window: int) -> list[Verdict]:
    out = []
    for scenario, target in _EARLY.items():
        label = f"{scenario}: SAC-constant close at convergence, several times slower, oscillates"
        paper = "close final; several x the iterations"
        taec, sacc = _loaded(cells, scenario, "taec"), _loaded(cells, scenario, "sac_constant")
        if taec is None or sacc is None:
            out.append(Verdict(label, paper, "no runs", "untested"))
            continue
        covered = min(taec.covered_iterations, sacc.covered_iterations)
        ft, fs = _final(taec, window), _final(sacc, window)
        at_t, at_s = _first_reach(taec, target), _first_reach(sacc, target)
        ot, os_ = _oscillation(taec), _oscillation(sacc)
        speed = (
            f"{target:.0%} at {at_s:,} vs {at_t:,} iterations"
            if at_t is not None and at_s is not None
            else f"{target:.0%}: TaEc-RL {_its(at_t)}, SAC-constant {_its(at_s)}"
        )
        m = (
            f"final {fs:.0%} vs TaEc-RL {ft:.0%}; {speed}; oscillation {os_:.2f} vs {ot:.2f}"
            f" ({covered:,} iterations)"
        )
        if covered < CONVERGED_ITERATIONS:
            out.append(Verdict(label, paper, m + f" (< {CONVERGED_ITERATIONS:,})", "untested"))
            continue
        close = _at_most(abs(fs - ft), 0.15)
        slower = at_t is not None and (at_s is None or at_s >= 2 * at_t)
        wobblier = os_ > ot + _EPS
        hits = sum((close, slower, wobblier))
        v = "reproduced" if hits == 3 else "partly" if hits else "not reproduced"
        out.append(Verdict(label, paper, m, v))
    return out


def _flat_worst(cells: dict[tuple[str, str], CellRuns], window: int) -> list[Verdict]:
    out = []
    for scenario in ("highway", "roundabout"):
        label = f"{scenario}: Flat TaEc-RL is the worst method, near 0% success"
        if (flat := _loaded(cells, scenario, "flat_taec")) is None:
            out.append(Verdict(label, "~0%, worst", "no runs", "untested"))
            continue
        others = {m: _final(c, window) for (s, m), c in cells.items() if s == scenario and c.curves}
        final = others.pop("flat_taec")
        worst = all(_at_most(final, f) for f in others.values())
        rivals = ", ".join(f"{k} {f:.0%}" for k, f in sorted(others.items())) or "none run"
        m = f"final {final:.0%} at {flat.covered_iterations:,} iterations; others {rivals}"
        best = _best(flat)
        if flat.covered_iterations < CONVERGED_ITERATIONS:
            # too short to judge where it ends, but a seed-mean curve that has passed
            # 50 % was never "near 0 %": that refutes the claim at any budget
            v = "not reproduced" if _at_least(best, 0.5) else "untested"
            m += f"; best {best:.0%}" if v == "not reproduced" else ""
        elif _at_most(final, 0.1) and worst:
            v = "reproduced"
        elif _at_most(final, 0.1) or worst:
            v = "partly"
        else:
            v = "not reproduced"
        out.append(Verdict(label, "~0%, worst", m, v))
    return out


def _raw_below_half(cells: dict[tuple[str, str], CellRuns], window: int) -> list[Verdict]:
    """A "stays below" claim is contradicted at any budget, and by either method alone:
    one of SAC and PPO past 50 % refutes it even while the other has no runs."""
    out = []
    for scenario in _EARLY:
        label = f"{scenario}: SAC and PPO on raw controls stay below 50% success"
        found = {m: _loaded(cells, scenario, m) for m in ("sac", "ppo")}
        loaded = {m: c for m, c in found.items() if c is not None}
        absent = ", ".join(m for m in found if m not in loaded)
        best = {m: _best(c) for m, c in loaded.items()}
        above = any(_at_least(b, 0.5) for b in best.values())
        if not above and absent:
            out.append(Verdict(label, "< 50%", f"no runs of {absent}", "untested"))
            continue
        covered = min(c.covered_iterations for c in loaded.values())
        m = ", ".join(f"{k} best {b:.0%}" for k, b in best.items())
        m += (f"; no runs of {absent}" if absent else "") + f" ({covered:,} iterations)"
        if above:
            v = "not reproduced"
        elif covered < CONVERGED_ITERATIONS:
            v = "untested"
        else:
            v = "reproduced"
        out.append(Verdict(label, "< 50%", m, v))
    return out


# Paper, Sec. IV-D: the ablation grid on the highway. Settings a campaign adds (z = 3, the
# authors' final latent) are shown in the report's tables but are not the claims' rivals.
_ABLATION_GRID = tuple((t, z) for t in (1, 10, 20) for z in (2, 5, 10))
_TIE = 0.05
"""Learning-curve means closer than this are a tie. A setting's mean pools about 600
episodes (3 seeds x 10 evaluations x 20 episodes): its binomial standard error is at most
0.02, and that of a difference of two settings 0.03, so a tie spans about 1.7 of those."""


def _needed_latent(row: dict[int, float]) -> int:
    """The smallest latent within :data:`_TIE` of its horizon's best: what the horizon needs."""
    best = max(row.values())
    return min(z for z, f in row.items() if _at_least(f, best - _TIE))


def _graded(gap: float, full: float, part: float) -> str:
    """``reproduced`` from a gap of ``full`` up, ``partly`` from ``part``, else not."""
    return (
        "reproduced"
        if _at_least(gap, full)
        else "partly"
        if _at_least(gap, part)
        else "not reproduced"
    )


def _ablation(ablation: dict[tuple[int, int], CellRuns]) -> list[Verdict]:
    """The ablation's claims are about learning speed, so they are judged on each setting's
    learning-curve mean (:meth:`CellRuns.learning_mean`) over the budget every setting covered, once
    that is at least the paper's 10k, on the paper's 3 x 3 grid only. Where the whole grid
    is within :data:`_TIE` the scenario cannot rank the settings: "best" and "larger
    latents" are then untested, while "T = 1 learns poorly" is refuted (it learnt as well).
    "Best" is reproduced only when T10 z5 is ahead of every other setting by more than a
    tie; tied at the top, or up to 15 points behind the best, it is partly."""
    labels = (
        ("ablation: T = 10, z = 5 is the best setting", "best"),
        ("ablation: a horizon of 1 learns poorly", "poor"),
        ("ablation: longer horizons need larger latents", "z grows with T"),
    )
    loaded = {k: ablation[k] for k in _ABLATION_GRID if k in ablation and ablation[k].curves}
    if absent := [k for k in _ABLATION_GRID if k not in loaded]:
        m = "no runs" if not loaded else "not run: " + ", ".join(f"T{t} z{z}" for t, z in absent)
        return [Verdict(label, paper, m, "untested") for label, paper in labels]
    covered = min(c.covered_iterations for c in loaded.values())
    counts = sorted({len(c.curves) for c in loaded.values()})
    seeds = f"{counts[0]}" if len(counts) == 1 else f"{counts[0]}-{counts[-1]}"
    seeds += " seed" if counts[-1] == 1 else " seeds"
    at = f" (mean success over the evaluations to {covered:,} iterations) [{seeds}]"
    area = {k: c.learning_mean(covered) for k, c in loaded.items()}
    ranked = max(area.values()) - min(area.values()) > _TIE + _EPS
    unranked = "" if ranked else "; every setting within 5 points: the scenario does not rank them"

    main = area[(10, 5)]
    best_other = max(f for k, f in area.items() if k != (10, 5))
    # "the best" is a ranking: tied at the top (within a tie of another setting, above or
    # below) it is only partly shown, however many settings share the top
    tied = [k for k, f in area.items() if k != (10, 5) and abs(f - main) <= _TIE + _EPS]
    plural = "s" * (len(tied) != 1)
    top = f"; T10 z5 ties {len(tied)} other setting{plural}" if tied and ranked else ""
    gap = main - best_other
    if not ranked:
        best_verdict = "untested"
    elif not tied and gap > 0:  # ahead of every other setting by more than a tie
        best_verdict = "reproduced"
    else:
        best_verdict = "partly" if _at_least(gap, -0.15) else "not reproduced"
    best = (
        ", ".join(f"T{t} z{z} {f:.0%}" for (t, z), f in area.items()) + at + unranked + top,
        best_verdict,
    )
    t1 = max(f for (t, _), f in area.items() if t == 1)
    longer = max(f for (t, _), f in area.items() if t > 1)
    poor = (f"best T1 {t1:.0%} vs best T>1 {longer:.0%}" + at, _graded(longer - t1, 0.1, _TIE))

    horizons = sorted({t for t, _ in area})
    needed = [_needed_latent({z: f for (h, z), f in area.items() if h == t}) for t in horizons]
    rising = all(a <= b for a, b in zip(needed, needed[1:], strict=False))
    grows = needed[-1] > needed[0]
    v = "reproduced" if rising and grows else "partly" if grows else "not reproduced"
    latents = (
        "latent each horizon needs (smallest within 5 points of its best): "
        + ", ".join(f"T{t} z{z}" for t, z in zip(horizons, needed, strict=True))
        + at
        + unranked,
        v if ranked else "untested",
    )
    short = covered < _EARLY_BY  # too short for the paper's "learns" budget: figures only
    return [
        Verdict(
            label, paper, m + (f" (< {_EARLY_BY:,})" if short else ""), "untested" if short else v
        )
        for (label, paper), (m, v) in zip(labels, (best, poor, latents), strict=True)
    ]


_TRAIN_CLAIMS: Sequence[Claim] = (
    _early_success,
    _converged_success,
    _sac_constant,
    _flat_worst,
    _raw_below_half,
)


def check_claims(
    train: Sequence[CellRuns], ablation: Sequence[CellRuns], window: int
) -> pd.DataFrame:
    """Every headline claim's verdict.

    Args:
        train: the train cells (any subset of scenarios x methods).
        ablation: the ablation cells.
        window: evaluations averaged for "final" figures.

    Returns:
        Rows ``claim, paper, measured, verdict`` in the paper's order.
    """
    by_cell = {(c.spec.scenario, c.spec.method): c for c in train}
    by_setting = {(c.spec.horizon or 0, c.spec.latent or 0): c for c in ablation}
    verdicts = [v for claim in _TRAIN_CLAIMS for v in claim(by_cell, window)]
    verdicts += _ablation(by_setting)
    return pd.DataFrame([v.__dict__ for v in verdicts])
