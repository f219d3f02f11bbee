"""Evaluation's bookkeeping on a scripted env whose every number is known by hand."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import pytest

from taec.methods.evaluate import EVAL_SEED_OFFSET, eval_seeds, evaluate

# seed -> (rewards per decision, termination, road completion, skill steps per decision)
_EPISODES: dict[int, tuple[list[float], str, float, int]] = {
    7: ([1.0, 2.0, 3.0], "success", 1.0, 10),
    8: ([-1.0, 0.5], "crash", 0.4, 10),
    9: ([0.25], "timeout", 0.2, 5),
    10: ([2.0, 2.0], "off_road", 0.6, 10),
}


class _Scripted(gym.Env):  # type: ignore[type-arg]
    """Plays the episode of the seed it is reset with; observations count the decisions."""

    observation_space = gym.spaces.Box(-np.inf, np.inf, (1,))
    action_space = gym.spaces.Box(-1.0, 1.0, (2,))

    def __init__(self) -> None:
        self.seeds: list[int | None] = []

    def reset(self, *, seed: int | None = None, options: Any = None) -> Any:
        self.seeds.append(seed)
        assert seed is not None, "evaluation must seed every episode"
        self.rewards, self.end, self.completion, self.skill = _EPISODES[seed]
        self.k = 0
        return np.array([float(seed)]), {}

    def step(self, action: Any) -> Any:
        r = self.rewards[self.k]
        self.k += 1
        last = self.k == len(self.rewards)
        info = {"skill_steps": self.skill, "road_completion": self.completion}
        if last:
            info["termination"] = self.end
        return (
            np.array([float(self.k)]),
            r,
            last and self.end != "timeout",
            last and self.end == "timeout",
            info,
        )


def test_rates_returns_and_counts_equal_the_hand_computed_ones() -> None:
    env = _Scripted()
    actions = iter([[1.0, 0.0], [0.2, -0.3], [0.0, 0.0], [-0.995, 0.0], [0.5, 0.5], [0.1, 0.0],
                    [0.0, 0.98], [0.0, 0.0]])  # fmt: skip
    out = evaluate(env, lambda obs: np.array(next(actions)), [7, 8, 9, 10], gamma=0.5,
                   value=lambda obs: 2.0 * float(obs[0]))  # fmt: skip
    assert env.seeds == [7, 8, 9, 10]
    assert out["success_rate"] == 0.25 and out["crash_rate"] == 0.25
    assert out["off_road_rate"] == 0.25 and out["timeout_rate"] == 0.25
    assert out["road_completion"] == pytest.approx((1.0 + 0.4 + 0.2 + 0.6) / 4)
    # returns: 6, -0.5, 0.25, 4; discounted at 0.5 per decision: 1 + 1 + 0.75 = 2.75,
    # -1 + 0.25 = -0.75, 0.25, 2 + 1 = 3
    assert out["mean_return"] == pytest.approx((6.0 - 0.5 + 0.25 + 4.0) / 4)
    assert out["discounted_return"] == pytest.approx((2.75 - 0.75 + 0.25 + 3.0) / 4)
    assert out["mean_decisions"] == pytest.approx((3 + 2 + 1 + 2) / 4)
    assert out["mean_env_steps"] == pytest.approx((30 + 20 + 5 + 20) / 4)
    # |a| >= 0.99 in 2 of the 8 decisions: [1.0, 0] and [-0.995, 0] (0.98 is inside)
    assert out["saturation"] == pytest.approx(2 / 8)
    assert out["initial_value"] == pytest.approx(2.0 * (7 + 8 + 9 + 10) / 4)


def test_without_a_critic_there_is_no_initial_value_and_gamma_defaults_to_1() -> None:
    out = evaluate(_Scripted(), lambda obs: np.zeros(2), [7])
    assert "initial_value" not in out
    assert out["discounted_return"] == out["mean_return"] == 6.0


def test_evaluation_seeds_are_fixed_and_above_training_seeds() -> None:
    assert eval_seeds(3) == [EVAL_SEED_OFFSET, EVAL_SEED_OFFSET + 1, EVAL_SEED_OFFSET + 2]
    assert EVAL_SEED_OFFSET == 1_000_000 and eval_seeds(2, offset=5) == [5, 6]
    assert eval_seeds(0) == []


def test_an_action_at_the_saturation_mark_counts_and_one_decision_is_the_whole() -> None:
    # seed 9 is one decision: |a| = 0.99 exactly is saturated, so 1 of 1 decisions
    out = evaluate(_Scripted(), lambda obs: np.array([0.99, 0.0]), [9], gamma=1.0)
    assert out["saturation"] == 1.0 and out["mean_decisions"] == 1.0
    out = evaluate(_Scripted(), lambda obs: np.array([0.0, -0.989]), [9], gamma=1.0)
    assert out["saturation"] == 0.0


def test_no_seeds_is_an_error_not_a_rate_of_zero() -> None:
    env = _Scripted()
    message = r"^evaluate needs at least one seed \(train\.eval_episodes >= 1\)$"
    with pytest.raises(ValueError, match=message):
        evaluate(env, lambda obs: np.zeros(2), [])
    assert env.seeds == []  # nothing was run
