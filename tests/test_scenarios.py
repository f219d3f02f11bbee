"""Scenario behaviour: routes, terminations, rewards, seeding, env checkers.

Each scenario runs in its own process (see tests/scenario_checks.py).
"""

from __future__ import annotations

import pytest

from tests.helpers import json_from_module


@pytest.fixture(scope="module", params=["highway", "roundabout", "intersection"])
def checks(request: pytest.FixtureRequest) -> dict:
    return json_from_module("tests.scenario_checks", request.param)


def test_route_follower_succeeds_sometimes_in_light_traffic(checks: dict) -> None:
    assert "success" in checks["pursuit"], checks["pursuit"]
    assert all(0.0 <= c <= 1.0 for c in checks["pursuit_completion"])


def test_braking_to_a_stop_times_out(checks: dict) -> None:
    assert checks["brake"] == "timeout"


def test_steering_hard_goes_off_road(checks: dict) -> None:
    assert checks["steer"] == "off_road"


def test_forced_collision_crashes(checks: dict) -> None:
    assert checks["forced_collision"] == "crash"


def test_reward_terms_sum_to_the_reward(checks: dict) -> None:
    assert checks["sums_ok"]


def test_flags_agree_with_the_termination(checks: dict) -> None:
    assert checks["success_flags_match"] and checks["terminal_flags"]


def test_same_seed_same_episode(checks: dict) -> None:
    assert checks["same_seed_same_episode"]


def test_gymnasium_and_sb3_env_checkers_pass(checks: dict) -> None:
    assert checks["checkers"] == "passed"


def test_a_second_scenario_in_one_process_is_refused(checks: dict) -> None:
    assert checks["second_scenario_refused"]
