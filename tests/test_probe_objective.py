"""The objective probe's semi-MDP discounting (docs/measured/campaign-c4/probes/objective.py)."""

from __future__ import annotations

import numpy as np
import pytest

from tests.helpers import load_script


def _objective():  # type: ignore[no-untyped-def]
    return load_script("docs/measured/campaign-c4/probes/objective.py", "probe_objective")


def test_a_decision_sums_its_steps_and_is_discounted_by_gamma_step_to_the_t() -> None:
    o = _objective()
    rewards = np.ones(5)  # decisions of 2 steps: R = 2, 2, 1; gamma per decision 0.25
    assert o.discounted(rewards, 2, 0.5) == pytest.approx(2 + 0.25 * 2 + 0.0625 * 1)
    assert o.discounted(rewards, 1, 1.0) == pytest.approx(5.0)
    # one decision covering the whole episode is not discounted at all
    assert o.discounted(np.array([1.0, -4.0]), 10, 0.9) == pytest.approx(-3.0)


def test_a_term_left_out_is_taken_off_each_step_and_missing_terms_count_zero() -> None:
    o = _objective()
    terms = {"driving": 0.3, "low_speed": -0.04, "termination": 0.0}
    assert o.step_reward(0.26, terms) == pytest.approx(0.26)
    assert o.step_reward(0.26, terms, ["low_speed"]) == pytest.approx(0.30)
    assert o.step_reward(-4.0, {"termination": -4.0}, ["low_speed"]) == pytest.approx(-4.0)
