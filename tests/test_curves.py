"""The one seed-mean curve and the one "final" figure (taec.curves), used by train and report."""

from __future__ import annotations

from pathlib import Path

import pandas as pd
import pytest

from taec.curves import BANDED, CLOCK_COLUMNS, CURVE_COLUMNS, final_window, seed_mean
from taec.methods.experiment import mean_curve
from taec.report.runs import CellRuns, CellSpec, seed_mean_curve


def _curve(its: list[int], success: list[float], wall: float = 10.0) -> pd.DataFrame:
    return pd.DataFrame(
        {
            "iteration": its,
            "wall_time_s": [wall * i for i in range(len(its))],
            "env_steps": [100 * i for i in its],
            "success_rate": success,
            "road_completion": [0.5 + s / 2 for s in success],
            "mean_return": [10 * s for s in success],
        }
    )


def test_seed_mean_averages_at_the_iterations_every_seed_evaluated() -> None:
    a = _curve([0, 10, 20], [0.0, 0.4, 0.8])
    b = _curve([0, 10, 15, 20], [0.2, 0.6, 0.7, 1.0])  # an extra evaluation at 15
    m = seed_mean({0: a, 1: b})
    assert m["iteration"].tolist() == [0, 10, 20]
    assert m["iteration"].dtype == "int64"
    assert m["success_rate"].tolist() == pytest.approx([0.1, 0.5, 0.9])
    assert m["success_rate_std"].tolist() == pytest.approx([0.1, 0.1, 0.1])
    assert [c for c in m.columns if c.endswith("_std")] == [f"{c}_std" for c in BANDED]
    assert (m["seeds"] == 2).all()


def test_train_and_report_average_seeds_the_same_way(tmp_path: Path) -> None:
    curves = {
        0: _curve([0, 10, 20], [0.0, 0.4, 0.8]),
        1: _curve([0, 10, 20, 30], [0.2, 0.6, 1.0, 1.0]),
    }
    spec = CellSpec("train", "highway", "taec", "highway/taec", tmp_path, (0, 1), 30)
    report = seed_mean_curve(CellRuns(spec, curves=curves))
    train = mean_curve(curves)
    for col in ("iteration", "success_rate", "success_rate_std", "road_completion", "wall_time_s"):
        assert train[col].tolist() == pytest.approx(report[col].tolist()), col
    assert report["success_rate_hi"].tolist() == pytest.approx([0.2, 0.6, 1.0])  # clipped at 1


def test_seed_mean_of_no_curves_is_empty_with_its_columns() -> None:
    m = seed_mean({}, ["success_rate"], std_of=["success_rate"])
    assert m.empty and list(m.columns) == ["iteration", "success_rate", "success_rate_std", "seeds"]


def test_final_window_is_the_mean_of_the_last_evaluations() -> None:
    c = _curve([0, 10, 20, 30], [0.0, 0.5, 0.7, 0.9])
    assert final_window(c, 3) == pytest.approx(0.7)
    assert final_window(c, 1) == pytest.approx(0.9)
    assert final_window(c, 10) == pytest.approx(0.525)  # fewer evaluations than the window
    assert final_window(c, 2, "road_completion") == pytest.approx(0.9)


def test_cpu_time_is_a_clock_column_appended_after_the_contract_columns() -> None:
    # the data contract's first columns stay where they were (PIPELINE.md); CPU time is
    # new, at the end, and a clock column as wall time is (equal runs differ only there)
    assert CURVE_COLUMNS[:5] == (
        "iteration", "wall_time_s", "env_steps", "success_rate", "road_completion",
    )  # fmt: skip
    assert CURVE_COLUMNS[-1] == "cpu_time_s"
    assert set(CLOCK_COLUMNS) == {"wall_time_s", "cpu_time_s"} <= set(CURVE_COLUMNS)
