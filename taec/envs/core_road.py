"""The traffic core: highway-env's IDM/MOBIL traffic stepped as arrays, bit for bit.

:class:`CoreRoad` is a :class:`~taec.envs.fast_road.FastRoad` whose ``act`` and ``step``
run every IDM/MOBIL car of the road through the compiled kernels of
:mod:`taec.envs.core_kernels` instead of one Python object at a time (about 0.2 ms a
car and step before). The highway-env objects stay the API and the state: each call
gathers the cars' state from them into arrays, runs the kernels, and writes the result
back (positions in place, as ``Vehicle.step``'s ``+=``), so spawning, the ego's
actions, observation and recording are unchanged.

What runs where, per step:

1. ``act``: the cars' local coordinates on every lane, ``follow_road`` (stock Python,
   only for a car past its lane's end: it may draw from the road's RNG), MOBIL and IDM
   (:func:`~taec.envs.core_kernels.act_kernel`, with IDM's powers from NumPy: see that
   module), then the lane-keeping steering vectorised in NumPy.
2. ``step``, for every vehicle, the ego's bicycle included: RuleVehicle's no-reversing
   floor and ``clip_actions`` in NumPy, the bicycle's slip angle from NumPy's
   tan/arctan, the rest of ``Vehicle.step`` and the closest-lane search in
   :func:`~taec.envs.core_kernels.step_kernel`. Pairs whose rectangles may touch then
   go through the stock ``handle_collisions``, in the stock order.

**Why numba, and NumPy for four functions.** The kernels are branchy loops over pairs of
cars (neighbour search, MOBIL's six IDM evaluations, the abort rule that reads other
cars' decisions of the same pass): vectorising them in NumPy would cost dozens of
ufunc calls of a few elements each. numba compiles them as written. But on this
machine NumPy computes float64 ``power``, ``tan``, ``arctan`` and ``arcsin`` with SVML,
which differs from numba's libm in the last bit, and a bit-identical trajectory needs
highway-env's (NumPy's) values; so those four run in NumPy, over every car at once.

The core applies when the road is a plain highway-env ``Road`` on straight lanes whose
cars are IDM/MOBIL NPCs (:class:`~taec.envs.traffic.RuleVehicle`, ScalarIDMVehicle or
stock IDMVehicle, without a lane-specific route) and plain ``Vehicle`` egos, with no
traffic rules, road objects or history. Otherwise (the roundabout and the intersection
today: their NPCs follow :mod:`taec.envs.traffic`'s rules) ``act`` and ``step`` are
FastRoad's, which are stock's results. :attr:`CoreRoad.core_steps` counts which path
each step took.

Use :func:`use_core_road` on a constructed env (``scenarios.sim_core: fast``);
``scenarios.sim_core: reference`` keeps FastRoad, the reference the core is tested
against (``tests/test_core_road.py``, ``python -m taec.envs.core_check``).
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass
from typing import Any

import numpy as np
from highway_env.road.lane import StraightLane
from highway_env.road.road import LaneIndex, Road
from highway_env.vehicle.behavior import IDMVehicle
from highway_env.vehicle.controller import ControlledVehicle
from highway_env.vehicle.kinematics import Vehicle

from taec.envs import core_kernels as K
from taec.envs.fast_road import FastRoad, use_fast_road
from taec.envs.scalar_idm import ScalarIDMVehicle
from taec.envs.traffic import RuleVehicle

__all__ = ["CoreRoad", "LaneTable", "lane_table", "make_road_core", "use_core_road"]

NPC_CLASSES: tuple[type, ...] = (RuleVehicle, ScalarIDMVehicle, IDMVehicle)
"""The IDM/MOBIL classes the core steps (exact types: a subclass may change the model)."""

_STEER_CONSTANTS = ("KP_LATERAL", "KP_HEADING", "MAX_STEERING_ANGLE", "MAX_SPEED", "MIN_SPEED")
_INSTANCE_OVERRIDES = frozenset(K.NPC_CONSTANTS) | frozenset(_STEER_CONSTANTS) | {"WIDTH"}
_QUARTER_PI = np.pi / 4
_MAX_REPLAYS = 6


@dataclass(frozen=True)
class LaneTable:
    """One road network's straight lanes as arrays, for the kernels."""

    network: Any
    lanes: list[Any]
    """The lane objects, in ``RoadNetwork.graph`` iteration order."""
    keys: list[LaneIndex]
    """Their indices ``(from, to, id)``."""
    index: dict[LaneIndex, int]
    """Lane index -> row."""
    table: np.ndarray
    """``(m, 15)``: :data:`~taec.envs.core_kernels.LANE_FIELDS`."""


def lane_table(road: Road) -> LaneTable | None:
    """The lane table of ``road``'s network, or None where the core does not apply: a
    lane that is not a stock ``StraightLane``, or a neighbour search that would also
    look at connected lanes (``neighbour_vehicles_connected_lanes`` across roads)."""
    graph = road.network.graph
    lanes, keys = [], []
    for a, tos in graph.items():
        for b, group in tos.items():
            for i, lane in enumerate(group):
                if type(lane) is not StraightLane:
                    return None
                lanes.append(lane)
                keys.append((a, b, i))
    if not lanes:
        return None
    if getattr(road, "neighbour_vehicles_connected_lanes", False):
        for a, b, _ in keys:
            if graph.get(b) or any(a in tos for tos in graph.values()):
                return None  # stock would search the next/previous roads too
    roads = {k[:2]: r for r, k in enumerate(dict.fromkeys(k[:2] for k in keys))}
    index = {k: r for r, k in enumerate(keys)}
    rows = []
    for (a, b, i), lane in zip(keys, lanes, strict=True):
        n_road = len(graph[a][b])
        limit = lane.speed_limit
        rows.append(
            [
                *lane.start,
                *lane.direction,
                *lane.direction_lateral,
                lane.length,
                lane.width,
                lane.heading,
                lane.VEHICLE_LENGTH,
                1.0 if lane.forbidden else 0.0,
                np.nan if limit is None else limit,
                roads[(a, b)],
                index[(a, b, i - 1)] if i > 0 else -1,
                index[(a, b, i + 1)] if i < n_road - 1 else -1,
            ]
        )
    table = np.ascontiguousarray(np.array(rows, dtype=np.float64))
    return LaneTable(road.network, lanes, keys, index, table)


def _class_constants(cls: type) -> np.ndarray:
    return np.array([float(getattr(cls, name)) for name in K.NPC_CONSTANTS])


def _power_replay(run: Any, rec: np.ndarray) -> tuple[Any, np.ndarray]:
    """Run ``run(rec, st)`` until every power it used came from NumPy (module docstring
    of :mod:`taec.envs.core_kernels`); returns its result and the (maybe grown) record."""
    st = np.zeros(3, dtype=np.int64)
    for _ in range(_MAX_REPLAYS):
        st[0] = 0
        st[2] = 0
        out = run(rec, st)
        if st[2] == 0:
            return out, rec
        if st[2] == 2:  # full: grow and record again from scratch
            rec = np.zeros((2 * max(int(st[0]), rec.shape[0]), 3))
            st[1] = 0
            continue
        k = int(st[1])
        rec[:k, 2] = np.power(rec[:k, 0], rec[:k, 1])
    raise RuntimeError("traffic core: IDM powers did not settle; use scenarios.sim_core: reference")


@dataclass
class _Plan:
    """What the core knows of one vehicle list, rebuilt when the list changes."""

    vehicles: list[Any]
    """A copy of ``road.vehicles`` (compared element by element, by identity)."""
    table: LaneTable
    cls: type[IDMVehicle]
    """The NPCs' class."""
    npc: np.ndarray
    """``(n,)`` bool: the rows the core steps."""
    rows: np.ndarray
    """``(m,)`` int: the NPC rows."""
    cars: list[Any]
    """The NPCs, in road order."""
    others: list[Any]
    """The other vehicles (plain ``Vehicle`` egos), in road order: they act as stock
    (their action is set from outside) and step on the core."""
    other_rows: np.ndarray
    """``(k,)`` int: their rows."""
    const: np.ndarray
    delta: np.ndarray
    controlled: np.ndarray
    lane_change: np.ndarray
    diagonal: np.ndarray
    length: np.ndarray
    width: np.ndarray


class CoreRoad(FastRoad):
    """A FastRoad whose IDM/MOBIL traffic is stepped by the compiled core (module
    docstring); anything the core does not cover runs as FastRoad.

    The core decides once per vehicle list whether it applies: a vehicle's class, route
    and constants are read when it joins the road's list (``road.vehicles``).
    """

    def _core_init(self) -> None:
        """Set up the core's caches; returns None."""
        self._core_table: LaneTable | None = None
        self._core_plan: _Plan | None = None
        self._core_rec = np.zeros((256, 3))
        self.core_steps: Counter[str] = Counter()
        """How many ``act``/``step`` calls ran on the core and how many fell back, and
        what the core met: lane changes decided (MOBIL or an abort), ``follow_road``
        calls, car pairs handed to the stock collision check."""

    # ------------------------------------------------------------- applicability
    def _table(self) -> LaneTable | None:
        t = self._core_table
        lanes = [ln for tos in self.network.graph.values() for g in tos.values() for ln in g]
        if t is None or t.network is not self.network or t.lanes != lanes:
            self._core_table = t = lane_table(self)
        return t

    def _plan(self) -> _Plan | None:
        """The core's plan for the current vehicle list, or None where it does not apply."""
        if getattr(self, "taec_rules", None) is not None or self.objects or self.record_history:
            return None
        plan = self._core_plan
        table = self._table()
        if table is None:
            return None
        if plan is not None and plan.table is table and plan.vehicles == self.vehicles:
            return plan
        self._core_plan = plan = _new_plan(list(self.vehicles), table)
        return plan

    # ------------------------------------------------------------------- act
    def act(self) -> None:
        """Decide every vehicle's action: the NPCs on the core, others stock; returns None."""
        plan = self._plan()
        if plan is None:
            self.core_steps["act_fallback"] += 1
            super().act()
            return
        self.core_steps["act_core"] += 1
        table, vs, npc, cls = plan.table, plan.vehicles, plan.npc, plan.cls
        idx = table.index
        n = len(vs)
        xy = np.array([v.position for v in vs], dtype=np.float64).reshape(n, 2)
        x, y = np.ascontiguousarray(xy[:, 0]), np.ascontiguousarray(xy[:, 1])
        lane = np.array([idx[v.lane_index] for v in vs], dtype=np.int64)
        target = lane.copy()
        target[plan.rows] = [idx[v.target_lane_index] for v in plan.cars]
        speed = np.array([v.speed for v in vs], dtype=np.float64)
        heading = np.array([v.heading for v in vs], dtype=np.float64)
        crashed = np.array([v.crashed for v in vs], dtype=np.bool_)
        active = npc & ~crashed
        s, lat = K.local_coordinates(table.table, x, y)
        followed = target.copy()
        ended = np.flatnonzero(K.after_end_mask(table.table, s, target, active)).tolist()
        self.core_steps["follow_road"] += len(ended)
        for i in ended:
            v = vs[i]
            v.follow_road()  # stock: next_lane may draw from the road's RNG
            followed[i] = idx[v.target_lane_index]
        target_speed = np.array([getattr(v, "target_speed", 0) for v in vs], dtype=np.float64)
        timer = np.zeros(n)
        timer[plan.rows] = [v.timer for v in plan.cars]

        def run(rec: np.ndarray, st: np.ndarray) -> Any:
            return K.act_kernel(
                table.table, s, lat, lane, target, followed, speed, heading, target_speed,
                timer, plan.delta, npc, plan.controlled, crashed, plan.lane_change,
                plan.const, rec, st,
            )  # fmt: skip

        (new_target, acc, new_timer), self._core_rec = _power_replay(run, self._core_rec)
        rows = np.flatnonzero(active)
        self.core_steps["lane_changes_decided"] += int(np.sum(new_target[rows] != followed[rows]))
        steer = self._steering(cls, table, rows, new_target, lat, speed, heading)
        keys = table.keys
        for i, st_, a, tg, tm in zip(
            rows.tolist(),
            steer.tolist(),
            acc[rows].tolist(),
            new_target[rows].tolist(),
            new_timer[rows].tolist(),
            strict=True,
        ):
            v = vs[i]
            v.target_lane_index = keys[tg]
            v.timer = tm
            v.action = {"steering": st_, "acceleration": a}
        for v in plan.others:
            v.act()

    @staticmethod
    def _steering(
        cls: type[IDMVehicle],
        table: LaneTable,
        rows: np.ndarray,
        target: np.ndarray,
        lat: np.ndarray,
        speed: np.ndarray,
        heading: np.ndarray,
    ) -> np.ndarray:
        """``ControlledVehicle.steering_control`` of ``rows`` towards their target lanes,
        clipped as ``IDMVehicle.act`` clips it, vectorised [rad] ``(len(rows),)``."""
        tg = target[rows]
        lat_t = lat[tg, rows]
        v = speed[rows]
        nz = np.where(np.abs(v) > 1e-2, v, np.where(v >= 0, 1e-2, -1e-2))
        lane_heading = table.table[tg, 8]  # a straight lane's heading_at is its heading
        lateral_speed = -cls.KP_LATERAL * lat_t
        heading_cmd = np.arcsin(_clip(lateral_speed / nz, -1, 1))
        heading_ref = lane_heading + _clip(heading_cmd, -_QUARTER_PI, _QUARTER_PI)
        err = ((heading_ref - heading[rows]) + np.pi) % (2 * np.pi) - np.pi
        rate = cls.KP_HEADING * err
        slip = np.arcsin(_clip(cls.LENGTH / 2 / nz * rate, -1, 1))
        angle = np.arctan(2 * np.tan(slip))
        lim = cls.MAX_STEERING_ANGLE
        return _clip(_clip(angle, -lim, lim), -lim, lim)

    # ------------------------------------------------------------------ step
    def step(self, dt: float) -> None:
        """Step every vehicle by ``dt`` [s] (NPCs on the core), then the collision
        checks (stock code on the pairs that can touch); returns None."""
        plan = self._plan()
        if plan is None:
            self.core_steps["step_fallback"] += 1
            super().step(dt)
            return
        self.core_steps["step_core"] += 1
        cls, cars, npc = plan.cls, plan.vehicles, plan.npc
        m = len(cars)
        xy = np.array([v.position for v in cars], dtype=np.float64).reshape(m, 2)
        speed = np.array([v.speed for v in cars], dtype=np.float64)
        heading = np.array([v.heading for v in cars], dtype=np.float64)
        crashed = np.array([v.crashed for v in cars], dtype=np.bool_)
        actions = [v.action for v in cars]
        acc = np.array([a["acceleration"] for a in actions], dtype=np.float64)
        steer = np.array([a["steering"] for a in actions], dtype=np.float64)
        impacts = [v.impact for v in cars]
        has_impact = np.array([im is not None for im in impacts], dtype=np.bool_)
        imp = np.zeros((m, 2))
        for k in np.flatnonzero(has_impact).tolist():
            imp[k] = impacts[k]
        # the egos' speed range is their own (ContinuousAction sets it on the instance)
        v_max, v_min = np.full(m, float(cls.MAX_SPEED)), np.full(m, float(cls.MIN_SPEED))
        for k in plan.other_rows.tolist():
            v_max[k], v_min[k] = cars[k].MAX_SPEED, cars[k].MIN_SPEED
        no_reverse = npc & (cls is RuleVehicle)
        # RuleVehicle.step: no reversing (a >= -v / dt), for a car that is not crashed
        floor = -np.where(0.0 > speed, 0.0, speed) / dt  # -max(v, 0.0) / dt
        clamp = no_reverse & ~crashed
        acc = np.where(clamp & (floor > acc), floor, acc)
        # Vehicle.clip_actions
        steer = np.where(crashed, 0.0, steer)
        acc = np.where(crashed, -1.0 * speed, acc)
        top, low = 1.0 * (v_max - speed), 1.0 * (v_min - speed)
        over = speed > v_max
        acc = np.where(over & (top < acc), top, acc)
        acc = np.where(~over & (speed < v_min) & (low > acc), low, acc)
        beta = np.arctan(1 / 2 * np.tan(steer))
        x, y, h, v, c, lane = K.step_kernel(
            plan.table.table, np.ascontiguousarray(xy[:, 0]), np.ascontiguousarray(xy[:, 1]),
            heading, speed, acc, beta, np.ascontiguousarray(imp[:, 0]),
            np.ascontiguousarray(imp[:, 1]), has_impact, crashed, no_reverse,
            plan.length / 2, dt,
        )  # fmt: skip
        keys, lanes = plan.table.keys, plan.table.lanes
        for car, action, st_, a, xx, yy, hh, vv, ln in zip(
            cars, actions, steer.tolist(), acc.tolist(), x.tolist(), y.tolist(), h.tolist(),
            v.tolist(), lane.tolist(), strict=True,
        ):  # fmt: skip
            action["steering"] = st_
            action["acceleration"] = a
            position = car.position  # in place, as Vehicle.step's +=
            position[0] = xx
            position[1] = yy
            car.heading = hh
            car.speed = vv
            car.lane_index = keys[ln]
            car.lane = lanes[ln]
        for car in plan.cars:
            car.timer += dt  # IDMVehicle.step
        for k in np.flatnonzero(has_impact).tolist():
            cars[k].impact = None
            cars[k].crashed = True
        self._collisions(plan, dt)

    def _collisions(self, plan: _Plan, dt: float) -> None:
        """The stock collision loop, run only on the pairs whose rectangles may touch."""
        vs = plan.vehicles
        n = len(vs)
        xy = np.array([v.position for v in vs], dtype=np.float64).reshape(n, 2)
        x, y = np.ascontiguousarray(xy[:, 0]), np.ascontiguousarray(xy[:, 1])
        speed = np.array([v.speed for v in vs], dtype=np.float64)
        pairs = K.collision_candidates(x, y, plan.diagonal, speed, dt)
        if not len(pairs):
            return
        heading = np.array([v.heading for v in vs], dtype=np.float64)
        apart = K.separated(pairs, x, y, heading, speed, plan.length, plan.width, dt)
        near = pairs[~apart].tolist()
        self.core_steps["stock_collision_checks"] += len(near)
        for i, j in near:
            vs[i].handle_collisions(vs[j], dt)


def _new_plan(vs: list[Any], table: LaneTable) -> _Plan | None:
    """The core's :class:`_Plan` for vehicles ``vs``, or None where it does not apply:
    a vehicle that is neither a plain ``Vehicle`` nor an NPC of one class of
    :data:`NPC_CLASSES`, an NPC on a lane-specific route or with its own constants, or
    a vehicle off the lane table."""
    npc = np.zeros(len(vs), dtype=np.bool_)
    cls: type[IDMVehicle] | None = None
    for i, v in enumerate(vs):
        t = type(v)
        if getattr(v, "lane_index", None) not in table.index:
            return None
        if t is Vehicle:
            continue
        if t not in NPC_CLASSES or (cls is not None and t is not cls):
            return None
        route = v.route
        if route and route[0][2] is not None:
            return None  # MOBIL's route branch: not in the kernels
        if not _INSTANCE_OVERRIDES.isdisjoint(v.__dict__):
            return None
        cls = t  # type: ignore[assignment]
        npc[i] = True
    if cls is None:
        return None
    rows = np.flatnonzero(npc)
    cars = [vs[i] for i in rows.tolist()]
    delta = np.zeros(len(vs))
    delta[rows] = [float(v.DELTA) for v in cars]
    return _Plan(
        vehicles=vs,
        table=table,
        cls=cls,
        npc=npc,
        rows=rows,
        cars=cars,
        others=[v for v, k in zip(vs, npc, strict=True) if not k],
        other_rows=np.flatnonzero(~npc),
        const=_class_constants(cls),
        delta=delta,
        controlled=np.array([isinstance(v, ControlledVehicle) for v in vs], dtype=np.bool_),
        lane_change=np.array(
            [bool(getattr(v, "enable_lane_change", False)) for v in vs], dtype=np.bool_
        ),
        diagonal=np.array([float(v.diagonal) for v in vs]),
        length=np.array([float(v.LENGTH) for v in vs]),
        width=np.array([float(v.WIDTH) for v in vs]),
    )


def _clip(x: np.ndarray, lo: float, hi: float) -> np.ndarray:
    """``min(max(x, lo), hi)`` elementwise with Python's tie rules (``max(a, b)`` is
    ``a`` unless ``b > a``)."""
    x = np.where(lo > x, lo, x)
    return np.where(hi < x, hi, x)


def make_road_core(road: Road) -> Road:
    """Turn a FastRoad (exactly) into a CoreRoad in place; other roads are left as they
    are. Returns ``road``."""
    if type(road) is FastRoad:
        road.__class__ = CoreRoad
        road._core_init()  # type: ignore[attr-defined]
    return road


def use_core_road(env: Any) -> None:
    """Make a highway-env env use FastRoad (:func:`~taec.envs.fast_road.use_fast_road`)
    upgraded to CoreRoad, now and after every reset. Returns None."""
    u = getattr(env, "unwrapped", env)
    u._taec_road_upgrade = make_road_core
    use_fast_road(u)
