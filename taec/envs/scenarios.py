"""The paper's three tasks on highway-env: highway, roundabout and intersection.

``make_scenario(name, params)`` returns a gymnasium env with

* action: highway-env's ``ContinuousAction`` in [-1, 1]^2 (acceleration, steering),
  kinematic (not dynamical), ranges and ``speed_range`` from ``params.vehicle``;
  simulation = policy = 10 Hz;
* observation: ``Dict(bev=uint8 (5, H, W), speed=float32 (1,))`` (see
  :mod:`taec.envs.bev`);
* a destination and a route to it, and ``info`` with ``road_completion``,
  ``is_success``, ``termination`` and ``reward_terms``.

highway-env supplies the road, the traffic and the physics, through a thin subclass of
the env registered under each id (``highway-v0``, ``roundabout-v1``,
``intersection-v2``) that switches off its own reward, termination and observation, and
so also fixes the roundabout's crash with continuous actions (its ``_rewards`` tests
``action in [0, 2]`` on an array). Routes, success, rewards and the bird's-eye view are
ours.

What differs between the scenarios (ids, traffic mapping, route, corridor, reward frame,
road raster) is one class each in :mod:`taec.envs.tasks`; this module holds what they
share.

Traffic behaviour on the roundabout and the intersection follows our rules
(:mod:`taec.envs.traffic`: leader on the planned path, no reversing, right of way that
includes the ego, no gridlock), unless ``scenarios.stock_traffic`` is true.

One scenario per process: ``IntersectionEnv`` rewrites ``IDMVehicle`` class attributes
for the whole process (REFERENCE §3), so :func:`make_scenario` refuses a second,
different scenario in the same process.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import highway_env  # noqa: F401  (registers the ids)
import numpy as np
from gymnasium import spaces
from highway_env.envs.common.abstract import AbstractEnv
from highway_env.envs.roundabout_env import RoundaboutEnv

from taec.envs.bev import BevRenderer, BevSpec, RoadRaster, vehicles_array
from taec.envs.core_road import use_core_road
from taec.envs.fast_road import use_fast_road
from taec.envs.reward import StepSignals, reward_terms
from taec.envs.route import Route, RouteTracker
from taec.envs.tasks import STOCK_DENSITY, TASKS, task
from taec.envs.traffic import RULE_VEHICLE_PATH, install_traffic_rules
from taec.params import Params

__all__ = [
    "SCENARIO_IDS",
    "make_scenario",
    "ScenarioEnv",
    "Snapshot",
    "inner_env_class",
    "registered_class",
    "stock_env",
]

SCENARIO_IDS = {name: t.env_id for name, t in TASKS.items()}
"""Our scenario names and the highway-env ids they are built on."""

# The one deliberate process-wide state: which scenario this process runs (see above).
_PROCESS_SCENARIO: list[str] = []


class _NullObservation:
    """Stands in for highway-env's observation: ours is computed by ScenarioEnv."""

    def __init__(self, env: AbstractEnv) -> None:
        self.env = env

    def space(self) -> spaces.Space:
        return spaces.Box(0.0, 0.0, shape=(1,), dtype=np.float32)

    def observe(self) -> np.ndarray:
        return np.zeros(1, dtype=np.float32)


def registered_class(env_id: str) -> type[AbstractEnv]:
    """The highway-env class registered under ``env_id`` (e.g. ``roundabout-v1``)."""
    base = gym.spec(env_id).entry_point
    if isinstance(base, str):
        mod, _, name = base.partition(":")
        base = getattr(__import__(mod, fromlist=[name]), name)
    assert isinstance(base, type) and issubclass(base, AbstractEnv)
    return base


def stock_env(env_id: str, config: dict[str, Any]) -> AbstractEnv:
    """Stock highway-env ``env_id`` built with ``config``, for baselines and benchmarks.

    Unchanged except for the one fix continuous actions need on the roundabout: its
    ``_rewards`` tests ``action in [0, 2]`` on an array and raises, so the lane-change
    term is taken as 0 there.
    """
    base = registered_class(env_id)
    if not issubclass(base, RoundaboutEnv):
        return base(config=config)

    class StockRoundabout(base):  # type: ignore[misc, valid-type]
        def _rewards(self, action: Any) -> dict[str, float]:
            return {
                "collision_reward": self.vehicle.crashed,
                "high_speed_reward": 0.0,
                "lane_change_reward": 0.0,
                "on_road_reward": self.vehicle.on_road,
            }

    return StockRoundabout(config=config)


def inner_env_class(env_id: str) -> type[AbstractEnv]:
    """The class registered for ``env_id``, subclassed to hand over reward, termination
    and observation to :class:`ScenarioEnv` (and to honour the ego/road settings)."""
    base = registered_class(env_id)

    class Inner(base):  # type: ignore[misc, valid-type]
        def define_spaces(self) -> None:
            super().define_spaces()
            self.observation_type = _NullObservation(self)
            self.observation_space = self.observation_type.space()

        def _reward(self, action: Any) -> float:
            return 0.0

        def _rewards(self, action: Any) -> dict[str, float]:
            return {}

        def _is_terminated(self) -> bool:
            return False

        def _is_truncated(self) -> bool:
            return False

        def _info(self, obs: Any, action: Any = None) -> dict[str, Any]:
            return {}

        def _create_road(self) -> None:
            # highway-v0 hard-codes a 30 m/s limit; traffic speeds are drawn from it.
            super()._create_road()
            limit = self.config.get("taec_speed_limit")
            if limit is not None:
                for lanes in self.road.network.graph.values():
                    for group in lanes.values():
                        for lane in group:
                            lane.speed_limit = limit

        def _make_road(self) -> None:
            super()._make_road()
            rules = self.config.get("taec_rules")
            priority = task(rules).priority if rules else None
            if priority is not None:
                install_traffic_rules(self.road, priority)

        def _reset(self) -> None:
            self.taec_steps = 0
            super()._reset()

        def step(self, action: Any) -> Any:
            every = self.config.get("taec_spawn_every_steps")
            if not every:
                return super().step(action)
            # IntersectionEnv.step with the spawn tried once per `every` steps (1 Hz).
            result = AbstractEnv.step(self, action)
            self._clear_vehicles()
            self.taec_steps += 1
            if self.taec_steps % every == 0:
                self._spawn_vehicle(spawn_probability=self.config["spawn_probability"])
            return result

    Inner.__name__ = Inner.__qualname__ = f"Taec{base.__name__}"
    if not hasattr(base, "_create_road"):
        del Inner._create_road
    if not hasattr(base, "_make_road"):
        del Inner._make_road
    return Inner


def inner_config(name: str, params: Params) -> dict[str, Any]:
    """highway-env config for scenario ``name`` (traffic mapping: :mod:`taec.envs.tasks`)."""
    veh, sc, t = params.vehicle, params.scenarios, task(name)
    d = sc.density(name) / STOCK_DENSITY
    rules = t.priority is not None and not sc.stock_traffic
    cfg: dict[str, Any] = {
        "action": {
            "type": "ContinuousAction",
            "acceleration_range": [-veh.accel_max_mps2, veh.accel_max_mps2],
            "steering_range": [-veh.steer_max_rad, veh.steer_max_rad],
            "speed_range": [veh.speed_min_mps, veh.speed_max_mps],
            "dynamical": False,
            "clip": True,
        },
        "observation": {"type": "Kinematics"},  # replaced by _NullObservation
        "simulation_frequency": round(1.0 / veh.dt_s),
        "policy_frequency": round(1.0 / veh.dt_s),
        "duration": 1e9,  # ScenarioEnv counts steps itself (highway-env's clock drifts)
        "offroad_terminal": False,
        "normalize_reward": False,
    }
    if not sc.stock_traffic:
        # our NPC class never reverses; on the highway it is otherwise stock IDM/MOBIL
        cfg["other_vehicles_type"] = RULE_VEHICLE_PATH
    if rules:
        cfg["taec_rules"] = name
    cfg.update(t.traffic_config(d, params))
    return cfg


def make_scenario(name: str, params: Params, fast_road: bool = True) -> ScenarioEnv:
    """Build scenario ``name`` (``highway``, ``roundabout`` or ``intersection``).

    Args:
        name: the scenario.
        params: the validated params (``vehicle``, ``scenarios``, ``reward``, ``bev``).
        fast_road: use :mod:`taec.envs.fast_road` (identical simulation, faster), and on
            top of it the traffic core (:mod:`taec.envs.core_road`) where
            ``scenarios.sim_core`` is ``fast``; False: stock highway-env.

    Raises:
        ValueError: for an unknown name, or a second, different scenario in this process.
    """
    if name not in SCENARIO_IDS:
        raise ValueError(f"unknown scenario {name!r}; accepted: {', '.join(SCENARIO_IDS)}")
    if _PROCESS_SCENARIO and _PROCESS_SCENARIO[0] != name:
        raise ValueError(
            f"this process already runs scenario {_PROCESS_SCENARIO[0]!r}; highway-env "
            f"changes IDMVehicle class attributes process-wide, so run {name!r} in "
            "another process"
        )
    if not _PROCESS_SCENARIO:
        _PROCESS_SCENARIO.append(name)
    return ScenarioEnv(name, params, fast_road=fast_road)


ROUTE_HALF_WIDTH_M = 2.0
"""Points this close to the route are on the road, whatever the lanes say [m]."""


def _wrap_angle(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi


@dataclass(frozen=True)
class Snapshot:
    """The simulation's state at one step, as :meth:`ScenarioEnv.snapshot` reports it."""

    ego: np.ndarray
    """``(5,)`` x, y [m], heading [rad], length, width [m] (highway-env world frame)."""
    speed_mps: float
    others: np.ndarray
    """``(N, 5)`` every other vehicle, as ``ego``."""
    accel_mps2: float
    """The ego's acceleration command of the last step [m/s^2] (0 before the first)."""
    steer_rad: float
    """The ego's steering command of the last step [rad]."""


class ScenarioEnv(gym.Env):
    """One driving task: highway-env underneath, our route, reward and observation on top.

    Use :func:`make_scenario` rather than this class directly.
    """

    metadata = {"render_modes": []}

    def __init__(self, name: str, params: Params, fast_road: bool = True) -> None:
        self.name = name
        self.task = task(name)
        self.params = params
        self.inner = inner_env_class(SCENARIO_IDS[name])(config=inner_config(name, params))
        if fast_road and params.scenarios.sim_core == "fast":
            use_core_road(self.inner)
        elif fast_road:
            use_fast_road(self.inner)
        bp = params.bev
        self.bev_spec = BevSpec(size_px=bp.size_px, m_per_px=bp.m_per_px)
        self.bev = BevRenderer(self.bev_spec, None, history=max(1, bp.ego_history))
        v_max = params.vehicle.speed_max_mps
        self.observation_space = spaces.Dict(
            {
                "bev": spaces.Box(0, 255, shape=self.bev_spec.shape, dtype=np.uint8),
                "speed": spaces.Box(0.0, v_max, shape=(1,), dtype=np.float32),
            }
        )
        self.action_space = spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
        self.dt = params.vehicle.dt_s
        duration = getattr(params.scenarios, name).duration_s
        self.max_steps = int(round(duration / self.dt))
        self._raster_cache: dict[Any, Any] = {}
        self._lanes: list[Any] = []
        self._lanes_key: int | None = None
        self.route: Route | None = None
        self.tracker: RouteTracker | None = None
        self.rules: Any = None
        self.steps = 0
        self._last_accel = 0.0

    # ----------------------------------------------------------------- set-up
    @property
    def ego(self) -> Any:
        """The controlled highway-env vehicle."""
        return self.inner.vehicle

    def _build_route(self) -> Route:
        net = self.inner.road.network
        ego = self.ego
        start = ego.lane_index
        s0 = float(net.get_lane(start).local_coordinates(ego.position)[0])
        return self.task.route(net, start, s0, self.params)

    def _road_raster(self, route: Route) -> Any:
        cell = self.bev_spec.m_per_px / 2.0
        bounds = self.task.raster_bounds(self.inner.road, route, self.bev_spec.view_m)
        if bounds is not None:
            return RoadRaster.from_network(self.inner.road.network, route.lanes, cell, bounds)
        key = route.lanes
        if key not in self._raster_cache:  # fixed geometry: rasterise once per route
            self._raster_cache[key] = RoadRaster.from_network(
                self.inner.road.network, route.lanes, cell
            )
        return self._raster_cache[key]

    def _apply_scenario_settings(self) -> None:
        sc = self.params.scenarios
        veh = self.params.vehicle
        ego = self.ego
        cfg = getattr(sc, self.name)
        ego.speed = float(np.clip(cfg.ego_speed_mps, veh.speed_min_mps, veh.speed_max_mps))
        if getattr(cfg, "approach_m", None) is not None:
            self._move_ego_before_junction(cfg.approach_m)
        self.task.after_reset(self.inner.road, ego, sc.density(self.name) / STOCK_DENSITY)

    def _move_ego_before_junction(self, approach_m: float) -> None:
        """Put the ego ``approach_m`` before the end of its lane, and drop the NPCs
        within highway-env's 15 m spawn spacing of it (its own spawn rule)."""
        ego = self.ego
        lane = self.inner.road.network.get_lane(ego.lane_index)
        s = max(lane.length - approach_m, 0.0)
        ego.position = lane.position(s, 0.0)
        ego.heading = lane.heading_at(s)
        road = self.inner.road
        for v in [v for v in road.vehicles if v is not ego]:
            if float(np.linalg.norm(v.position - ego.position)) < 15.0:
                road.vehicles.remove(v)

    # ------------------------------------------------------------------ API
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        """Start an episode; the same seed gives the same episode."""
        super().reset(seed=seed)
        self.inner.reset(seed=seed)
        self._apply_scenario_settings()
        self.route = self._build_route()
        self.tracker = RouteTracker(self.route, corridor_m=self._corridor_m)
        self.tracker.reset(self.ego.position)
        self.rules = getattr(self.inner.road, "taec_rules", None)
        if self.rules is not None:
            self.rules.ego = self.ego
            self.rules.ego_route = self.route.lanes
        self.bev.reset(self._road_raster(self.route))
        self.steps = 0
        self._last_accel = 0.0
        obs = self._observe()
        return obs, self._info(None, {})

    def step(
        self, action: np.ndarray
    ) -> tuple[dict[str, np.ndarray], float, bool, bool, dict[str, Any]]:
        """Advance one simulation step (dt) with a normalised ContinuousAction."""
        assert self.tracker is not None, "call reset() first"
        act = np.asarray(action, dtype=np.float64).reshape(2)
        before = self.tracker.progress_m
        self.inner.step(act)
        self.steps += 1
        ego = self.ego
        progress = self.tracker.update(ego.position)
        termination = self._termination()
        accel = float(ego.action.get("acceleration", 0.0)) if ego.action else 0.0
        jerk = (accel - self._last_accel) / self.dt
        self._last_accel = accel
        lateral, lane_width, heading_error = self._offsets()
        terms = reward_terms(
            StepSignals(
                progress_delta_m=progress - before,
                lateral_offset_m=lateral,
                lane_width_m=lane_width,
                speed_mps=float(ego.speed),
                speed_max_mps=self.params.vehicle.speed_max_mps,
                heading_error_rad=heading_error,
                jerk_mps3=jerk,
                termination=termination,
            ),
            self.params.reward,
        )
        reward = float(sum(terms.values()))
        obs = self._observe()
        terminated = termination in ("success", "crash", "off_road")
        truncated = termination == "timeout"
        return obs, reward, terminated, truncated, self._info(termination, terms)

    # -------------------------------------------------------------- helpers
    @property
    def _corridor_m(self) -> float:
        return self.task.corridor_m(self.params)

    def _offsets(self) -> tuple[float, float, float]:
        """(lateral offset [m], lane width [m], heading error [rad]) for the reward.

        On the highway they are taken from the ego's current lane (every lane is on the
        route); elsewhere from the route itself, so driving off it earns nothing.
        """
        assert self.tracker is not None
        ego = self.ego
        lane = ego.lane
        s_lane, lat = lane.local_coordinates(ego.position)
        width = float(lane.width_at(s_lane))
        if self.task.whole_road:
            return float(lat), width, _wrap_angle(float(ego.heading - lane.heading_at(s_lane)))
        return (
            self.tracker.lateral_m,
            width,
            _wrap_angle(float(ego.heading) - self.tracker.heading_rad),
        )

    def footprint(self) -> np.ndarray:
        """The ego's four corners and centre in world coordinates, ``(5, 2)`` [m]."""
        ego = self.ego
        c, s = math.cos(ego.heading), math.sin(ego.heading)
        fwd = np.array([c, s]) * ego.LENGTH / 2.0
        left = np.array([-s, c]) * ego.WIDTH / 2.0
        p = np.asarray(ego.position, dtype=np.float64)
        return np.stack([p + fwd + left, p + fwd - left, p - fwd + left, p - fwd - left, p])

    def is_off_road(self) -> bool:
        """True when any corner (or the centre) of the ego's footprint is off every lane.

        A point within ``ROUTE_HALF_WIDTH_M`` of the route is on the road too: where
        highway-env's roundabout entries and exits stop short of the ring, its lanes leave
        gaps that the route bridges (taec.envs.route) and that a car driving it crosses.

        Exact: a point counts as on the road when some lane's ``on_lane`` accepts it. The
        road raster only prunes: a point whose neighbourhood (two cells each way) is all
        road needs no lane test; the rest are tested against the ego's lane first, then
        against every lane.
        """
        raster = self.bev.road
        assert raster is not None, "call reset() first"
        pts = self.footprint()
        off = 2.0 * raster.m_per_cell
        ring = np.array(
            [
                [0, 0],
                [off, 0],
                [-off, 0],
                [0, off],
                [0, -off],
                [off, off],
                [off, -off],
                [-off, off],
                [-off, -off],
            ]
        )
        vals = raster.value_at((pts[:, None, :] + ring[None]).reshape(-1, 2)).reshape(len(pts), -1)
        unsure = np.flatnonzero(np.any(vals == 0, axis=1))
        if unsure.size == 0:
            return False
        lanes = [self.ego.lane, *self._all_lanes]
        off_lanes = [i for i in unsure if not any(lane.on_lane(pts[i]) for lane in lanes)]
        if not off_lanes or self.route is None or self.tracker is None:
            return bool(off_lanes)
        # The route is road too: it bridges the gaps highway-env leaves between lanes.
        p = self.tracker.progress_m
        d = self.route.distance(pts[off_lanes], p - 10.0, p + 10.0)
        return bool(np.any(d > ROUTE_HALF_WIDTH_M))

    @property
    def _all_lanes(self) -> list[Any]:
        net = self.inner.road.network
        key = id(net)
        if self._lanes_key != key:
            self._lanes = [ln for tos in net.graph.values() for g in tos.values() for ln in g]
            self._lanes_key = key
        return self._lanes

    def _termination(self) -> str | None:
        assert self.tracker is not None and self.route is not None
        if self.ego.crashed:
            return "crash"
        if self.is_off_road() or not self.tracker.in_corridor:
            return "off_road"
        if self.tracker.progress_m >= self.route.length - self.params.scenarios.goal_tolerance_m:
            return "success"
        if self.steps >= self.max_steps:
            return "timeout"
        return None

    def _observe(self) -> dict[str, np.ndarray]:
        ego = self.ego
        others = vehicles_array(self.inner.road.vehicles, exclude=ego)
        bev = self.bev.render(ego.position, ego.heading, others)
        v = np.clip(ego.speed, 0.0, self.params.vehicle.speed_max_mps)
        return {"bev": bev, "speed": np.array([v], dtype=np.float32)}

    def _info(self, termination: str | None, terms: dict[str, float]) -> dict[str, Any]:
        assert self.tracker is not None and self.route is not None
        ego = self.ego
        return {
            "scenario": self.name,
            "road_completion": self.tracker.completion(self.params.scenarios.goal_tolerance_m),
            "progress_m": self.tracker.progress_m,
            "route_length_m": self.route.length,
            "is_success": termination == "success",
            "termination": termination,
            "reward_terms": terms,
            "steps": self.steps,
            "time_s": self.steps * self.dt,
            "ego_xy": (float(ego.position[0]), float(ego.position[1])),
            "ego_heading": float(ego.heading),
            "speed_mps": float(ego.speed),
            "crashed": bool(ego.crashed),
            "route_offset_m": self.tracker.lateral_m,
        }

    def snapshot(self) -> Snapshot:
        """What the simulation shows now: the ego, the other vehicles, the ego's controls.

        For observers (the recorder) that must not reach into highway-env's objects.
        """
        ego = self.ego
        action = ego.action or {}
        return Snapshot(
            ego=np.array(
                [ego.position[0], ego.position[1], ego.heading, ego.LENGTH, ego.WIDTH],
                dtype=np.float64,
            ),
            speed_mps=float(ego.speed),
            others=vehicles_array(self.inner.road.vehicles, exclude=ego),
            accel_mps2=float(action.get("acceleration", 0.0)),
            steer_rad=float(action.get("steering", 0.0)),
        )

    @property
    def road_network(self) -> Any:
        """The highway-env road network of the current episode (lanes, for drawing)."""
        return self.inner.road.network

    def close(self) -> None:
        """Close highway-env underneath."""
        self.inner.close()
