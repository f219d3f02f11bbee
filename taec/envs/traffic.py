"""Our traffic rules for the roundabout and the intersection: deliberate deviations from
stock highway-env 1.12, each fixing a defect measured on 2026-12-15 (REFERENCE §3).

The aim is MetaDrive-like IDM traffic, which the paper used: every car brakes for
whatever is ahead on the path it will actually drive, the ego included, and gives way
by a small set of right-of-way rules that include the ego. A careful driver can then
finish every scenario (``taec.envs.scripted.CarefulDriver`` uses the same rules).

1. **Leader on the planned path** (replaces ``Road.neighbour_vehicles`` for an NPC's
   longitudinal control). Stock 1.12's connected-lane search mistakes the oncoming
   entry lane for the next lane on intersection exits; the car brakes for a phantom gap.
   Here a car's path is its current lane plus the lanes its route will take
   (``RoadNetwork.next_lane_given_next_road``, as ``follow_road`` does), up to
   ``LOOKAHEAD_M``; the leader is the nearest vehicle or object whose footprint
   overlaps that path's width, whatever lane it is on (a car crossing the path counts).
2. **No reversing.** Stock IDM speed is not bounded below: a car braking on a phantom gap
   reversed at up to -25 m/s. Here an NPC's acceleration is clipped so its speed stays
   >= 0 (``a >= -v / dt``).
3. **Right of way that includes the ego** (replaces ``RegulatedRoad.enforce_road_rules``,
   which yields only a lower-priority lane to a higher one, never to the ego's left
   turn, and predicts every car on a straight line). Conflict zones are where two
   lanes' centre lines come within ``CONFLICT_DISTANCE_M`` (crossings and merges),
   precomputed once per road network. Zones less than ``CLUSTER_GAP_M`` apart along a
   path form one junction crossing. A car is *committed* to a crossing once it is inside
   it or can no longer stop comfortably before it (v^2 / (2 * COMMIT_DECEL_MPS2) + 1 m).
   A car that is not committed stops at the crossing's entry when, on any of its zones,
   another car (the ego included, predicted along its own route) that will not be
   through the zone a second before this one could get there
   - is committed and has not cleared the zone, or
   - has priority and arrives before this car would reach the zone plus ``gap_s``
     (once it is committed, the others give way to it).
   On the roundabout the ring has priority over the entries. At the intersection every
   lane is equal and the earlier arrival has priority (first come, first served): the
   authors' NPCs have no priorities, and highway-env's main-road priority left the
   careful driver's left turn no gap in 12 % of seeds (:func:`intersection_priority`).
4. **No gridlock.** A car that is not committed does not enter a crossing while the car
   ahead of it is slower than 2 m/s inside the crossing or within a car length past it.
5. **Merging cars are leaders.** A car that is not waiting at its line and will join
   this car's path ahead of it (a turn into the same exit, a car cutting from the
   roundabout's inner lane to the exit) is followed as a virtual leader at the
   difference of the two distances to the shared lane. Without it, two committed cars
   met side by side where their paths joined: 3 of the careful driver's 6 roundabout
   failures in 100 seeds.
6. **No lane change into a car alongside.** Stock MOBIL checks only the target lane's
   own neighbours; a car on another lane that overlaps it (the ego leaving the ring
   across it) was cut off. Lane changes are refused, or aborted, while any footprint
   overlaps the target lane beside the car.
7. **Bends at 3 m/s^2 lateral.** Stock roundabout NPCs circulate at their 16 m/s entry
   speed (13 m/s^2 on the 20 m ring) and overtook the ego on the inner lane just before
   cutting across it to the exit. An NPC's desired speed is capped so it can slow, at
   ``COMMIT_DECEL_MPS2``, to sqrt(CURVE_ACCEL_MPS2 R) in each bend ahead (7.7 m/s on
   the inner ring, 8.5 m/s on the outer).
8. **Spawn rate** (intersection; in :mod:`taec.envs.scenarios`): highway-env tries one
   spawn per policy step (stock: 1 Hz); we run 10 Hz, so spawns are tried once per
   second of simulated time, giving stock's cars per second.

The highway keeps highway-env's IDM/MOBIL: straight lanes have none of these defects.
``scenarios.stock_traffic: true`` turns all of this off for comparison.

The rules are evaluated once per ``Road.act`` (a snapshot of every vehicle's position),
in plain numpy; they are the same whether or not :mod:`taec.envs.fast_road` is used.
"""

from __future__ import annotations

import math
import types
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from highway_env.road.lane import AbstractLane, CircularLane, SineLane, StraightLane
from highway_env.road.road import LaneIndex, Road, RoadNetwork
from highway_env.vehicle.kinematics import Vehicle
from highway_env.vehicle.objects import Landmark

from taec.envs.scalar_idm import ScalarIDMVehicle

__all__ = [
    "RuleVehicle",
    "TrafficRules",
    "Conflict",
    "conflict_map",
    "network_lanes",
    "connector_index",
    "install_traffic_rules",
    "lane_local_coordinates",
    "lane_heading_at",
    "RULE_VEHICLE_PATH",
]

RULE_VEHICLE_PATH = "taec.envs.traffic.RuleVehicle"
"""highway-env's ``other_vehicles_type`` value that makes an env spawn our NPCs."""

LOOKAHEAD_M = 60.0
"""How far ahead along its path a car looks for leaders and conflicts [m]."""
CONFLICT_DISTANCE_M = 2.5
"""Two lanes conflict where their centre lines are closer than this [m]."""
CLUSTER_GAP_M = 10.0
"""Conflict zones closer than this along a path are one crossing [m]."""
MERGE_LOOKAHEAD_M = 30.0
"""How far ahead a car looks for cars that will join its path before it does [m]."""
CURVE_ACCEL_MPS2 = 3.0
"""Lateral acceleration an NPC accepts in a bend: 7.7 m/s on the 20 m ring [m/s^2]."""
PASS_ACCEL_MPS2 = 3.0
"""A brisk start (IDM's comfortable maximum), for when this car could reach a zone [m/s^2]."""
COMMIT_DECEL_MPS2 = 3.0
"""Comfortable braking that decides whether a car can still stop [m/s^2]."""
PATH_HALF_WIDTH_M = 1.3
"""Half-width of the swept path that a leader must overlap (car half-width + 0.3 m) [m]."""
SAMPLE_STEP_M = 0.5
CONNECTOR_GAP_M = 1.0
"""Consecutive lanes farther apart than this get a connector lane (network_lanes) [m]."""


def _no_regulation() -> None:
    """Stands in for ``RegulatedRoad.enforce_road_rules``: our rules replace it."""


# ----------------------------------------------------------------- lane geometry


def lane_local_coordinates(lane: AbstractLane, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Vectorised ``lane.local_coordinates`` for points ``xy (N, 2)`` [m].

    Hand-written (highway-env's method takes one point): the same formulas as the stock
    StraightLane, SineLane and CircularLane; other lane classes go point by point.
    Returns ``(longitudinal (N,), lateral (N,))`` [m].
    """
    t = type(lane)
    if t is StraightLane or t is SineLane:
        d = xy - lane.start
        s = d @ lane.direction
        lat = d @ lane.direction_lateral
        if t is SineLane:
            lat = lat - lane.amplitude * np.sin(lane.pulsation * s + lane.phase)
        return s, lat
    if t is CircularLane:
        d = xy - lane.center
        phi = np.arctan2(d[:, 1], d[:, 0])
        w = (phi - lane.start_phase + np.pi) % (2 * np.pi) - np.pi
        r = np.hypot(d[:, 0], d[:, 1])
        return lane.direction * w * lane.radius, lane.direction * (lane.radius - r)
    out = np.array([lane.local_coordinates(p) for p in xy], dtype=np.float64).reshape(-1, 2)
    return out[:, 0], out[:, 1]


def lane_heading_at(lane: AbstractLane, s: np.ndarray) -> np.ndarray:
    """Vectorised ``lane.heading_at`` at longitudinal positions ``s (N,)`` [m]; returns [rad].

    Hand-written for the same reason as :func:`lane_local_coordinates`.
    """
    t = type(lane)
    if t is StraightLane:
        return np.full(s.shape, lane.heading)
    if t is SineLane:
        arg = lane.pulsation * s + lane.phase
        return lane.heading + np.arctan(lane.amplitude * lane.pulsation * np.cos(arg))
    if t is CircularLane:
        phi = lane.direction * s / lane.radius + lane.start_phase
        return phi + np.pi / 2 * lane.direction
    return np.array([lane.heading_at(float(x)) for x in s], dtype=np.float64)


def _samples(lane: AbstractLane) -> tuple[np.ndarray, np.ndarray]:
    n = max(2, int(math.ceil(lane.length / SAMPLE_STEP_M)) + 1)
    s = np.linspace(0.0, lane.length, n)
    return s, np.array([lane.position(x, 0.0) for x in s])


@dataclass(frozen=True)
class Conflict:
    """Where lane ``here`` meets lane ``other``: the zone spans ``[s_first, s_last]`` on
    ``here`` and ``[other_first, other_last]`` on ``other`` [m]."""

    other: LaneIndex
    s_first: float
    s_last: float
    other_first: float
    other_last: float


def network_lanes(network: RoadNetwork) -> dict[LaneIndex, AbstractLane]:
    """Every lane of ``network`` plus a straight *connector* lane wherever a lane's end
    is more than ``CONNECTOR_GAP_M`` from the start of a lane that follows it.

    highway-env's roundabout leaves such gaps (the inner ring to an exit crosses the
    outer ring); a car crossing one is on the connector, so conflicts and leaders on it
    are seen. A connector from ``(a, b, i)`` to ``(b, c, j)`` is indexed
    ``(a, b + ">" + c, i * 100 + j)``. Returns ``{lane index: lane}``.
    """
    lanes: dict[LaneIndex, AbstractLane] = {
        (a, b, i): lane
        for a, tos in network.graph.items()
        for b, group in tos.items()
        for i, lane in enumerate(group)
    }
    for (a, b, i), lane in list(lanes.items()):
        end = lane.position(lane.length, 0.0)
        for c, group in network.graph.get(b, {}).items():
            for j, nxt in enumerate(group):
                if len(group) == len(network.graph[a][b]) and j != i:
                    continue  # next_lane keeps the lane id between equal roads
                start = nxt.position(0.0, 0.0)
                if float(np.hypot(*(start - end))) > CONNECTOR_GAP_M:
                    lanes[(a, f"{b}>{c}", i * 100 + j)] = StraightLane(
                        end, start, width=lane.width, speed_limit=lane.speed_limit
                    )
    return lanes


def connector_index(current: LaneIndex, nxt: LaneIndex) -> LaneIndex:
    """The index :func:`network_lanes` gives the connector from ``current`` to ``nxt``."""
    return (current[0], f"{current[1]}>{nxt[1]}", current[2] * 100 + nxt[2])


def _related(ka: LaneIndex, kb: LaneIndex) -> bool:
    """True for lanes that cannot conflict: one road, consecutive, or a fork."""

    def ends(k: LaneIndex) -> tuple[str, str]:
        # a connector runs from the node between its two lanes to the next one
        return tuple(k[1].split(">")) if ">" in k[1] else (k[0], k[1])  # type: ignore[return-value]

    if ka[:2] == kb[:2]:
        return True
    (a0, a1), (b0, b1) = ends(ka), ends(kb)
    for k, other in ((ka, kb), (kb, ka)):
        if ">" in k[1]:  # a connector conflicts with every road it crosses, bar its own two
            b, c = k[1].split(">")
            if other in ((k[0], b, k[2] // 100), (b, c, k[2] % 100)):
                return True
    if ">" in ka[1] or ">" in kb[1]:
        return a0 == b0 and a1 == b1
    return a0 == b0 or a1 == b0 or b1 == a0


def conflict_map(lanes: dict[LaneIndex, AbstractLane]) -> dict[LaneIndex, list[Conflict]]:
    """Every lane's conflict zones with other lanes (crossings and merges).

    ``lanes`` as from :func:`network_lanes`. Lanes of one road (parallel), consecutive
    lanes and lanes that leave the same node (a fork: the leader search handles it) do
    not conflict; a connector conflicts with the lanes it crosses. Returns
    ``{lane: [Conflict]}``.
    """
    samples = {k: _samples(lane) for k, lane in lanes.items()}
    out: dict[LaneIndex, list[Conflict]] = {k: [] for k in lanes}
    keys = list(lanes)
    for ia, ka in enumerate(keys):
        sa, pa = samples[ka]
        for kb in keys[ia + 1 :]:
            if _related(ka, kb):
                continue
            sb, pb = samples[kb]
            lo_a, hi_a = pa.min(0) - CONFLICT_DISTANCE_M, pa.max(0) + CONFLICT_DISTANCE_M
            if np.any(pb.max(0) < lo_a) or np.any(pb.min(0) > hi_a):
                continue
            close = np.hypot(*(pa[:, None, :] - pb[None, :, :]).transpose(2, 0, 1))
            close = close < CONFLICT_DISTANCE_M
            if not close.any():
                continue
            ra, rb = np.flatnonzero(close.any(1)), np.flatnonzero(close.any(0))
            out[ka].append(Conflict(kb, sa[ra[0]], sa[ra[-1]], sb[rb[0]], sb[rb[-1]]))
            out[kb].append(Conflict(ka, sb[rb[0]], sb[rb[-1]], sa[ra[0]], sa[ra[-1]]))
    return out


_GEOMETRY_CACHE: dict[tuple[Any, ...], tuple[dict[LaneIndex, AbstractLane], Any]] = {}
"""Lanes with connectors and their conflict map, per road-network geometry."""


def _geometry_key(network: RoadNetwork) -> tuple[Any, ...]:
    """A hashable signature of every lane's index, class, ends and length (rounded to
    1 mm): networks with equal keys have equal lanes and conflicts."""
    out = []
    for a, tos in network.graph.items():
        for b, group in tos.items():
            for i, lane in enumerate(group):
                p0, p1 = lane.position(0.0, 0.0), lane.position(lane.length, 0.0)
                out.append(
                    (
                        a,
                        b,
                        i,
                        type(lane).__name__,
                        round(float(lane.length), 3),
                        round(float(lane.width), 3),
                    )
                    + tuple(np.round(np.concatenate([p0, p1]), 3).tolist())
                )
    return tuple(out)


def intersection_priority(index: LaneIndex, lane: AbstractLane) -> int:
    """Every lane equal, so arrival order decides (first come, first served).

    The authors' MetaDrive NPCs have no priorities at all (REFERENCE §2b). highway-env's
    own lane priorities (3 main road, 1 side road, turns lower) were measured here
    with every other rule in place: the main road's steady stream left the careful
    driver's left turn no gap in 12 of 100 seeds (88 % success, gap 1 s, 30 s).
    """
    return 0


def roundabout_priority(index: LaneIndex, lane: AbstractLane) -> int:
    """The ring (circular lanes) has priority over the entries."""
    return 1 if isinstance(lane, CircularLane) else 0


# ----------------------------------------------------------------------- rules


@dataclass
class _Snapshot:
    """Every vehicle's state at the start of one ``Road.act``."""

    vehicles: list[Any]
    xy: np.ndarray  # (N, 2)
    heading: np.ndarray  # (N,)
    speed: np.ndarray  # (N,)
    length: np.ndarray  # (N,)
    width: np.ndarray  # (N,)
    index: dict[int, int]  # id(vehicle) -> row
    local: dict[LaneIndex, tuple[np.ndarray, np.ndarray, np.ndarray]] = field(
        default_factory=dict
    )  # lane -> every vehicle's (s, lateral, half-extent across the lane) [m]
    paths: dict[int, list[tuple[LaneIndex, float]]] = field(default_factory=dict)
    on_lane: dict[LaneIndex, list[tuple[int, float]]] = field(default_factory=dict)


@dataclass
class TrafficRules:
    """The rules of one road (module docstring), evaluated on a per-``act`` snapshot.

    ``priority(lane_index, lane)`` ranks lanes; ``ego`` and ``ego_route`` (the lanes of
    the ego's route) let other cars predict the ego along its route.
    """

    road: Road
    priority: Callable[[LaneIndex, AbstractLane], int]
    gap_s: float = 1.5
    ego: Any = None
    ego_route: tuple[LaneIndex, ...] = ()
    conflicts: dict[LaneIndex, list[Conflict]] = field(default_factory=dict)
    _snap: _Snapshot | None = None
    held: dict[Any, bool] = field(default_factory=dict)
    """Per vehicle (the object: no id reuse), whether its latest :meth:`acceleration`
    held it at a crossing; vehicles that left the road are dropped at ``begin_act``."""

    lanes: dict[LaneIndex, AbstractLane] = field(default_factory=dict)

    def __post_init__(self) -> None:
        key = _geometry_key(self.road.network)
        if key not in _GEOMETRY_CACHE:  # every reset rebuilds the same network
            lanes = network_lanes(self.road.network)
            _GEOMETRY_CACHE[key] = (lanes, conflict_map(lanes))
        self.lanes, self.conflicts = _GEOMETRY_CACHE[key]

    # ------------------------------------------------------------- snapshot
    def begin_act(self) -> None:
        """Take the snapshot the decisions of this ``Road.act`` use; returns None."""
        vs = list(self.road.vehicles)
        objs = [o for o in self.road.objects if not isinstance(o, Landmark)]
        allv = vs + objs
        n = len(allv)
        snap = _Snapshot(
            vehicles=allv,
            xy=np.array([v.position for v in allv], dtype=np.float64).reshape(n, 2),
            heading=np.array([v.heading for v in allv], dtype=np.float64),
            speed=np.array([getattr(v, "speed", 0.0) for v in allv], dtype=np.float64),
            length=np.array([v.LENGTH for v in allv], dtype=np.float64),
            width=np.array([v.WIDTH for v in allv], dtype=np.float64),
            index={id(v): k for k, v in enumerate(allv)},
        )
        self._snap = snap
        present = set(allv)
        self.held = {v: h for v, h in self.held.items() if v in present}
        for k, v in enumerate(vs):
            path = self._path(v)
            snap.paths[k] = path
            for idx, off in path:
                snap.on_lane.setdefault(idx, []).append((k, off))

    def register_every_branch(self, skip: Any = None) -> None:
        """Put every car of this ``act``'s snapshot (but ``skip``) on each branch it could
        take at its next junction, not only on its planned route: a driver that does not
        know the others' plans gives way to a car on any of its branches. Call it after
        :meth:`begin_act`; it adds entries to the snapshot's ``on_lane`` and returns None.
        """
        snap = self._snap
        assert snap is not None, "register_every_branch needs begin_act's snapshot"
        graph = self.road.network.graph
        for k, v in enumerate(snap.vehicles):
            idx = getattr(v, "lane_index", None)
            if v is skip or not idx or not hasattr(v, "route"):
                continue
            seen = set(snap.paths.get(k, []))
            for nxt in graph.get(idx[1], {}):
                saved = v.route
                v.route = [idx, (idx[1], nxt, None)]  # the path it takes on that branch
                try:
                    path = self._path(v)
                finally:
                    v.route = saved
                for lane, off in path:
                    if (lane, off) not in seen:
                        seen.add((lane, off))
                        snap.on_lane.setdefault(lane, []).append((k, off))

    def _local(self, idx: LaneIndex) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Every snapshot vehicle's longitudinal and lateral position on lane ``idx`` and
        the half-extent of its footprint across that lane, ``(N,)`` each [m]; cached."""
        snap = self._snap
        assert snap is not None
        if idx not in snap.local:
            lane = self.lanes[idx]
            s, lat = lane_local_coordinates(lane, snap.xy)
            rel = snap.heading - lane_heading_at(lane, np.clip(s, 0.0, lane.length))
            ext = 0.5 * (np.abs(np.sin(rel)) * snap.length + np.abs(np.cos(rel)) * snap.width)
            snap.local[idx] = (s, lat, ext)
        return snap.local[idx]

    # ----------------------------------------------------------------- paths
    def _path(self, v: Any, start: LaneIndex | None = None) -> list[tuple[LaneIndex, float]]:
        """``[(lane index, path distance of the lane's start)]`` ahead of ``v``'s centre [m],
        from lane ``start`` (default: the lane it is on)."""
        net = self.road.network
        idx = start or getattr(v, "lane_index", None)
        if not idx:
            return []
        lane = net.get_lane(idx)
        s0 = float(lane.local_coordinates(v.position)[0])
        path = [(idx, -s0)]
        if v is self.ego and idx in self.ego_route:
            k = self.ego_route.index(idx)
            reach = lane.length - s0
            cur = idx
            for nxt in self.ego_route[k + 1 :]:
                if reach > LOOKAHEAD_M:
                    break
                reach = self._append(path, cur, nxt, reach)
                cur = nxt
            return path
        route = list(getattr(v, "route", None) or [])
        # what follow_road will take after this lane: the route past the current road
        for k, r in enumerate(route):
            if r[:2] == idx[:2]:
                route = route[k + 1 :]
                break
        reach = lane.length - s0
        cur = idx
        while reach < LOOKAHEAD_M:
            _from, _to, _id = cur
            nexts = net.graph.get(_to)
            if not nexts:
                break
            end = self.lanes[cur].position(self.lanes[cur].length, 0.0)
            if route and route[0][0] == _to:
                next_to, next_id = route[0][1], route[0][2]
                route = route[1:]
            elif v is self.ego or not route:
                # No plan: the road whose lane continues this one most closely.
                next_to = min(nexts, key=lambda t: min(ln.distance(end) for ln in nexts[t]))
                next_id = None
            else:
                break
            next_id, _ = net.next_lane_given_next_road(_from, _to, _id, next_to, next_id, end)
            nxt = (_to, next_to, next_id)
            if any(nxt == p for p, _ in path):
                break
            reach = self._append(path, cur, nxt, reach)
            cur = nxt
        return path

    def _append(
        self, path: list[tuple[LaneIndex, float]], cur: LaneIndex, nxt: LaneIndex, reach: float
    ) -> float:
        """Append ``nxt`` (after its connector from ``cur``, if any) at ``reach``; returns
        the path distance of ``nxt``'s end [m]."""
        link = connector_index(cur, nxt)
        if link in self.lanes:
            path.append((link, reach))
            reach += self.lanes[link].length
        path.append((nxt, reach))
        return reach + self.lanes[nxt].length

    def curve_speed(self, path: list[tuple[LaneIndex, float]]) -> float:
        """The highest speed [m/s] from which a car on ``path`` can slow, at
        ``COMMIT_DECEL_MPS2``, to take every bend ahead at ``CURVE_ACCEL_MPS2`` lateral
        acceleration: min over circular lanes of sqrt(a_lat R + 2 b d), d the distance
        to the bend (0 inside it); inf on a straight path."""
        best = math.inf
        for idx, off in path:
            lane = self.lanes[idx]
            if isinstance(lane, CircularLane):
                v_c2 = CURVE_ACCEL_MPS2 * lane.radius
                best = min(best, math.sqrt(v_c2 + 2.0 * COMMIT_DECEL_MPS2 * max(off, 0.0)))
        return best

    # ---------------------------------------------------------------- leader
    def leader(self, row: int, path: list[tuple[LaneIndex, float]]) -> tuple[int, float] | None:
        """Nearest vehicle or object overlapping ``path`` ahead of vehicle ``row``.

        Returns ``(row, path distance centre to centre [m])`` or None.
        """
        snap = self._snap
        assert snap is not None
        best: tuple[int, float] | None = None
        for idx, off in path:
            lane = self.lanes[idx]
            s, lat, ext = self._local(idx)
            d = off + s
            ok = (np.abs(lat) - ext <= PATH_HALF_WIDTH_M) & (s >= -2.5) & (s <= lane.length + 2.5)
            ok &= d > 0.0
            ok[row] = False
            if ok.any():
                cand = np.flatnonzero(ok)
                k = int(cand[np.argmin(d[cand])])
                if best is None or d[k] < best[1]:
                    best = (k, float(d[k]))
            if best is not None and best[1] < off:
                break
        return best

    def lane_is_clear(self, vehicle: Any, lane_index: LaneIndex, behind_m: float = 8.0) -> bool:
        """True when no other vehicle's footprint overlaps lane ``lane_index`` from
        ``behind_m`` behind ``vehicle`` to a car length ahead of it, whatever lane that
        vehicle is on (a car leaving the ring across this lane counts)."""
        snap = self._snap
        assert snap is not None
        row = snap.index.get(id(vehicle))
        if row is None or lane_index not in self.lanes:
            return True
        lane = self.lanes[lane_index]
        s, lat, ext = self._local(lane_index)
        d = s - s[row]
        near = (np.abs(lat) - ext <= 0.5 * lane.width) & (d > -behind_m) & (d < snap.length[row])
        near[row] = False
        return not bool(near.any())

    def merge_leader(
        self, row: int, path: list[tuple[LaneIndex, float]]
    ) -> tuple[int, float] | None:
        """The car that will join ``path`` ahead of vehicle ``row``: the nearest car on
        another lane, not held at its line at its latest decision (:attr:`held`),
        whose own planned path reaches a lane of ``path`` (within ``MERGE_LOOKAHEAD_M``)
        before this one does.

        It is a virtual leader at the difference of the two distances to that lane's
        start (a car cutting across from the roundabout's inner lane, or turning into
        the same exit). Returns ``(row, virtual centre-to-centre gap [m])`` or None.
        """
        snap = self._snap
        assert snap is not None
        best: tuple[int, float] | None = None
        seen = {row}
        for idx, off in path[1:]:
            if off > MERGE_LOOKAHEAD_M:
                break
            for k, off_k in snap.on_lane.get(idx, []):
                if k in seen:
                    continue
                seen.add(k)  # only the first lane the two paths share
                if self.held.get(snap.vehicles[k], False):
                    continue  # it was waiting at its line: it gives way
                if 0.0 < off_k < off and (best is None or off - off_k < best[1]):
                    best = (k, off - off_k)
        return best

    # ------------------------------------------------------------ crossings
    def _zones(self, path: list[tuple[LaneIndex, float]]) -> list[tuple[float, float, Conflict]]:
        zones = [
            (off + c.s_first, off + c.s_last, c) for idx, off in path for c in self.conflicts[idx]
        ]
        zones.sort(key=lambda z: z[0])
        return zones

    @staticmethod
    def _arrival(d: float, v: float) -> float:
        """When a car ``d`` m from a zone at ``v`` m/s gets there, for first-come order
        (one formula for every car, so two cars agree on who is first) [s].

        At its current speed, but at least 1 m/s: a standing car ranks late for a far
        zone. A brisk-start estimate instead (0 to 8 m/s at 3 m/s^2) gave 97 %, not 98 %,
        for the careful driver at the intersection (100 seeds).
        """
        return d / max(v, 1.0)

    def crossing_stop(
        self,
        row: int,
        decel_mps2: float,
        cruise_mps: float,
        gap_s: float | None = None,
        until_entry: bool = True,
        lead: tuple[int, float] | None = None,
        clear_margin_s: float = 1.0,
    ) -> float | None:
        """Where vehicle ``row`` must stop, as a path distance [m], or None to go on.

        Applies the right-of-way and no-gridlock rules of the module docstring to the
        next crossing on its path. A car with priority must arrive later than this
        one would have cleared the zone, plus ``gap_s``; with ``until_entry``, later
        than this one would have reached the zone (a driver who knows the others obey
        these rules and give way once it is committed). ``lead`` is the car's leader on
        its path (:meth:`leader`), used by the no-gridlock rule.
        """
        snap = self._snap
        assert snap is not None
        path = snap.paths.get(row, [])
        v = float(snap.speed[row])
        half = 0.5 * float(snap.length[row])
        zones = [z for z in self._zones(path) if z[1] + half + 1.0 > 0.0]
        if not zones:
            return None
        # the crossing: the first zone still ahead and those that follow it closely
        crossing = [zones[0]]
        for z in zones[1:]:
            if z[0] - max(c[1] for c in crossing) > CLUSTER_GAP_M:
                break
            crossing.append(z)
        entry = crossing[0][0]
        if entry <= v * v / (2.0 * decel_mps2) + 1.0:
            return None  # committed
        stop = entry
        for first, last, c in crossing:
            my_lane = self._lane_at(path, first)
            my_prio = self.priority(my_lane, self.lanes[my_lane])
            reach = first if until_entry else last + 2 * half + 1.0
            my_clear = _travel_time(reach, v, 2.0, cruise_mps)
            # the earliest this car could be at the zone (a brisk start): a car that
            # leaves the zone ``clear_margin_s`` before that does not hold it back
            my_soonest = _travel_time(first, v, PASS_ACCEL_MPS2, cruise_mps) - clear_margin_s
            for k, off in snap.on_lane.get(c.other, []):
                if k == row:
                    continue
                d_first = off + c.other_first
                d_last = off + c.other_last
                other_half = 0.5 * float(snap.length[k])
                if d_last + other_half + 1.0 < 0.0 or d_first > LOOKAHEAD_M:
                    continue  # cleared, or far away
                vk = float(snap.speed[k])
                if (d_last + other_half + half + 1.0) / max(vk, 0.1) < my_soonest:
                    continue  # it will be through the zone before this car gets there
                if d_first <= vk * vk / (2.0 * COMMIT_DECEL_MPS2) + 1.0:
                    return stop  # a committed car that has not cleared the zone
                prio = self.priority(c.other, self.lanes[c.other])
                eta_k = d_first / max(vk, 0.1)
                if prio > my_prio or (
                    prio == my_prio
                    and (self._arrival(d_first, vk), k) < (self._arrival(first, v), row)
                ):
                    if eta_k < my_clear + (self.gap_s if gap_s is None else gap_s):
                        return stop
        # no gridlock: do not enter while the car ahead stands in or just past the crossing
        if lead is not None:
            k, d = lead
            exit_ = max(z[1] for z in crossing) + float(snap.length[k]) + 2.0
            if d < exit_ + half and snap.speed[k] < 2.0 and d > entry:
                return stop
        return None

    @staticmethod
    def _lane_at(path: list[tuple[LaneIndex, float]], d: float) -> LaneIndex:
        cur = path[0][0]
        for idx, off in path:
            if off <= d:
                cur = idx
        return cur

    # -------------------------------------------------------------- decision
    def acceleration(
        self,
        vehicle: Any,
        idm: Any = None,
        v0: float | None = None,
        gap_s: float | None = None,
        until_entry: bool = True,
    ) -> float:
        """IDM acceleration [m/s^2] of ``vehicle`` under these rules (unclipped).

        ``idm`` supplies the IDM parameters (default: the vehicle's own class
        attributes), ``v0`` the desired speed (default: its target speed within the
        lane's limit), ``gap_s`` and ``until_entry`` the gap acceptance
        (:meth:`crossing_stop`; default: ``self.gap_s``, until this car's arrival).
        """
        snap = self._snap
        assert snap is not None
        idm = vehicle if idm is None else idm
        row = snap.index[id(vehicle)]
        v = float(snap.speed[row])
        paths = [snap.paths.get(row, [])]
        if v0 is None:
            v0 = getattr(vehicle, "target_speed", 0.0)
            lane = vehicle.lane
            if lane is not None and lane.speed_limit is not None:
                v0 = min(max(v0, 0.0), float(lane.speed_limit))
            v0 = min(v0, self.curve_speed(paths[0]))
        tgt = getattr(vehicle, "target_lane_index", None)
        if tgt and tgt != vehicle.lane_index and tgt[:2] == vehicle.lane_index[:2]:
            paths.append(self._path(vehicle, tgt))
        acc = idm_acceleration(idm, v, v0, None, 0.0)
        leads = [self.leader(row, path) for path in paths]
        for lead in leads + [self.merge_leader(row, paths[0])]:
            if lead is not None:
                k, d = lead
                other = snap.vehicles[k]
                v_proj = (
                    float(np.dot(other.velocity, vehicle.direction))
                    if hasattr(other, "velocity")
                    else 0.0
                )
                acc = min(acc, idm_acceleration(idm, v, v0, d, v_proj))
        stop = self.crossing_stop(
            row, COMMIT_DECEL_MPS2, max(v0, 1.0), gap_s, until_entry, leads[0]
        )
        self.held[vehicle] = stop is not None
        if stop is not None:
            acc = min(acc, idm_acceleration(idm, v, v0, stop, 0.0))
        return acc


def _travel_time(d: float, v: float, a: float, v_max: float) -> float:
    """Time [s] to cover ``d`` [m] from speed ``v`` accelerating at ``a`` up to ``v_max``."""
    if d <= 0:
        return 0.0
    v = min(v, v_max)
    d_acc = (v_max * v_max - v * v) / (2 * a)
    if d <= d_acc:
        return (-v + math.sqrt(v * v + 2 * a * d)) / a
    return (v_max - v) / a + (d - d_acc) / v_max


def idm_acceleration(
    vehicle: Any, v: float, v0: float, gap_m: float | None, v_lead_mps: float
) -> float:
    """highway-env's IDM (``IDMVehicle.acceleration``) with the vehicle's own parameters.

    ``gap_m`` is the centre-to-centre path distance to what is ahead (None: free road)
    and ``v_lead_mps`` its speed along the path. Returns [m/s^2].
    """
    a_max = vehicle.COMFORT_ACC_MAX
    acc = a_max * (1.0 - math.pow(max(v, 0.0) / max(abs(v0), 1e-2), vehicle.DELTA))
    if gap_m is not None:
        ab = -a_max * vehicle.COMFORT_ACC_MIN
        s_star = (
            vehicle.DISTANCE_WANTED
            + v * vehicle.TIME_WANTED
            + v * (v - v_lead_mps) / (2 * math.sqrt(ab))
        )
        acc -= a_max * (s_star / max(gap_m, 1e-2)) ** 2
    return acc


class RuleVehicle(ScalarIDMVehicle):
    """highway-env's IDM/MOBIL car whose longitudinal control follows :class:`TrafficRules`.

    Lateral control and lane changes are stock. Without rules on its road it behaves
    as stock IDM (:class:`~taec.envs.scalar_idm.ScalarIDMVehicle`: the same numbers,
    faster), except that it never reverses.
    """

    def act(self, action: dict | str | None = None) -> None:
        """Decide steering (stock) and acceleration (our rules); returns None."""
        rules: TrafficRules | None = getattr(self.road, "taec_rules", None)
        if rules is None:
            super().act(action)
            return
        if self.crashed:
            return
        self.follow_road()
        if self.enable_lane_change:
            self.change_lane_policy()
            if self.target_lane_index != self.lane_index and not rules.lane_is_clear(
                self, self.target_lane_index
            ):
                self.target_lane_index = self.lane_index  # someone is alongside: abort
        lim = self.MAX_STEERING_ANGLE
        steering = min(max(float(self.steering_control(self.target_lane_index)), -lim), lim)
        acc = min(max(float(rules.acceleration(self)), -self.ACC_MAX), self.ACC_MAX)
        Vehicle.act(self, {"steering": steering, "acceleration": acc})

    def mobil(self, lane_index: LaneIndex) -> bool:
        """Stock MOBIL, refused while any vehicle overlaps the target lane beside this
        car (stock checks only the target lane's own neighbours, so it cut in on an ego
        leaving the roundabout across it)."""
        rules: TrafficRules | None = getattr(self.road, "taec_rules", None)
        if rules is not None and not rules.lane_is_clear(self, lane_index):
            return False
        return bool(super().mobil(lane_index))

    def step(self, dt: float) -> None:
        """Step as stock, with the speed held >= 0 (no reversing); returns None."""
        if self.action and not self.crashed:
            self.action["acceleration"] = max(
                float(self.action["acceleration"]), -max(self.speed, 0.0) / dt
            )
        super().step(dt)
        if self.speed < 0.0:  # v - (v / dt) * dt rounds to -1e-18
            self.speed = 0.0


def _act_with_rules(self: Road) -> None:
    """``Road.act`` preceded by the rules' snapshot (bound to one road instance)."""
    self.taec_rules.begin_act()
    type(self).act(self)


def install_traffic_rules(
    road: Road, priority: Callable[[LaneIndex, AbstractLane], int]
) -> TrafficRules:
    """Put :class:`TrafficRules` on ``road`` (in place) and switch off stock regulation.

    Returns the rules; the road's ``act`` takes their snapshot first.
    """
    rules = TrafficRules(road, priority)
    road.taec_rules = rules  # type: ignore[attr-defined]
    road.act = types.MethodType(_act_with_rules, road)  # type: ignore[method-assign]
    if hasattr(road, "enforce_road_rules"):
        road.enforce_road_rules = _no_regulation  # type: ignore[method-assign]
    return rules
