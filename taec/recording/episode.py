"""What one recorded episode holds, and the wrapper that captures it step by step.

:class:`EpisodeRecorder` wraps a :class:`~taec.envs.scenarios.ScenarioEnv` directly (below
any skill or action-repeat wrapper), so it sees every simulation step. It reads only what
the env reports: each step's ``info`` and :meth:`ScenarioEnv.snapshot`, never highway-env's
objects. A wrapper above that plans several steps at once (the skill wrapper) hands its
plan down with gymnasium's ``env.set_wrapper_attr(PLAN_ATTR, plan)``; the recorder attaches
it to the next step. At the end of an episode it hands the finished :class:`EpisodeLog` to
a sink (see :mod:`taec.recording.writer`). Everything is kept in highway-env world
coordinates; the writers convert to the display frame (:mod:`taec.recording.scene`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np

from taec.recording.scene import RoadLines, road_lines

__all__ = ["StepRecord", "EpisodeLog", "EpisodeRecorder", "PLAN_ATTR"]

PLAN_ATTR = "pending_plan"
"""The recorder's attribute a wrapper above sets (``env.set_wrapper_attr``) to attach a
world-frame plan ``(T + 1, 4)`` to the next step."""


@dataclass
class StepRecord:
    """One simulation step, after it ran."""

    step: int
    """Steps since reset (1 for the first step; 0 is the reset state)."""
    time_s: float
    ego: np.ndarray
    """``(5,)`` x, y [m], heading [rad], length, width [m]."""
    speed_mps: float
    others: np.ndarray
    """``(N, 5)`` the other vehicles within the recorder's radius, as ``ego``."""
    accel_mps2: float
    steer_rad: float
    reward: float
    reward_terms: dict[str, float]
    bev: np.ndarray | None = None
    """``(5, H, W)`` uint8 observation, at the BEV stride of evaluation episodes."""
    plan: np.ndarray | None = None
    """``(T + 1, 4)`` world-frame decoded skill (x, y, heading, v) decided at this step."""


@dataclass
class EpisodeLog:
    """A whole episode: static road, steps, metadata and outcome."""

    episode_id: str
    meta: dict[str, Any]
    """Scenario, method, seed, kind (eval/train), iteration, params hash, episode seed."""
    road: RoadLines
    initial: StepRecord
    dt_s: float
    """Simulation step [s]."""
    steps: list[StepRecord] = field(default_factory=list)
    outcome: dict[str, Any] = field(default_factory=dict)
    """``termination``, ``success``, ``road_completion``, ``return``, ``steps``."""

    @property
    def frames(self) -> list[StepRecord]:
        """The reset state followed by every step."""
        return [self.initial, *self.steps]


class EpisodeRecorder(gym.Wrapper):
    """Capture episodes of a ScenarioEnv and pass each finished one to ``sink``.

    Args:
        env: the ScenarioEnv (not a wrapper of it: the recorder reads ``env.ego``).
        sink: called with each finished :class:`EpisodeLog`.
        meta: metadata common to every episode (scenario, method, seed, params hash).
        context: called with the reset seed; returns per-episode metadata (``kind``,
            ``iteration``, ``episode_id``) and whether to record this episode (key
            ``record``) and its BEV (``bev``).
        bev_every: BEV stride [steps] when the context asks for the BEV.
        radius_m: other vehicles are recorded within this distance of the ego [m].
    """

    def __init__(
        self,
        env: gym.Env,
        sink: Callable[[EpisodeLog], None],
        meta: dict[str, Any],
        context: Callable[[int | None], dict[str, Any]],
        bev_every: int = 1,
        radius_m: float = float("inf"),
    ) -> None:
        super().__init__(env)
        self.radius_m = float(radius_m)
        self.sink, self.meta, self.context = sink, dict(meta), context
        self.bev_every = max(1, int(bev_every))
        self.log: EpisodeLog | None = None
        self._with_bev = False
        self._return = 0.0
        self.pending_plan: np.ndarray | None = None
        """A plan set from above (:data:`PLAN_ATTR`), attached to the next step."""
        self.episodes_started = 0
        self._roads: dict[Any, RoadLines] = {}

    # ------------------------------------------------------------------ capture
    def _frame(self, step: int, obs: Any, reward: float, terms: dict[str, float]) -> StepRecord:
        sc: Any = self.env.unwrapped
        now = sc.snapshot()
        bev = None
        if self._with_bev and step % self.bev_every == 0:
            bev = np.array(obs["bev"], dtype=np.uint8, copy=True)
        return StepRecord(
            step=step,
            time_s=step * sc.dt,
            ego=now.ego,
            speed_mps=now.speed_mps,
            others=self._near(now.others, now.ego[:2]),
            accel_mps2=now.accel_mps2,
            steer_rad=now.steer_rad,
            reward=float(reward),
            reward_terms={k: float(v) for k, v in terms.items()},
            bev=bev,
        )

    def _near(self, others: np.ndarray, xy: np.ndarray) -> np.ndarray:
        """The rows of ``others (N, 5)`` whose centre is within ``radius_m`` of ``xy``."""
        d = np.hypot(others[:, 0] - xy[0], others[:, 1] - xy[1])
        return others[d <= self.radius_m]

    def _road(self, network: Any, route: Any) -> RoadLines:
        """Road lines for ``route``, cached while the network and route stay the same."""
        key = (id(network), route.lanes, route.points[0].round(1).tobytes(), len(route.points))
        if key not in self._roads:
            if len(self._roads) > 32:
                self._roads.clear()
            self._roads[key] = road_lines(network, route.points)
        return self._roads[key]

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> Any:
        """Reset the env and start capturing, if the context says this episode records."""
        self._finish_unended()
        obs, info = self.env.reset(seed=seed, options=options)
        ctx = self.context(seed)
        self.episodes_started += 1
        self.log = None
        if ctx.get("record", True):
            self._with_bev = bool(ctx.get("bev", False))
            sc: Any = self.env.unwrapped
            meta = {**self.meta, **{k: v for k, v in ctx.items() if k not in ("record", "bev")}}
            meta["episode_seed"] = -1 if seed is None else int(seed)
            road = self._road(sc.road_network, sc.route)
            episode_id = str(ctx.get("episode_id", f"episode{self.episodes_started:06d}"))
            self.log = EpisodeLog(episode_id, meta, road, self._frame(0, obs, 0.0, {}), sc.dt)
            self._return = 0.0
        self.pending_plan = None
        return obs, info

    def step(self, action: Any) -> Any:
        """Step the env and capture the step; hand the episode over when it ends."""
        obs, reward, term, trunc, info = self.env.step(action)
        if self.log is not None:
            terms = info.get("reward_terms", {})
            rec = self._frame(int(info["steps"]), obs, float(reward), terms)
            plan, self.pending_plan = self.pending_plan, None
            rec.plan = None if plan is None else np.array(plan, dtype=np.float64, copy=True)
            self.log.steps.append(rec)
            self._return += float(reward)
            if term or trunc:
                self.log.outcome = {
                    "termination": info.get("termination"),
                    "success": bool(info.get("is_success", False)),
                    "road_completion": float(info["road_completion"]),
                    "return": self._return,
                    "steps": len(self.log.steps),
                }
                log, self.log = self.log, None
                self.sink(log)
        return obs, reward, term, trunc, info

    def _finish_unended(self) -> None:
        """An episode reset before it ended (e.g. at the end of training): drop it."""
        self.log = None

    def close(self) -> None:
        """Drop an unfinished episode and close the env."""
        self._finish_unended()
        super().close()
