"""The README's campaign tables come from the package (issue 44 §6), from a committed
campaign's report."""

from __future__ import annotations

from taec.report.readme_tables import main, tables
from tests.helpers import REPO

C4 = REPO / "docs/measured/campaign-c4/report"


def test_the_c4_tables_hold_the_published_10k_figures() -> None:
    iterations, wall = tables(C4)
    lines = iterations.splitlines()
    assert lines[0] == "| cell | seeds | at 2.5k | at 5k | at 10k | final (last evaluations) |"
    assert len(lines) == 2 + 15  # header, rule, 3 scenarios x 5 methods
    highway = next(x for x in lines if x.startswith("| highway / TaEc-RL |"))
    assert "**1.00 ± 0.00 [0.94, 1.00]** / 1.00" in highway
    roundabout = next(x for x in lines if x.startswith("| roundabout / TaEc-RL |"))
    assert "**0.82 ± 0.05 [0.70, 0.89]**" in roundabout
    assert wall.splitlines()[0].startswith("| cell (success / completion) | at 5 min |")


def test_the_command_prints_both_tables(capsys) -> None:  # type: ignore[no-untyped-def]
    assert main([str(C4)]) == 0
    out = capsys.readouterr().out
    assert "| intersection / PPO | 3 |" in out and "| intersection / PPO |" in out.split("\n\n")[1]
