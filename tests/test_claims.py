"""The paper's claims (taec/report/claims.py), one hand-computed case per branch.

Every expected string and verdict below is worked out by hand from the curves written
next to it (seed means, last-3 windows, first crossings), not read from the code. The
claims are what the report's verdict table says about the paper, so a flipped threshold
or a swapped pair of methods here would publish a wrong verdict.
"""

from __future__ import annotations

from pathlib import Path

import pandas as pd
import pytest

from taec.report.claims import VERDICTS, check_claims
from taec.report.runs import CellRuns, CellSpec

WINDOW = 3


def _frame(success: list[float], its: list[int]) -> pd.DataFrame:
    return pd.DataFrame(
        {
            "iteration": its,
            "wall_time_s": [2.0 * i for i in its],
            "env_steps": [10 * i for i in its],
            "success_rate": success,
            "road_completion": [min(1.0, s + 0.1) for s in success],
        }
    )


def _train(
    scenario: str,
    method: str,
    seeds: list[list[float]],
    every: int = 5000,
    its: list[int] | None = None,
) -> CellRuns:
    """A train cell: seed ``k`` has success ``seeds[k]`` at ``its`` (default: every ``every``)."""
    its = its or [i * every for i in range(len(seeds[0]))]
    spec = CellSpec(
        "train",
        scenario,
        method,
        f"{scenario}/{method}",
        Path("."),
        tuple(range(len(seeds))),
        its[-1],
    )
    return CellRuns(spec, curves={k: _frame(s, its) for k, s in enumerate(seeds)})


def _ablation(horizon: int, latent: int, success: list[float], every: int = 5000) -> CellRuns:
    its = [i * every for i in range(len(success))]
    spec = CellSpec(
        "ablation",
        "highway",
        "taec",
        f"T{horizon}_z{latent}",
        Path("."),
        (0,),
        its[-1],
        horizon,
        latent,
    )
    return CellRuns(spec, curves={0: _frame(success, its)})


def _empty(scenario: str, method: str) -> CellRuns:
    """A cell every seed of which is missing (no curves loaded)."""
    spec = CellSpec("train", scenario, method, f"{scenario}/{method}", Path("."), (0,), 10_000)
    return CellRuns(spec, missing=[0])


def _rows(
    train: list[CellRuns], ablation: list[CellRuns] | None = None
) -> dict[str, tuple[str, str]]:
    """claim -> (measured, verdict)."""
    df = check_claims(train, ablation or [], WINDOW)
    return {r.claim: (r.measured, r.verdict) for r in df.itertuples()}


EARLY = {
    s: f"{s}: TaEc-RL passes {p}% success by ~10,000 iterations"
    for s, p in (("highway", 90), ("intersection", 90), ("roundabout", 60))
}
CONVERGED = {
    s: f"{s}: TaEc-RL converges to ~{p}% success"
    for s, p in (("highway", 100), ("intersection", 100), ("roundabout", 80))
}
SACC = {
    s: f"{s}: SAC-constant close at convergence, several times slower, oscillates"
    for s in ("highway", "intersection", "roundabout")
}
FLAT = {
    s: f"{s}: Flat TaEc-RL is the worst method, near 0% success" for s in ("highway", "roundabout")
}
RAW = {
    s: f"{s}: SAC and PPO on raw controls stay below 50% success"
    for s in ("highway", "intersection", "roundabout")
}
ABL_BEST = "ablation: T = 10, z = 5 is the best setting"
ABL_T1 = "ablation: a horizon of 1 learns poorly"
ABL_Z = "ablation: longer horizons need larger latents"


def test_no_runs_gives_every_claim_untested_in_the_papers_order() -> None:
    df = check_claims([], [], WINDOW)
    assert list(df.columns) == ["claim", "paper", "measured", "verdict"]
    assert list(df["claim"]) == [
        *EARLY.values(),
        *CONVERGED.values(),
        *SACC.values(),
        *FLAT.values(),
        *RAW.values(),
        ABL_BEST,
        ABL_T1,
        ABL_Z,
    ]
    assert set(df["verdict"]) == {"untested"}
    assert list(df["paper"]) == [
        ">= 90% by ~10k",
        ">= 90% by ~10k",
        ">= 60% by ~10k",
        "~100%",
        "~100%",
        "~80%",
        *["close final; several x the iterations"] * 3,
        "~0%, worst",
        "~0%, worst",
        "< 50%",
        "< 50%",
        "< 50%",
        "best",
        "poor",
        "z grows with T",
    ]
    assert list(df["measured"]) == [
        *["no runs"] * 11,
        *["no runs of sac, ppo"] * 3,
        *["no runs"] * 3,
    ]


def test_a_cell_whose_seeds_are_all_missing_counts_as_no_runs() -> None:
    rows = _rows(
        [
            _empty("highway", "taec"),
            _empty("highway", "sac_constant"),
            _empty("highway", "flat_taec"),
        ]
    )
    assert rows[EARLY["highway"]] == ("no runs", "untested")
    assert rows[CONVERGED["highway"]] == ("no runs", "untested")
    assert rows[SACC["highway"]] == ("no runs", "untested")
    assert rows[FLAT["highway"]] == ("no runs", "untested")


def test_early_success_branches() -> None:
    rows = _rows(
        [
            # the seed mean reaches 90 % at exactly 10,000: on time
            _train("highway", "taec", [[0.0, 0.5, 0.9]]),
            # seed means 0, 0.5, 0.9 at 0 / 10,000 / 11,000: late
            _train(
                "intersection", "taec", [[0.0, 0.5, 1.0], [0.0, 0.5, 0.8]], its=[0, 10_000, 11_000]
            ),
            # below 60 % in a run that stops at 9,000: too short to judge
            _train("roundabout", "taec", [[0.0, 0.25, 0.5]], its=[0, 4500, 9000]),
        ]
    )
    assert rows[EARLY["highway"]] == ("reached 90% at 10,000 iterations [1 seed]", "reproduced")
    assert rows[EARLY["intersection"]] == (
        "reached 90% at 11,000 iterations, later than 10,000 [2 seeds]",
        "partly",
    )
    assert rows[EARLY["roundabout"]] == (
        "best 50% in runs that end at 9,000 iterations [1 seed]",
        "untested",
    )


@pytest.mark.parametrize(
    ("best", "shown", "verdict"),
    [
        (0.65, "65%", "partly"),  # within 30 points of 90 %
        (0.6, "60%", "partly"),  # exactly 30 points short (0.9 - 0.3 > 0.6 in floats) counts
        (0.55, "55%", "not reproduced"),
    ],
)
def test_early_success_never_reached_is_judged_by_the_best_rate(
    best: float, shown: str, verdict: str
) -> None:
    # 10,000 iterations covered (not short), 90 % never reached
    rows = _rows([_train("highway", "taec", [[0.0, best, 0.5]])])
    assert rows[EARLY["highway"]] == (
        f"never reached 90% in 10,000 iterations (best {shown}) [1 seed]",
        verdict,
    )


def test_early_success_uses_the_seed_mean_not_the_best_seed() -> None:
    # one seed at 100 % from 5,000 on, the other at 0 %: the mean never passes 50 %
    rows = _rows([_train("highway", "taec", [[0.0, 1.0, 1.0], [0.0, 0.0, 0.0]])])
    assert rows[EARLY["highway"]] == (
        "never reached 90% in 10,000 iterations (best 50%) [2 seeds]",
        "not reproduced",
    )


def test_converged_success_branches() -> None:
    rows = _rows(
        [
            # last 3 evaluations 0.95 each: within 10 points of 100 %
            _train("highway", "taec", [[0.0, 0.2, 0.95, 0.95, 0.95]]),
            # last 3: 0.7, 0.8, 0.9 -> 80 %, within 30 points
            _train("intersection", "taec", [[0.0, 0.0, 0.7, 0.8, 0.9]]),
            # last 3: 0.4 -> more than 30 points short of 80 %
            _train("roundabout", "taec", [[0.0, 0.9, 0.4, 0.4, 0.4]]),
        ]
    )
    assert rows[CONVERGED["highway"]] == ("final 95% at 20,000 iterations [1 seed]", "reproduced")
    assert rows[CONVERGED["intersection"]] == ("final 80% at 20,000 iterations [1 seed]", "partly")
    assert rows[CONVERGED["roundabout"]] == (
        "final 40% at 20,000 iterations [1 seed]",
        "not reproduced",
    )


def test_converged_success_roundabout_thresholds_and_short_runs() -> None:
    rows = _rows(
        [
            _train("roundabout", "taec", [[0.0, 0.75, 0.75, 0.75, 0.75]]),  # >= 80 - 10
            _train("intersection", "taec", [[0.0, 0.0, 0.4, 0.5, 0.6]]),  # 50 % < 100 - 30
            # 2 seeds ending at 19,000: not converged, whatever the rate
            _train("highway", "taec", [[0.0, 1.0, 1.0], [0.0, 1.0, 0.0]], its=[0, 10_000, 19_000]),
        ]
    )
    assert rows[CONVERGED["roundabout"]] == (
        "final 75% at 20,000 iterations [1 seed]",
        "reproduced",
    )
    assert rows[CONVERGED["intersection"]] == (
        "final 50% at 20,000 iterations [1 seed]",
        "not reproduced",
    )
    # seed finals: mean(0, 1, 1) = 2/3 and mean(0, 1, 0) = 1/3 -> 50 %
    assert rows[CONVERGED["highway"]] == (
        "final 50% at 19,000 iterations [2 seeds] (< 20,000: not converged)",
        "untested",
    )


def test_sac_constant_all_three_signs_and_none() -> None:
    rows = _rows(
        [
            # highway: close (77 vs 90), twice as slow (10k vs 5k), wobblier (0.40 vs 0)
            _train("highway", "taec", [[0.0, 0.9, 0.9, 0.9, 0.9]]),
            _train("highway", "sac_constant", [[0.0, 0.5, 0.9, 0.5, 0.9]]),
            # intersection: the same curve: close only
            _train("intersection", "taec", [[0.0, 0.9, 0.9, 0.9, 0.9]]),
            _train("intersection", "sac_constant", [[0.0, 0.9, 0.9, 0.9, 0.9]]),
            # roundabout: TaEc-RL never reaches 60 % (not slower), far apart, neither wobbles
            _train("roundabout", "taec", [[0.0, 0.2, 0.2, 0.2, 0.2]]),
            _train("roundabout", "sac_constant", [[0.0, 0.6, 1.0, 1.0, 1.0]]),
        ]
    )
    assert rows[SACC["highway"]] == (
        "final 77% vs TaEc-RL 90%; 90% at 10,000 vs 5,000 iterations; oscillation 0.40 vs 0.00"
        " (20,000 iterations)",
        "reproduced",
    )
    assert rows[SACC["intersection"]] == (
        "final 90% vs TaEc-RL 90%; 90% at 5,000 vs 5,000 iterations; oscillation 0.00 vs 0.00"
        " (20,000 iterations)",
        "partly",
    )
    assert rows[SACC["roundabout"]] == (
        "final 100% vs TaEc-RL 20%; 60%: TaEc-RL never, SAC-constant at 5,000; oscillation"
        " 0.00 vs 0.00 (20,000 iterations)",
        "not reproduced",
    )


def test_sac_constant_that_never_arrives_is_slower_and_the_margins_are_inclusive() -> None:
    rows = _rows(
        [
            # SAC-constant never reaches 90 %: slower; it wobbles (0.1 vs 0); finals 90 vs 27
            _train("highway", "taec", [[0.0, 0.9, 0.9, 0.9, 0.9]]),
            _train("highway", "sac_constant", [[0.0, 0.2, 0.3, 0.2, 0.3]]),
            # finals 25 % and 10 %: exactly 15 points apart counts as close; both never
            # reach 60 %, so not slower; equal oscillations, so not wobblier
            _train("roundabout", "taec", [[0.0, 0.25, 0.25, 0.25, 0.25]]),
            _train("roundabout", "sac_constant", [[0.0, 0.1, 0.1, 0.1, 0.1]]),
        ]
    )
    assert rows[SACC["highway"]] == (
        "final 27% vs TaEc-RL 90%; 90%: TaEc-RL at 5,000, SAC-constant never; oscillation"
        " 0.10 vs 0.00 (20,000 iterations)",
        "partly",
    )
    assert rows[SACC["roundabout"]][1] == "partly"


def test_sac_constant_short_runs_are_untested_with_the_figures() -> None:
    rows = _rows(
        [
            _train("highway", "taec", [[0.0, 0.9, 0.9, 0.9, 0.9]]),  # 20,000
            _train("highway", "sac_constant", [[0.0, 0.5, 0.9]]),  # 10,000: the shorter counts
        ]
    )
    assert rows[SACC["highway"]] == (
        "final 47% vs TaEc-RL 90%; 90% at 10,000 vs 5,000 iterations; oscillation 0.40 vs 0.00"
        " (10,000 iterations) (< 20,000)",
        "untested",
    )


def test_flat_worst_branches_compare_within_the_scenario_only() -> None:
    rows = _rows(
        [
            # highway: flat at 0 %, every other method higher
            _train("highway", "flat_taec", [[0.5, 0.0, 0.0, 0.0, 0.0]]),
            _train("highway", "taec", [[0.0, 0.9, 0.9, 0.9, 0.9]]),
            _train("highway", "sac", [[0.0, 0.1, 0.1, 0.1, 0.1]]),
            # roundabout: flat at 30 % is the worst here (taec 50 %) though highway's flat is 0 %
            _train("roundabout", "flat_taec", [[0.0, 0.3, 0.3, 0.3, 0.3]]),
            _train("roundabout", "taec", [[0.0, 0.5, 0.5, 0.5, 0.5]]),
            _empty("roundabout", "ppo"),  # no curves: not a rival
        ]
    )
    assert rows[FLAT["highway"]] == (
        "final 0% at 20,000 iterations; others sac 10%, taec 90%",
        "reproduced",
    )
    assert rows[FLAT["roundabout"]] == ("final 30% at 20,000 iterations; others taec 50%", "partly")


def test_flat_worst_near_zero_but_beaten_and_neither() -> None:
    rows = _rows(
        [
            # highway: flat 5 %, but SAC 0 %: near zero, not the worst
            _train("highway", "flat_taec", [[0.0, 0.05, 0.05, 0.05, 0.05]]),
            _train("highway", "sac", [[0.0, 0.0, 0.0, 0.0, 0.0]]),
            # roundabout: flat 60 % over taec 20 %
            _train("roundabout", "flat_taec", [[0.0, 0.6, 0.6, 0.6, 0.6]]),
            _train("roundabout", "taec", [[0.0, 0.2, 0.2, 0.2, 0.2]]),
        ]
    )
    assert rows[FLAT["highway"]] == ("final 5% at 20,000 iterations; others sac 0%", "partly")
    assert rows[FLAT["roundabout"]] == (
        "final 60% at 20,000 iterations; others taec 20%",
        "not reproduced",
    )


def test_flat_worst_is_untested_below_the_convergence_budget() -> None:
    rows = _rows(
        [
            _train("highway", "flat_taec", [[0.0, 0.0, 0.0]], its=[0, 10_000, 19_000]),
            _train("highway", "taec", [[0.0, 0.9, 0.9]], its=[0, 10_000, 19_000]),
        ]
    )
    assert rows[FLAT["highway"]] == ("final 0% at 19,000 iterations; others taec 60%", "untested")


def test_flat_past_half_is_not_near_zero_at_any_budget() -> None:
    rows = _rows(
        [
            # highway, to 7,500: seed means 0, 25, 50, 50 % (passed 50 %); finals 33 and 50 %
            _train(
                "highway", "flat_taec", [[0.0, 0.0, 0.5, 0.5], [0.0, 0.5, 0.5, 0.5]], every=2500
            ),
            _train("highway", "taec", [[0.0, 1.0, 1.0, 1.0]], every=2500),
            # roundabout: 45 % at best (seed means 0, 45, 40 %; finals 27 and 30 %), too short
            _train("roundabout", "flat_taec", [[0.0, 0.4, 0.4], [0.0, 0.5, 0.4]], every=5000),
        ]
    )
    assert rows[FLAT["highway"]] == (
        "final 42% at 7,500 iterations; others taec 100%; best 50%",
        "not reproduced",
    )
    assert rows[FLAT["roundabout"]] == (
        "final 28% at 10,000 iterations; others none run",
        "untested",
    )


def test_raw_below_half_branches() -> None:
    rows = _rows(
        [
            # highway, 20,000: the best seed-mean evaluations are 40 % and 45 %
            _train("highway", "sac", [[0.0, 0.4, 0.2, 0.1, 0.0]]),
            _train("highway", "ppo", [[0.0, 0.1, 0.45, 0.3, 0.3]]),
            # intersection, only 5,000 iterations, but SAC touched 50 %: contradicted anyway
            _train("intersection", "sac", [[0.0, 0.5]]),
            _train("intersection", "ppo", [[0.0, 0.0]]),
            # roundabout: no PPO
            _train("roundabout", "sac", [[0.0, 0.1]]),
        ]
    )
    assert rows[RAW["highway"]] == ("sac best 40%, ppo best 45% (20,000 iterations)", "reproduced")
    assert rows[RAW["intersection"]] == (
        "sac best 50%, ppo best 0% (5,000 iterations)",
        "not reproduced",
    )
    assert rows[RAW["roundabout"]] == ("no runs of ppo", "untested")


def test_raw_below_half_is_refuted_by_either_method_alone() -> None:
    rows = _rows(
        [
            # highway: SAC's seed means reach 50 % (0.4 and 0.6 at 5,000); no PPO runs yet
            _train("highway", "sac", [[0.0, 0.4, 0.3], [0.0, 0.6, 0.5]]),
            # intersection: PPO alone, 45 % at best: untested
            _train("intersection", "ppo", [[0.0, 0.45]]),
        ]
    )
    assert rows[RAW["highway"]] == (
        "sac best 50%; no runs of ppo (10,000 iterations)",
        "not reproduced",
    )
    assert rows[RAW["intersection"]] == ("no runs of sac", "untested")


def test_raw_below_half_short_and_low_is_untested() -> None:
    rows = _rows(
        [
            _train("highway", "sac", [[0.0, 0.4, 0.2]], its=[0, 10_000, 19_000]),
            _train("highway", "ppo", [[0.0, 0.1, 0.3, 0.3, 0.3]]),
        ]
    )
    assert rows[RAW["highway"]] == ("sac best 40%, ppo best 30% (19,000 iterations)", "untested")


PAPER_GRID = [(t, z) for t in (1, 10, 20) for z in (2, 5, 10)]
AT_20K = " (mean success over the evaluations to 20,000 iterations) [1 seed]"


def _ablation_grid(
    means: dict[tuple[int, int], float], end: int = 20_000, fill: float = 0.0
) -> list[CellRuns]:
    """One seed per setting of the paper's 3 x 3 grid (and any other in ``means``), at
    ``means[setting]`` (else ``fill``) from the first evaluation on: a learning-curve mean
    equal to that value. Evaluations every ``end / 4``."""
    every = end // 4
    settings = {**dict.fromkeys(PAPER_GRID, fill), **means}
    return [_ablation(t, z, [0.0, f, f, f, f], every) for (t, z), f in settings.items()]


def _table(means: dict[tuple[int, int], float], fill: float = 0.0) -> str:
    """The measured string's grid, in the paper's order, as the report prints it."""
    return ", ".join(f"T{t} z{z} {means.get((t, z), fill):.0%}" for t, z in PAPER_GRID)


def test_ablation_all_three_reproduced() -> None:
    grid = {
        **{(1, z): 0.1 for z in (2, 5, 10)},  # T1: a tie, so it needs z2
        (10, 2): 0.5, (10, 5): 0.9, (10, 10): 0.8,  # T10 needs z5
        (20, 2): 0.2, (20, 5): 0.6, (20, 10): 0.8,  # T20 needs z10
    }  # fmt: skip
    rows = _rows([], _ablation_grid(grid))
    assert rows[ABL_BEST] == (_table(grid) + AT_20K, "reproduced")  # 90 % vs 80 %
    assert rows[ABL_T1] == ("best T1 10% vs best T>1 90%" + AT_20K, "reproduced")
    assert rows[ABL_Z] == (
        "latent each horizon needs (smallest within 5 points of its best): T1 z2, T10 z5,"
        " T20 z10" + AT_20K,
        "reproduced",
    )


def test_ablation_judges_learning_speed_not_the_final_window() -> None:
    # equal finals (90 %), but T20 z5 reaches it at the third evaluation: means 90 % vs 45 %
    cells = _ablation_grid({(10, 5): 0.9})
    cells = [c for c in cells if (c.spec.horizon, c.spec.latent) != (20, 5)]
    cells.append(_ablation(20, 5, [0.0, 0.0, 0.0, 0.9, 0.9], 5000))
    rows = _rows([], cells)
    assert rows[ABL_BEST][1] == "reproduced"
    assert "T20 z5 45%" in rows[ABL_BEST][0]


@pytest.mark.parametrize(
    ("t10z5", "verdict", "ties"),
    [
        (0.86, "reproduced", False),  # ahead of T20 z5's 80 % by more than a tie
        (0.84, "partly", True),  # ahead, but within a tie: the top is shared
        (0.78, "partly", True),  # behind, within a tie
        (0.7, "partly", False),  # up to 15 points behind
        (0.6, "not reproduced", False),
    ],
)
def test_ablation_best_setting_margin(t10z5: float, verdict: str, ties: bool) -> None:
    rows = _rows([], _ablation_grid({(10, 5): t10z5, (20, 5): 0.8}))
    assert rows[ABL_BEST][1] == verdict
    assert rows[ABL_BEST][0].endswith("; T10 z5 ties 1 other setting") == ties


def test_ablation_best_tied_with_most_of_a_saturated_grid_is_partly() -> None:
    # the highway: seven settings at the ceiling, one slow; ranked, but T10 z5 shares its top
    means = {k: 1.0 for k in PAPER_GRID} | {(1, 2): 0.98, (1, 5): 0.96, (20, 10): 0.1}
    rows = _rows([], _ablation_grid(means))
    assert rows[ABL_BEST] == (_table(means) + AT_20K + "; T10 z5 ties 7 other settings", "partly")


@pytest.mark.parametrize(
    ("t1", "verdict"),
    [(0.4, "reproduced"), (0.55, "partly"), (0.58, "not reproduced"), (0.7, "not reproduced")],
)
def test_ablation_horizon_one_gap(t1: float, verdict: str) -> None:
    # the best longer horizon is 60 %: a gap of 20, 5 (a tie's edge: partly), 2 and -10 points
    rows = _rows([], _ablation_grid({(1, 5): t1, (10, 5): 0.6, (20, 5): 0.3}))
    assert rows[ABL_T1][1] == verdict


def _rows_of(t1: list[float], t10: list[float], t20: list[float]) -> dict:
    """A grid from its three rows, each over the latents (2, 5, 10)."""
    means = {
        (t, z): f
        for t, row in ((1, t1), (10, t10), (20, t20))
        for z, f in zip((2, 5, 10), row, strict=True)
    }
    return means


@pytest.mark.parametrize(
    ("means", "needed", "verdict"),
    [
        # every horizon needs z5: the latent does not grow
        (
            _rows_of([0.1, 0.5, 0.2], [0.1, 0.9, 0.2], [0.1, 0.8, 0.2]),
            "z5, z5, z5",
            "not reproduced",
        ),
        # it shrinks with the horizon
        (
            _rows_of([0.1, 0.2, 0.7], [0.2, 0.9, 0.3], [0.8, 0.2, 0.1]),
            "z10, z5, z2",
            "not reproduced",
        ),
        # ties pick the smaller latent: 53 % at T10 z5 ties 50 % at z2, 80 % at T20 z5 ties
        # 82 % at z10; z2, z2, z5 still grows
        (_rows_of([0.3, 0.3, 0.3], [0.5, 0.53, 0.2], [0.1, 0.8, 0.82]), "z2, z2, z5", "reproduced"),
        # grows from T1 to T20 but not on the way
        (_rows_of([0.1, 0.6, 0.1], [0.9, 0.1, 0.1], [0.1, 0.1, 0.7]), "z5, z2, z10", "partly"),
    ],
)
def test_ablation_latent_per_horizon(
    means: dict[tuple[int, int], float], needed: str, verdict: str
) -> None:
    rows = _rows([], _ablation_grid(means))
    shown = ", ".join(f"T{t} {z}" for t, z in zip((1, 10, 20), needed.split(", "), strict=True))
    assert rows[ABL_Z] == (
        f"latent each horizon needs (smallest within 5 points of its best): {shown}" + AT_20K,
        verdict,
    )


def test_ablation_a_grid_within_five_points_ranks_nothing_but_refutes_a_poor_t1() -> None:
    means = {k: 1.0 for k in PAPER_GRID} | {(1, 2): 0.96, (10, 5): 0.97}
    rows = _rows([], _ablation_grid(means))
    unranked = "; every setting within 5 points: the scenario does not rank them"
    assert rows[ABL_BEST] == (_table(means) + AT_20K + unranked, "untested")
    assert rows[ABL_Z][1] == "untested"
    assert rows[ABL_Z][0].endswith(AT_20K + unranked)
    assert rows[ABL_T1] == ("best T1 100% vs best T>1 100%" + AT_20K, "not reproduced")


def test_ablation_short_runs_are_untested_but_show_their_figures() -> None:
    means = {(10, 5): 0.9, (1, 5): 0.1}
    rows = _rows([], _ablation_grid(means, end=8000))  # evaluations to 8,000 < 10,000
    at = " (mean success over the evaluations to 8,000 iterations) [1 seed] (< 10,000)"
    assert rows[ABL_BEST] == (_table(means) + at, "untested")
    assert rows[ABL_T1] == ("best T1 10% vs best T>1 90%" + at, "untested")
    assert rows[ABL_Z][1] == "untested"
    # 10,000 is enough: the paper's budget for its "learns" claims
    assert _rows([], _ablation_grid(means, end=10_000))[ABL_BEST][1] == "reproduced"


def test_ablation_needs_the_whole_paper_grid_and_ignores_other_latents() -> None:
    only = _rows([], [_ablation(10, 5, [0.0, 0.9], 10_000)])
    absent = "not run: " + ", ".join(f"T{t} z{z}" for t, z in PAPER_GRID if (t, z) != (10, 5))
    assert only[ABL_BEST] == (absent, "untested")
    assert only[ABL_T1] == (absent, "untested")
    assert only[ABL_Z] == (absent, "untested")
    # a setting whose seeds are all missing is not run
    missing = CellRuns(
        CellSpec("ablation", "highway", "taec", "T1_z2", Path("."), (0,), 10_000, 1, 2), missing=[0]
    )
    grid = [c for c in _ablation_grid({(10, 5): 0.9}) if c.spec.name != "T1_z2"]
    assert _rows([], [*grid, missing])[ABL_BEST] == ("not run: T1 z2", "untested")
    # T10 z3 (the authors' final latent, beyond the paper's grid) is no rival and not shown
    rows = _rows([], _ablation_grid({(10, 5): 0.9, (10, 3): 1.0}))
    assert rows[ABL_BEST] == (_table({(10, 5): 0.9}) + AT_20K, "reproduced")


def test_ablation_seed_counts_are_shown() -> None:
    cells = _ablation_grid({(10, 5): 0.9})
    two = CellRuns(cells[4].spec, curves={0: cells[4].curves[0], 1: cells[4].curves[0]})
    rows = _rows([], [*cells[:4], two, *cells[5:]])
    assert rows[ABL_BEST][0].endswith("[1-2 seeds]")


def test_every_verdict_is_one_of_the_four() -> None:
    grid = {(10, 5): 0.9, (1, 2): 0.1, (10, 2): 0.5}
    train = [
        _train(s, m, [[0.0, 0.5, 0.9, 0.7, 0.9]])
        for s in EARLY
        for m in ("taec", "flat_taec", "sac", "sac_constant", "ppo")
    ]
    df = check_claims(train, _ablation_grid(grid), WINDOW)
    assert len(df) == 17
    assert set(df["verdict"]) <= set(VERDICTS)


def test_every_claims_paper_figure_with_runs_present() -> None:
    # the paper column, in the judged (not "no runs") branch of every claim
    train = [
        _train(s, m, [[0.0, 0.5, 0.9, 0.7, 0.9]])
        for s in EARLY
        for m in ("taec", "flat_taec", "sac", "sac_constant", "ppo")
    ]
    grid = {(10, 5): 0.9, (1, 2): 0.1, (10, 2): 0.5, (20, 2): 0.2, (20, 5): 0.3}
    df = check_claims(train, _ablation_grid(grid), WINDOW)
    assert "no runs" not in " ".join(df["measured"])
    assert list(df["paper"]) == [
        ">= 90% by ~10k",
        ">= 90% by ~10k",
        ">= 60% by ~10k",
        "~100%",
        "~100%",
        "~80%",
        *["close final; several x the iterations"] * 3,
        "~0%, worst",
        "~0%, worst",
        "< 50%",
        "< 50%",
        "< 50%",
        "best",
        "poor",
        "z grows with T",
    ]
    # and in the short ("untested") branch of SAC-constant
    short = [_train("highway", m, [[0.0, 0.9]]) for m in ("taec", "sac_constant")]
    row = check_claims(short, [], WINDOW).set_index("claim").loc[SACC["highway"]]
    assert (row["paper"], row["verdict"]) == ("close final; several x the iterations", "untested")


def test_converged_success_margins_are_inclusive() -> None:
    # exactly 10 and 30 points short of 100 %, 10 and 30 short of 80 %
    rows = _rows(
        [
            _train("highway", "taec", [[0.0, 0.0, 0.9, 0.9, 0.9]]),
            _train("intersection", "taec", [[0.0, 0.0, 0.7, 0.7, 0.7]]),
            _train("roundabout", "taec", [[0.0, 0.0, 0.5, 0.5, 0.5]]),
        ]
    )
    assert rows[CONVERGED["highway"]][1] == "reproduced"
    assert rows[CONVERGED["intersection"]][1] == "partly"
    assert rows[CONVERGED["roundabout"]][1] == "partly"
    rows = _rows([_train("roundabout", "taec", [[0.0, 0.0, 0.7, 0.7, 0.7]])])
    assert rows[CONVERGED["roundabout"]][1] == "reproduced"


def test_sac_constant_as_fast_but_close_and_wobblier_is_only_partly() -> None:
    # both reach 90 % at 5,000 (not slower); finals 90 % vs 83 % (close); SAC-constant
    # wobbles 0.10 vs 0: two of three
    rows = _rows(
        [
            _train("highway", "taec", [[0.0, 0.9, 0.9, 0.9, 0.9]]),
            _train("highway", "sac_constant", [[0.0, 0.9, 0.8, 0.9, 0.8]]),
        ]
    )
    assert rows[SACC["highway"]] == (
        "final 83% vs TaEc-RL 90%; 90% at 5,000 vs 5,000 iterations; oscillation 0.10 vs 0.00"
        " (20,000 iterations)",
        "partly",
    )


def test_sac_constant_short_scenario_then_the_next_and_two_evaluations_do_not_wobble() -> None:
    rows = _rows(
        [
            # highway: two evaluations each (the second half has one point: no oscillation)
            _train("highway", "taec", [[0.0, 0.9]]),
            _train("highway", "sac_constant", [[0.0, 0.5]]),
            # intersection, judged after the short highway
            _train("intersection", "taec", [[0.0, 0.9, 0.9, 0.9, 0.9]]),
            _train("intersection", "sac_constant", [[0.0, 0.9, 0.9, 0.9, 0.9]]),
        ]
    )
    assert rows[SACC["highway"]] == (
        "final 25% vs TaEc-RL 45%; 90%: TaEc-RL at 5,000, SAC-constant never; oscillation"
        " 0.00 vs 0.00 (5,000 iterations) (< 20,000)",
        "untested",
    )
    assert rows[SACC["intersection"]][1] == "partly"


def test_flat_worst_margins_and_ties() -> None:
    rows = _rows(
        [
            # highway: flat at 10 % in its last three evaluations (their float mean is
            # 0.10000000000000002), tied with SAC: near zero and (a tie counts) the worst
            _train("highway", "flat_taec", [[0.0, 0.0, 0.1, 0.1, 0.1]]),
            _train("highway", "sac", [[0.0, 0.0, 0.1, 0.1, 0.1]]),
            _train("highway", "taec", [[0.0, 0.9, 0.9, 0.9, 0.9]]),
            # roundabout: flat exactly 10 %, but PPO 0 %: near zero, not the worst
            _train("roundabout", "flat_taec", [[0.0, 0.0, 0.1, 0.1, 0.1]]),
            _train("roundabout", "ppo", [[0.0, 0.0, 0.0, 0.0, 0.0]]),
        ]
    )
    assert rows[FLAT["highway"]] == (
        "final 10% at 20,000 iterations; others sac 10%, taec 90%",
        "reproduced",
    )
    assert rows[FLAT["roundabout"]] == ("final 10% at 20,000 iterations; others ppo 0%", "partly")


@pytest.mark.parametrize(
    ("means", "verdict"),
    [
        ({(10, 5): 0.85, (20, 5): 0.8}, "partly"),  # ahead by exactly a tie: still a tie
        ({(10, 5): 0.65, (20, 5): 0.8}, "partly"),  # gap exactly -0.15
    ],
)
def test_ablation_best_setting_margins_are_inclusive(
    means: dict[tuple[int, int], float], verdict: str
) -> None:
    assert _rows([], _ablation_grid(means))[ABL_BEST][1] == verdict


def test_ablation_horizon_one_gap_is_inclusive_and_any_longer_horizon_counts() -> None:
    rows = _rows([], _ablation_grid({(1, 5): 0.5, (10, 5): 0.6}))  # gap exactly 0.1
    assert rows[ABL_T1] == ("best T1 50% vs best T>1 60%" + AT_20K, "reproduced")
    # T = 20 is a longer horizon too
    rows = _rows([], _ablation_grid({(1, 5): 0.2, (20, 2): 0.9}))
    assert rows[ABL_T1] == ("best T1 20% vs best T>1 90%" + AT_20K, "reproduced")
    # T1 best of all: the longer horizons' best is shown, not T1's
    rows = _rows([], _ablation_grid({(1, 5): 0.7, (10, 5): 0.6}))
    assert rows[ABL_T1] == ("best T1 70% vs best T>1 60%" + AT_20K, "not reproduced")
