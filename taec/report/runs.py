"""Find the runs a params file asks for, load their curves, and say which are missing.

A *cell* is one scenario x method (a ``train`` cell) or one horizon x latent size (an
``ablation`` cell) over its seeds. Every seed's ``curve.csv`` (one row per evaluation:
``iteration``, ``wall_time_s``, ``success_rate``, ``road_completion``, ...) is read; a seed
whose directory or curve is absent is *missing*, and one whose last evaluation is short of
the cell's iteration budget is *partial*. Both are kept by name, never skipped silently.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path

import numpy as np
import pandas as pd

from taec.curves import final_window, seed_mean
from taec.layout import DataLayout
from taec.params import Params

__all__ = ["CellSpec", "CellRuns", "expected_cells", "load_cell", "seed_mean_curve"]

_CURVE_COLUMNS = ("iteration", "wall_time_s", "env_steps", "success_rate", "road_completion")


@dataclass(frozen=True)
class CellSpec:
    """Where one cell's seeds live and how far they should have run."""

    kind: str
    """``train`` or ``ablation``."""
    scenario: str
    method: str
    """The method (``taec`` for ablation cells)."""
    name: str
    """``{scenario}/{method}`` or ``T{T}_z{z}``."""
    run_dir: Path
    seeds: tuple[int, ...]
    iterations: int
    """The iteration budget every seed should reach."""
    horizon: int | None = None
    latent: int | None = None


@dataclass
class CellRuns:
    """The curves of one cell, by seed, and what is absent or short."""

    spec: CellSpec
    curves: dict[int, pd.DataFrame] = field(default_factory=dict)
    missing: list[int] = field(default_factory=list)
    """Seeds with no ``curve.csv``."""
    partial: dict[int, int] = field(default_factory=dict)
    """Seed -> its last evaluated iteration, for seeds short of the budget."""

    @property
    def covered_iterations(self) -> int:
        """The last iteration every loaded seed evaluated (0 when none loaded)."""
        return min((int(c["iteration"].iloc[-1]) for c in self.curves.values()), default=0)

    @cached_property
    def mean(self) -> pd.DataFrame:
        """:func:`seed_mean_curve` of this cell, computed once (the curves are loaded)."""
        return seed_mean_curve(self)

    def final_per_seed(self, window: int, metric: str = "success_rate") -> list[float]:
        """Each loaded seed's :func:`taec.curves.final_window` of ``metric``."""
        return [final_window(c, window, metric) for c in self.curves.values()]

    def learning_mean(self, budget: int | None = None) -> float:
        """Seed-mean success averaged over the evaluations after iteration 0 up to
        ``budget`` (default: :attr:`covered_iterations`), in [0, 1]: the area under the
        learning curve per iteration, i.e. how fast the cell learns. Iteration 0, the
        untrained policy, is left out. NaN when no seed loaded."""
        if not self.curves:
            return float("nan")
        m, end = self.mean, self.covered_iterations if budget is None else budget
        return float(m.loc[(m["iteration"] > 0) & (m["iteration"] <= end), "success_rate"].mean())

    def first_reaching(self, threshold: float) -> pd.Series | None:
        """The first row of :attr:`mean` whose success rate reaches ``threshold``, or None."""
        hit = self.mean[self.mean["success_rate"] >= threshold - 1e-9]
        return hit.iloc[0] if len(hit) else None

    def problems(self) -> list[str]:
        """One line per missing or partial seed, naming the run."""
        out = [f"{self.spec.kind} {self.spec.name} seed {s}: missing" for s in self.missing]
        out += [
            f"{self.spec.kind} {self.spec.name} seed {s}: partial, at iteration {it:,} of "
            f"{self.spec.iterations:,}"
            for s, it in sorted(self.partial.items())
        ]
        return out


def expected_cells(params: Params, data: Path) -> list[CellSpec]:
    """Every train and ablation cell ``params`` defines, with paths under ``data``."""
    layout = DataLayout(data)
    cells = [
        CellSpec(
            kind="train",
            scenario=s,
            method=m,
            name=f"{s}/{m}",
            run_dir=layout.runs(s, m),
            seeds=tuple(params.train.seeds),
            iterations=params.train.iterations,
        )
        for s in params.scenarios.names
        for m in params.methods.names
    ]
    ab = params.ablation
    cells += [
        CellSpec(
            kind="ablation",
            scenario=ab.scenario,
            method="taec",
            name=f"T{t}_z{z}",
            run_dir=layout.ablation(t, z),
            seeds=tuple(ab.seeds),
            iterations=ab.iterations,
            horizon=t,
            latent=z,
        )
        for t in ab.horizons
        for z in ab.latent_dims
    ]
    return cells


def load_cell(spec: CellSpec) -> CellRuns:
    """Read every seed's ``curve.csv`` of ``spec``; record missing and partial seeds.

    Raises:
        ValueError: a curve is empty, repeats an iteration or lacks a contract column (a
            corrupt run, not an absent one).
    """
    runs = CellRuns(spec)
    for seed in spec.seeds:
        path = spec.run_dir / f"seed{seed}" / "curve.csv"
        if not path.is_file():
            runs.missing.append(seed)
            continue
        curve = pd.read_csv(path)
        absent = [c for c in _CURVE_COLUMNS if c not in curve.columns]
        if absent or curve.empty or curve["iteration"].duplicated().any():
            raise ValueError(f"{path}: no rows, repeated iterations or no column(s) {absent}")
        curve = curve.sort_values("iteration", kind="stable").reset_index(drop=True)
        runs.curves[seed] = curve
        last = int(curve["iteration"].iloc[-1])
        if last < spec.iterations:
            runs.partial[seed] = last
    return runs


def seed_mean_curve(runs: CellRuns) -> pd.DataFrame:
    """Mean and std over the loaded seeds at the iterations every seed evaluated
    (:func:`taec.curves.seed_mean`, as the train stage's per-cell curve), with bands.

    Returns:
        One row per common evaluation: ``iteration``, ``wall_time_s`` (seed mean [s]),
        ``env_steps`` (seed mean simulator steps), ``success_rate``, ``road_completion``
        (seed means), their ``*_std`` (population std over seeds), their ``*_lo`` /
        ``*_hi`` (mean -/+ std, clipped to [0, 1]) and ``seeds`` (how many). Empty when
        no seed loaded.
    """
    rates = ("success_rate", "road_completion")
    m = seed_mean(runs.curves, ("wall_time_s", "env_steps", *rates), std_of=rates)
    if m.empty:
        return pd.DataFrame(columns=list(_CURVE_COLUMNS))
    out = m[["iteration", "wall_time_s", "env_steps"]].copy()
    for name in rates:
        mean, std = m[name].to_numpy(), m[f"{name}_std"].to_numpy()
        out[name] = mean
        out[f"{name}_std"] = std
        out[f"{name}_lo"] = np.clip(mean - std, 0.0, 1.0)
        out[f"{name}_hi"] = np.clip(mean + std, 0.0, 1.0)
    out["seeds"] = m["seeds"]
    return out
