"""Episode returns of canonical outcomes (taec.envs.outcomes) under the real reward."""

from __future__ import annotations

import math

import numpy as np
import pytest

from taec.envs.outcomes import (
    OUTCOMES,
    crash_return_at,
    main,
    outcome_returns,
    outcome_table,
)
from taec.params import Params, RewardParams, load_params
from tests.helpers import REPO

ROUTES = {"highway": 250.0, "roundabout": 90.0, "intersection": 80.0}
# The outcome module's defaults (7 m/s, 2 m/s^2) leave no room for a 6 s wait in these
# time limits (see test_a_wait_that_does_not_fit_is_refused); the ranking checks drive at
# 12 m/s and brake / accelerate at the vehicle's limit.
CRUISE_MPS = 12.0


@pytest.fixture(scope="module")
def params() -> Params:
    p = load_params(REPO / "params.yaml")  # at 15 m/s: a 12 m/s cruise fits a 6 s wait
    return p.model_copy(update={"vehicle": p.vehicle.model_copy(update={"speed_max_mps": 15.0})})


def _returns(p: Params, scenario: str, reward: RewardParams | None = None) -> dict[str, float]:
    return outcome_returns(
        reward if reward is not None else p.reward,
        ROUTES[scenario],
        getattr(p.scenarios, scenario).duration_s,
        p.vehicle.dt_s,
        p.vehicle.speed_max_mps,
        cruise_mps=CRUISE_MPS,
        accel_mps2=p.vehicle.accel_max_mps2,
        goal_tolerance_m=p.scenarios.goal_tolerance_m,
    )


@pytest.mark.parametrize("scenario", list(ROUTES))
def test_waiting_then_succeeding_beats_every_crash(params: Params, scenario: str) -> None:
    r = _returns(params, scenario)
    duration = getattr(params.scenarios, scenario).duration_s
    crashes = {
        round(f, 2): crash_return_at(
            params.reward,
            ROUTES[scenario],
            duration,
            params.vehicle.dt_s,
            params.vehicle.speed_max_mps,
            float(f),
            cruise_mps=CRUISE_MPS,
        )
        for f in np.arange(0.05, 0.951, 0.05)
    }
    assert len(crashes) == 19
    worst = max(crashes, key=lambda f: crashes[f])
    assert r["success_after_wait_6s"] > crashes[worst], (scenario, worst, crashes[worst], r)
    # The table's two crash rows are points of the same sweep.
    assert r["crash_at_30pct"] == pytest.approx(crashes[0.3])
    assert r["crash_at_60pct"] == pytest.approx(crashes[0.6])


@pytest.mark.parametrize("scenario", list(ROUTES))
def test_success_ranks_above_waiting_above_timing_out(params: Params, scenario: str) -> None:
    r = _returns(params, scenario)
    assert r["success"] > r["success_after_wait_6s"] > r["wait_then_timeout"], r
    assert r["wait_then_timeout"] > r["timeout_standing"], r


@pytest.mark.parametrize("scenario", list(ROUTES))
def test_timeout_standing_equals_the_hand_computed_sum(params: Params, scenario: str) -> None:
    w = params.reward
    assert w.terminal_replaces_step
    n = round(getattr(params.scenarios, scenario).duration_s / params.vehicle.dt_s)
    # Speed 0 (< low_speed_mps), no progress, no jerk: low_speed + jerk_bonus per step
    # before the last; the last step carries the timeout value only.
    expected = (n - 1) * (w.low_speed + w.jerk_bonus) + w.timeout
    assert _returns(params, scenario)["timeout_standing"] == pytest.approx(expected, abs=1e-9)


def test_constant_cruise_success_equals_the_hand_computed_sum(params: Params) -> None:
    w, v, dt, v_max, length = params.reward, 7.0, 0.1, 15.0, 90.0
    n = math.ceil(length / (v * dt))  # the step whose progress reaches the end
    per_step = w.driving * v * dt + w.speed * v / v_max + w.jerk_bonus  # v >= low_speed_mps
    expected = (n - 1) * per_step + w.success
    # 30 s leaves room for every outcome at 7 m/s (outcome_returns refuses otherwise).
    got = outcome_returns(w, length, 30.0, dt, v_max, cruise_mps=v)["success"]
    assert got == pytest.approx(expected, abs=1e-9)


def test_a_changed_weight_changes_the_returns(params: Params) -> None:
    base = _returns(params, "roundabout")
    richer = params.reward.model_copy(update={"success": params.reward.success + 1.0})
    r = _returns(params, "roundabout", richer)
    assert r["success"] - base["success"] == pytest.approx(1.0, abs=1e-9)
    assert r["success_after_wait_6s"] - base["success_after_wait_6s"] == pytest.approx(1.0)
    for name in ("crash_at_30pct", "wait_then_timeout", "timeout_standing", "off_road_early"):
        assert r[name] == base[name]

    harsher = params.reward.model_copy(update={"crash": params.reward.crash - 2.5})
    r = _returns(params, "roundabout", harsher)
    assert r["crash_at_60pct"] - base["crash_at_60pct"] == pytest.approx(-2.5, abs=1e-9)

    # Without terminal_replaces_step the last step also pays its dense terms.
    dense_end = params.reward.model_copy(update={"terminal_replaces_step": False})
    assert _returns(params, "roundabout", dense_end)["success"] > base["success"]


def test_a_wait_that_does_not_fit_is_refused(params: Params) -> None:
    # 90 m at 7 m/s is 12.9 s; with a 6 s stop and the time to brake and accelerate back
    # it takes about 22 s, past a 20 s limit.
    with pytest.raises(ValueError, match="success_after_wait_6s"):
        outcome_returns(params.reward, 90.0, 20.0, 0.1, 15.0, cruise_mps=7.0, accel_mps2=2.0)
    with pytest.raises(ValueError, match="crash_at_0.9"):
        crash_return_at(params.reward, 90.0, 5.0, 0.1, 15.0, 0.9, cruise_mps=7.0)


def test_table_lists_every_outcome_and_scenario(params: Params) -> None:
    table = outcome_table(params, ROUTES, cruise_mps=CRUISE_MPS, accel_mps2=5.0)
    for o in OUTCOMES:
        assert f"| {o.name} |" in table
    for scenario in ROUTES:
        assert scenario in table
    assert "n/a" not in table
    rows = [ln for ln in table.splitlines() if ln.startswith("| ")]
    assert len(rows) == 1 + len(OUTCOMES)
    # At the defaults a 6 s wait does not fit: the cell says so and a note says why.
    table = outcome_table(params, ROUTES)
    assert "| success_after_wait_6s | n/a |" in table
    assert "'success_after_wait_6s' does not fit" in table


def test_main_prints_the_table(capsys: pytest.CaptureFixture[str]) -> None:
    argv = [str(REPO / "params.yaml"), "--route", "roundabout=90", "--cruise", "10"]
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert "roundabout (90 m, 25 s)" in out
    for o in OUTCOMES:
        assert o.name in out
