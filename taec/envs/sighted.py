"""The careful driver held to what a learner sees: the ceiling without privilege.

:class:`taec.envs.scripted.CarefulDriver`, the report's ceiling, is privileged twice
over: it reacts to every car on the road, and it knows each car's planned route, so it
knows which cars will cross its path. A learner sees the bird's-eye view: the cars whose
centres lie inside a ``size_px x m_per_px`` square centred on the ego and turned with it
(at t, t-1 and t-2), and nothing of their plans. :class:`SightedDriver` drives the same
way on that information only:

- ``view``: the cars outside the BEV's square do not exist for its decision;
- ``plans=False``: every car whose next junction is still ahead may take any of its
  branches there, and the driver gives way as if it would take each of them.

What it lacks against a learner is the 0.3 s of history from which the BEV lets speeds be
read (the driver reads them exactly). The traffic is unchanged: the hidden cars and plans
are hidden from the driver's decision only, and every other car decides on the whole road
as before (``tests/test_sighted.py``).
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

import numpy as np

from taec.envs.scenarios import ScenarioEnv
from taec.envs.scripted import CarefulDriver, careful_driver
from taec.envs.traffic import TrafficRules

__all__ = ["in_view", "only_in_view", "SightedDriver", "sighted_driver"]


def in_view(env: ScenarioEnv, vehicle: Any) -> bool:
    """True when ``vehicle``'s centre lies inside the ego's BEV square: ego-centred,
    turned with the ego, ``view_m`` metres on a side, ``ego_ahead_fraction`` of it ahead."""
    ego, spec = env.ego, env.bev_spec
    dx, dy = vehicle.position[0] - ego.position[0], vehicle.position[1] - ego.position[1]
    c, s = math.cos(ego.heading), math.sin(ego.heading)
    fwd, lat = c * dx + s * dy, -s * dx + c * dy
    ahead = spec.ego_ahead_fraction * spec.view_m
    return -(spec.view_m - ahead) <= fwd <= ahead and abs(lat) <= spec.view_m / 2


@contextmanager
def only_in_view(env: ScenarioEnv) -> Iterator[None]:
    """Within the block the road holds only the ego and the cars :func:`in_view`; after
    it, the full list again, and the traffic rules' ``held`` flags of the hidden cars as
    they were (they decide the other cars' merges)."""
    road, rules = env.inner.road, env.rules
    vehicles = road.vehicles
    held = dict(rules.held) if rules is not None else {}
    road.vehicles = [v for v in vehicles if v is env.ego or in_view(env, v)]
    try:
        yield
    finally:
        road.vehicles = vehicles
        if rules is not None:
            rules.held = {**held, env.ego: rules.held.get(env.ego, False)}


class SightedDriver(CarefulDriver):
    """The careful driver without the other cars' plans (``plans=False``) and/or beyond
    the BEV's square (``view=True``); module docstring. ``driver(env)`` returns the
    normalised ContinuousAction ``(2,)`` float32 in [-1, 1]."""

    def __init__(self, base: CarefulDriver, view: bool = True, plans: bool = False) -> None:
        super().__init__(base.cruise_mps, base.gap_s, base.idm)
        self.view, self.plans = view, plans

    def _snapshot(self, rules: TrafficRules, env: ScenarioEnv) -> None:
        rules.begin_act()
        if not self.plans:
            rules.register_every_branch(skip=env.ego)

    def __call__(self, env: ScenarioEnv) -> np.ndarray:
        """The action for the current state of ``env``: ``(2,)`` float32 in [-1, 1]."""
        if not self.view:
            return super().__call__(env)
        with only_in_view(env):
            return super().__call__(env)


def sighted_driver(name: str) -> SightedDriver:
    """The careful driver of scenario ``name`` on a learner's information: in view, no
    plans."""
    return SightedDriver(careful_driver(name))
