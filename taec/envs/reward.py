"""The per-step reward as named, weighted terms (paper: c1..c4; REFERENCE §2).

``reward_terms`` returns every term already multiplied by its weight, so the reward is
exactly ``sum(terms.values())`` and each term can be logged on its own, as highway-env's
``_rewards`` does.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from taec.params import RewardParams

__all__ = ["StepSignals", "TERMINATIONS", "reward_terms"]

TERMINATIONS = ("success", "crash", "off_road", "timeout")
"""Why an episode ends; ``None`` while it goes on."""


@dataclass(frozen=True)
class StepSignals:
    """What the reward needs from one simulation step."""

    progress_delta_m: float
    """Route progress made in this step [m] (>= 0)."""
    lateral_offset_m: float
    """Offset from the current lane's centre [m]."""
    lane_width_m: float
    speed_mps: float
    speed_max_mps: float
    heading_error_rad: float
    """Ego heading minus the current lane's heading, wrapped [rad]."""
    jerk_mps3: float
    """Change of acceleration over the step [m/s^3]."""
    termination: str | None


def reward_terms(sig: StepSignals, w: RewardParams) -> dict[str, float]:
    """Weighted reward terms for one step; their sum is the step reward.

    Terms: ``driving`` = c1 * progress * clip(1 - 0.5 |lateral| / lane_width, 0, 1);
    ``speed`` = c2 * v / v_max, plus ``low_speed`` below ``low_speed_mps``;
    ``heading`` = w * |heading error|; ``jerk`` = bonus + w * tanh(|jerk| / scale);
    ``termination`` = the value of the episode's end, if it ends here. With
    ``terminal_replaces_step``, a terminal step carries the termination value only.
    """
    if sig.termination is not None and sig.termination not in TERMINATIONS:
        raise ValueError(f"unknown termination {sig.termination!r}; known: {TERMINATIONS}")
    lateral_factor = min(max(1.0 - 0.5 * abs(sig.lateral_offset_m) / sig.lane_width_m, 0.0), 1.0)
    terms = {
        "driving": w.driving * sig.progress_delta_m * lateral_factor,
        "speed": w.speed * sig.speed_mps / sig.speed_max_mps,
        "low_speed": w.low_speed if sig.speed_mps < w.low_speed_mps else 0.0,
        "heading": w.heading * abs(sig.heading_error_rad),
        "jerk": w.jerk_bonus + w.jerk * math.tanh(abs(sig.jerk_mps3) / w.jerk_scale_mps3),
        "termination": 0.0,
    }
    if sig.termination is not None:
        if w.terminal_replaces_step:
            terms = dict.fromkeys(terms, 0.0)
        terms["termination"] = float(getattr(w, sig.termination))
    return terms
