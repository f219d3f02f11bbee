"""The one-factor probe table (docs/measured/campaign-10k/probe_compare.py)."""

from __future__ import annotations

import math
from pathlib import Path

import pandas as pd
import pytest

from tests.helpers import load_script


def _probe_compare():  # type: ignore[no-untyped-def]
    return load_script("docs/measured/campaign-10k/probe_compare.py", "probe_compare")


def _curve(iterations: list[int], success: list[float]) -> pd.DataFrame:
    n = len(iterations)
    return pd.DataFrame(
        {
            "iteration": iterations,
            "success_rate": success,
            "crash_rate": [1.0 - s for s in success],
            "off_road_rate": [0.0] * n,
            "ent_coef": [0.2] * n,
            "env_steps": [100 * i for i in iterations],
            "wall_time_s": [0.1 * i for i in iterations],
        }
    )


def test_success_is_read_at_the_asked_iterations_and_blank_past_the_run() -> None:
    pc = _probe_compare()
    curve = _curve([0, 1000, 2000, 2500, 3000], [0.0, 0.2, 0.4, 0.5, 0.9])
    out = pc.summary(curve, (2000, 2500, 20_000))
    assert out["2k"] == 0.4 and out["2.5k"] == 0.5
    assert math.isnan(out["20k"])  # the run stopped at 3k
    assert out["mean"] == pytest.approx((0.2 + 0.4 + 0.5 + 0.9) / 4)  # evaluations after 0
    assert out["final"] == pytest.approx((0.4 + 0.5 + 0.9) / 3)
    assert out["crash"] == pytest.approx((0.6 + 0.5 + 0.1) / 3)
    assert out["env k"] == pytest.approx(300.0) and out["wall min"] == pytest.approx(5.0)


def test_the_table_pairs_each_probe_run_with_the_baseline_seed(tmp_path: Path) -> None:
    pc = _probe_compare()
    for folder, success in (("base", 0.5), ("probe", 0.8)):
        for seed in ("seed0", "seed1"):
            run = tmp_path / folder / "runs/intersection/taec" / seed
            run.mkdir(parents=True)
            _curve([0, 1000], [0.0, success]).to_csv(run / "curve.csv", index=False)
    (tmp_path / "base/runs/intersection/taec/seed1/curve.csv").unlink()  # baseline lacks it
    t = pc.table("intersection", tmp_path / "probe", tmp_path / "base", ("b", "p"), (1000,))
    assert list(t["run"]) == ["b", "p"] and list(t["seed"]) == ["seed0", "seed0"]
    assert list(t["1k"]) == [0.5, 0.8]
    means = pc.seed_means(t, episodes=20)
    assert list(means["seeds"]) == [1, 1]


def test_same_until_finds_where_a_probe_leaves_its_campaign(tmp_path: Path) -> None:
    pc = _probe_compare()
    its = [0, 1000, 2000, 3000]
    base = _curve(its, [0.0, 0.2, 0.4, 0.6])
    probe = _curve(its, [0.0, 0.2, 0.4, 0.9])  # leaves it after 2k
    probe["wall_time_s"] = probe["wall_time_s"] * 2  # another machine's speed: ignored
    for folder, curve in (("base", base), ("probe", probe)):
        run = tmp_path / folder / "runs/intersection/taec/seed0"
        run.mkdir(parents=True)
        curve.to_csv(run / "curve.csv", index=False)
    at = {
        n: pc.same_until("intersection", tmp_path / "probe", tmp_path / "base", n)
        for n in (2000, 3000)
    }
    assert bool(at[2000]["equal"].iloc[0]) and int(at[2000]["evaluations"].iloc[0]) == 3
    assert not bool(at[3000]["equal"].iloc[0])
