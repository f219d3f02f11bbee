"""The three tasks as units: one class per scenario, after highway-env's one subclass per env.

Everything that differs between the highway, the roundabout and the intersection lives
here, so that :class:`taec.envs.scenarios.ScenarioEnv` has no ``if name == ...`` branch:
the highway-env id, how ``traffic_density`` maps onto that env's own traffic config, the
right-of-way rules, how the route is found, the route corridor, which frame the reward's
lateral and heading terms use, how the road is rasterised, what happens after a reset,
and the reference drivers' cruise speeds. A new scenario is one subclass plus its name in
``taec/params.py`` (``_SCENARIO_NAMES``) and its params block; ``tests/test_tasks.py``
checks that the two lists agree.

Traffic density: d = ``scenarios.density(name)`` (the scenario's own ``traffic_density``,
else ``scenarios.traffic_density``), as a multiple of :data:`STOCK_DENSITY`, the level at
which each scenario reproduces highway-env's stock traffic:

* highway: ``vehicles_density = d / 0.3`` (highway-env's spacing factor) with its
  default 50 vehicles; d = 0 spawns none;
* roundabout: keeps the first ``round(5 * min(d / 0.3, 1))`` of the 5 stock vehicles
  (more than stock is not supported: there are no more spawn slots);
* intersection: ``initial_vehicle_count = round(10 * d / 0.3)`` and
  ``spawn_probability = min(1, 0.6 * d / 0.3)``, tried once per second of simulated
  time as stock highway-env does at its 1 Hz policy step (we step at 10 Hz). Measured
  (``tests/test_traffic.py``): the same new cars per second as stock intersection-v2.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any, ClassVar

from taec.envs.route import Route, build_route
from taec.envs.traffic import intersection_priority, roundabout_priority
from taec.params import Params

__all__ = ["STOCK_DENSITY", "Task", "Highway", "Roundabout", "Intersection", "TASKS", "task"]

STOCK_DENSITY = 0.3
"""``traffic_density`` at which every scenario has highway-env's own default traffic."""


class Task:
    """What one scenario is; subclasses override where theirs differs from the default,
    a route from the ego's lane to ``scenarios.<name>.exit`` through highway-env's road
    network, with our traffic rules."""

    name: ClassVar[str]
    env_id: ClassVar[str]
    """The highway-env id the scenario is built on."""
    priority: ClassVar[Callable[..., Any] | None] = None
    """Lane priorities of our right-of-way rules (taec.envs.traffic), or None for none."""
    whole_road: ClassVar[bool] = False
    """True when every lane is on the route (the highway): no corridor, and the reward's
    lateral and heading terms are measured from the ego's current lane."""
    follower_cruise_mps: ClassVar[float]
    """The simple scripted follower's cruise speed [m/s] (previews, the ceiling)."""
    careful_cruise_mps: ClassVar[float]
    """The careful reference driver's desired speed [m/s]."""

    def traffic_config(self, density: float, params: Params) -> dict[str, Any]:
        """highway-env config keys for traffic at ``density`` x stock (module docstring)."""
        return {}

    def route(self, net: Any, start: Any, s0: float, params: Params) -> Route:
        """The route from lane ``start`` at arc length ``s0`` [m] to the scenario's exit."""
        cfg = getattr(params.scenarios, self.name)
        path = net.shortest_path(start[1], cfg.exit)
        if not path or path[-1] != cfg.exit:
            raise ValueError(f"{self.name}: no route from {start} to exit {cfg.exit!r}")
        last = net.get_lane((path[-2], path[-1], 0)) if len(path) > 1 else net.get_lane(start)
        end = min(cfg.exit_distance_m, last.length)
        if len(path) == 1:
            end = s0 + end
        return build_route(net, start, s0, path[1:], end)

    def corridor_m(self, params: Params) -> float:
        """How far from the route the ego may be before the episode ends ``off_road`` [m]."""
        return math.inf if self.whole_road else params.scenarios.route_corridor_m

    def after_reset(self, road: Any, ego: Any, density: float) -> None:
        """Adjust highway-env's fresh episode (``road``, ``ego``) for ``density`` x stock."""

    def raster_bounds(self, road: Any, route: Route, margin_m: float) -> Any:
        """Bounds ``(x0, y0, x1, y1)`` [m] to rasterise the road in, or None for the whole
        route's lanes (rasterised once per route and cached)."""
        return None


class Highway(Task):
    """highway-v0: a straight multi-lane road; the route is 250 m of it, any lane."""

    name, env_id = "highway", "highway-v0"
    whole_road = True
    follower_cruise_mps, careful_cruise_mps = 11.0, 12.0

    def traffic_config(self, density: float, params: Params) -> dict[str, Any]:
        hw = params.scenarios.highway
        return {
            "lanes_count": hw.lanes,
            "vehicles_count": 50 if density > 0 else 0,
            "vehicles_density": max(density, 1e-6),
            "taec_speed_limit": hw.speed_limit_mps,
        }

    def route(self, net: Any, start: Any, s0: float, params: Params) -> Route:
        return build_route(net, start, s0, [], s0 + params.scenarios.highway.route_length_m)

    def raster_bounds(self, road: Any, route: Route, margin_m: float) -> Any:
        # The lanes are 10 km long: rasterise only what an episode can see.
        xs = route.points[:, 0]
        lanes = road.network.graph
        ys = [lane.position(0, 0)[1] for tos in lanes.values() for g in tos.values() for lane in g]
        half = 2.5 + margin_m
        return (xs.min() - margin_m, min(ys) - half, xs.max() + margin_m, max(ys) + half)


class Roundabout(Task):
    """roundabout-v1: enter from the south, leave by ``scenarios.roundabout.exit``."""

    name, env_id = "roundabout", "roundabout-v1"
    priority = staticmethod(roundabout_priority)
    follower_cruise_mps, careful_cruise_mps = 7.0, 8.0
    STOCK_VEHICLES = 5

    def after_reset(self, road: Any, ego: Any, density: float) -> None:
        keep = round(self.STOCK_VEHICLES * min(density, 1.0))
        others = [v for v in road.vehicles if v is not ego]
        for v in others[keep:]:
            road.vehicles.remove(v)


class Intersection(Task):
    """intersection-v2: the left turn to ``scenarios.intersection.exit``."""

    name, env_id = "intersection", "intersection-v2"
    priority = staticmethod(intersection_priority)
    follower_cruise_mps, careful_cruise_mps = 7.0, 8.0

    def traffic_config(self, density: float, params: Params) -> dict[str, Any]:
        cfg: dict[str, Any] = {
            "initial_vehicle_count": round(10 * density),
            "spawn_probability": min(1.0, 0.6 * density),
            "destination": params.scenarios.intersection.exit,
        }
        if not params.scenarios.stock_traffic:
            cfg["taec_spawn_every_steps"] = round(1.0 / params.vehicle.dt_s)
        return cfg


TASKS: dict[str, Task] = {t.name: t for t in (Highway(), Roundabout(), Intersection())}
"""Every scenario, by name."""


def task(name: str) -> Task:
    """The :class:`Task` called ``name``; ``ValueError`` naming the accepted ones if none."""
    try:
        return TASKS[name]
    except KeyError:
        raise ValueError(f"unknown scenario {name!r}; accepted: {', '.join(TASKS)}") from None
