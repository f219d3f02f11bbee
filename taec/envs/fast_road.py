"""A faster highway-env road that simulates exactly the same thing as the stock one.

highway-env 1.12.1 spends most of its simulation time in four O(N²)-ish places:

1. ``Road.neighbour_vehicles`` (IDM/MOBIL): every query projects every vehicle on a lane
   with ``lane.local_coordinates``, several queries per vehicle per step;
2. ``Road.step``: ``handle_collisions`` on every pair of vehicles;
3. ``RoadNetwork.get_closest_lane_index`` (every ``Vehicle.step``): a projection on every
   lane of the network;
4. ``RegulatedRoad.enforce_road_rules`` (intersection): trajectory predictions of both
   vehicles recomputed for every pair (for a plain ``Vehicle`` ego, a deep copy of the
   whole road per pair).

This module keeps the stock scalar code for every *decision* and only changes how
often it runs:

- per-``Road.act`` caching of the stock ``lane.local_coordinates`` / ``lane.on_lane``
  results (positions do not move during ``act``), then the stock front/rear selection
  rule, ties included, on the cached values;
- while ``act``/``step`` run, each of the road's lanes gets an exact memo of its stock
  ``local_coordinates`` keyed by the position's float64 bytes (IDM/MOBIL re-project the
  same positions many times);
- conservative pruning: an approximate projection (plain float maths, a rigorous error
  margin far larger than any rounding error) only discards vehicles / lanes / pairs
  that cannot possibly pass the stock test; every survivor goes through the stock code;
- per-``enforce_road_rules`` caching of each vehicle's stock trajectory prediction.

So positions, headings, speeds and crash flags are bit-for-bit those of stock
highway-env (``tests/test_fast_road.py`` checks whole episodes of the three scenarios).

Use :func:`use_fast_road` on a constructed env. Assumptions, true of highway-env:
vehicles do not move and are not added or removed while ``Road.act`` runs (the cache is
also rebuilt if the vehicle/object lists change), lane geometry is not mutated after the
road is built, and ``predict_trajectory_constant_speed`` of the stock ``Vehicle`` /
``ControlledVehicle`` has no side effects (other classes are not cached).
"""

from __future__ import annotations

import math
import types
import warnings
from typing import Any

import numpy as np
from highway_env import utils
from highway_env.road.lane import AbstractLane, CircularLane, SineLane, StraightLane
from highway_env.road.regulation import RegulatedRoad
from highway_env.road.road import LaneIndex, Road, RoadNetwork
from highway_env.vehicle.controller import ControlledVehicle
from highway_env.vehicle.kinematics import Vehicle
from highway_env.vehicle.objects import Landmark, RoadObject

__all__ = [
    "FastRegulatedRoad",
    "FastRoad",
    "FastRoadNetwork",
    "make_road_fast",
    "use_fast_road",
]

# Relative error margin of the approximate maths used for pruning. Double rounding
# errors of these few operations are ~1e-15 relative to the magnitudes involved; 1e-9
# leaves a factor of ~1e6, so pruning can never discard a true candidate.
_REL_TOL = 1e-9
# A circular lane's longitudinal coordinate jumps where wrap_to_pi(phi - start_phase)
# crosses +-pi, and is undefined at the centre: within these margins the approximation
# is declared unreliable and the stock code decides.
_WRAP_EDGE = 1e-7
_TWO_PI = 2 * math.pi
_HALF_PI = math.pi / 2

_STRAIGHT, _SINE, _CIRCLE = 0, 1, 2


# --------------------------------------------------------------------------- lanes


def _lane_params(lane: AbstractLane) -> tuple | None:
    """Plain-float parameters of a lane for :func:`_approx_local`, or None if unsupported.

    Only the exact stock classes are supported (a subclass may override the geometry).
    Returns ``(kind, gain, scale, length, half_width, vehicle_length, *geometry)``: the
    rounding error of the approximate distances is far below
    ``_REL_TOL * gain * (1 + |x| + |y| + scale)`` [m or rad].
    """
    t = type(lane)
    try:
        if t is StraightLane or t is SineLane:
            sx, sy = float(lane.start[0]), float(lane.start[1])
            ux, uy = float(lane.direction[0]), float(lane.direction[1])
            lx, ly = float(lane.direction_lateral[0]), float(lane.direction_lateral[1])
            head = float(lane.heading)
            length = float(lane.length)
            geom: tuple = (sx, sy, ux, uy, lx, ly, head)
            scale = abs(sx) + abs(sy) + abs(length) + abs(head)
            gain = 1.0
            kind = _STRAIGHT
            if t is SineLane:
                amp, puls, phase = float(lane.amplitude), float(lane.pulsation), float(lane.phase)
                geom = geom + (amp, puls, phase)
                gain = (1.0 + abs(amp)) * (1.0 + abs(puls)) * (1.0 + abs(phase))
                kind = _SINE
        elif t is CircularLane:
            cx, cy = float(lane.center[0]), float(lane.center[1])
            radius, sp = float(lane.radius), float(lane.start_phase)
            direction = float(lane.direction)
            length = float(lane.length)
            geom = (cx, cy, radius, sp, direction)
            scale = abs(cx) + abs(cy) + abs(radius) + abs(length)
            gain = (1.0 + abs(sp) + _TWO_PI) * (1.0 + abs(radius) + 1.0 / abs(radius))
            kind = _CIRCLE
        else:
            return None
        half_width = float(lane.width) / 2
        vehicle_length = float(lane.VEHICLE_LENGTH)
    except (AttributeError, TypeError, ValueError, IndexError, ZeroDivisionError):
        return None
    values = (gain, scale, length, half_width, vehicle_length) + geom
    if not all(math.isfinite(v) for v in values):
        return None
    return (kind,) + values


def _wrap(x: float) -> float:
    """Plain-float version of ``utils.wrap_to_pi`` [rad] (approximate maths only)."""
    return ((x + math.pi) % _TWO_PI) - math.pi


def _approx_local(p: tuple, x: float, y: float) -> tuple[float, float, float, bool]:
    """Approximate ``(longitudinal [m], lateral [m], lane heading there [rad], reliable)``.

    Hand-written float re-implementation of the stock ``local_coordinates`` /
    ``heading_at`` of StraightLane, SineLane and CircularLane; used only for pruning,
    never for a decision.
    """
    kind = p[0]
    if kind == _CIRCLE:
        cx, cy, radius, sp, direction = p[6:11]
        dx, dy = x - cx, y - cy
        r = math.hypot(dx, dy)
        w = _wrap(math.atan2(dy, dx) - sp)
        # away from the wrap cut and from the centre (where atan2 is ill-conditioned)
        reliable = abs(w) < math.pi - _WRAP_EDGE and r > 1e-3 * (
            1.0 + abs(x) + abs(y) + abs(cx) + abs(cy)
        )
        s = direction * w * radius
        lat = direction * (radius - r)
        heading = direction * s / radius + sp + _HALF_PI * direction
        return s, lat, heading, reliable
    sx, sy, ux, uy, lx, ly, head = p[6:13]
    dx, dy = x - sx, y - sy
    s = dx * ux + dy * uy
    lat = dx * lx + dy * ly
    if kind == _SINE:
        amp, puls, phase = p[13:16]
        arg = puls * s + phase
        lat -= amp * math.sin(arg)
        head = head + math.atan(amp * puls * math.cos(arg))
    return s, lat, head, True


_F64 = np.dtype(np.float64)


def _memo_local_coordinates(orig: Any, memo: dict[bytes, Any]) -> Any:
    """A drop-in ``lane.local_coordinates`` that memoises ``orig`` by the exact input bits.

    Hand-written: the stock method is a pure function of the position, so a float64
    (2,) array with the same bytes gives the same (immutable) result tuple; any other
    input goes straight to the stock method.
    """

    def local_coordinates(position: Any) -> Any:
        if type(position) is np.ndarray and position.dtype is _F64 and position.shape == (2,):
            key = position.tobytes()
            result = memo.get(key)
            if result is None:
                result = memo[key] = orig(position)
            return result
        return orig(position)

    local_coordinates._taec_memo = True  # type: ignore[attr-defined]
    return local_coordinates


_VEC_MIN = 12


def _maybe_on_lane(
    p: tuple,
    xs: np.ndarray,
    ys: np.ndarray,
    mag: np.ndarray,
    usable: np.ndarray,
    not_skipped: np.ndarray,
) -> np.ndarray:
    """Indices of objects that may pass the stock ``on_lane(margin=1)`` test of lane ``p``.

    Vectorised twin of the pruning in ``FastRoad._nb_entries`` (same approximate
    maths as :func:`_approx_local`, same margins); objects without usable float
    coordinates are always kept, Landmarks (``not_skipped`` False) never.
    """
    kind, gain, scale, length, half_width, vlen = p[:6]
    if kind == _CIRCLE:
        cx, cy, radius, sp, direction = p[6:11]
        dx, dy = xs - cx, ys - cy
        r = np.hypot(dx, dy)
        w = ((np.arctan2(dy, dx) - sp + math.pi) % _TWO_PI) - math.pi
        reliable = (np.abs(w) < math.pi - _WRAP_EDGE) & (r > 1e-3 * (mag + abs(cx) + abs(cy)))
        s = direction * w * radius
        lat = direction * (radius - r)
    else:
        sx, sy, ux, uy, lx, ly = p[6:12]
        dx, dy = xs - sx, ys - sy
        s = dx * ux + dy * uy
        lat = dx * lx + dy * ly
        if kind == _SINE:
            amp, puls, phase = p[13:16]
            lat = lat - amp * np.sin(puls * s + phase)
        reliable = True
    err = _REL_TOL * gain * (mag + scale)
    off = (np.abs(lat) - err > half_width + 1.0) | (s + err < -vlen) | (s - err >= length + vlen)
    keep = ~(off & reliable & usable) & not_skipped
    return np.flatnonzero(keep)


# --------------------------------------------------------------------------- network


class FastRoadNetwork(RoadNetwork):
    """A RoadNetwork whose ``get_closest_lane_index`` prunes lanes before the stock test.

    Same result as the stock method, bit for bit: approximate distances with a rigorous
    error margin discard lanes that cannot be the (first) minimum; the survivors are
    scored with the stock ``lane.distance_with_heading`` and the stock ``np.argmin``.
    """

    def __init__(self) -> None:
        super().__init__()
        self._fr_reset()

    def _fr_reset(self) -> None:
        """Drop the lane table (rebuilt lazily); returns None."""
        self._fr_lanes: list[AbstractLane] | None = None
        self._fr_indexes: list[LaneIndex] = []
        self._fr_params: list[tuple | None] = []
        self._fr_bounds: tuple | None = None
        self._fr_straight: list[tuple] | None = None

    def __getstate__(self) -> dict[str, Any]:
        """Instance dict without the lane table (copies rebuild it); returns a dict."""
        state = self.__dict__.copy()
        state.update(
            _fr_lanes=None, _fr_indexes=[], _fr_params=[], _fr_bounds=None, _fr_straight=None
        )
        return state

    def _fr_table(self) -> list[AbstractLane]:
        """The graph's lanes in stock iteration order, revalidated on every call."""
        lanes = [lane for to_dict in self.graph.values() for ls in to_dict.values() for lane in ls]
        # list == compares by identity first: cheap, and catches any graph edit
        if lanes != getattr(self, "_fr_lanes", None):
            self._fr_indexes = [
                (_from, _to, _id)
                for _from, to_dict in self.graph.items()
                for _to, ls in to_dict.items()
                for _id in range(len(ls))
            ]
            self._fr_params = [_lane_params(lane) for lane in lanes]
            self._fr_bounds = _lower_bound_table(self._fr_params)
            self._fr_straight = _straight_table(self._fr_params)
            self._fr_lanes = lanes
        return lanes

    def get_closest_lane_index(
        self, position: np.ndarray, heading: float | None = None
    ) -> LaneIndex:
        """Index ``(from, to, id)`` of the lane closest to a world position [m] and heading [rad].

        Identical to :meth:`RoadNetwork.get_closest_lane_index`.
        """
        try:
            x, y = float(position[0]), float(position[1])
            ok = len(position) == 2 and math.isfinite(x) and math.isfinite(y)
            h = None if heading is None else float(heading)
            ok = ok and (h is None or math.isfinite(h))
        except (TypeError, ValueError, IndexError):
            ok = False
        if not ok:
            return super().get_closest_lane_index(position, heading)
        lanes = self._fr_table()
        if not lanes:
            return super().get_closest_lane_index(position, heading)
        params = self._fr_params
        mag = 1.0 + abs(x) + abs(y) + (0.0 if h is None else abs(h))
        exact: dict[int, Any] = {}
        bounds = self._fr_bounds
        straight = self._fr_straight
        if bounds is None and straight is not None:
            # Hot path (highway): only straight lanes, few of them. Inlined copy of the
            # interval logic below, with the same maths as _approx_local.
            best_hi = math.inf
            lo_list = []
            for sx, sy, ux, uy, lx, ly, head, length, tol in straight:
                dx, dy = x - sx, y - sy
                s = dx * ux + dy * uy
                d = abs(dx * lx + dy * ly) + max(s - length, 0.0) + max(0.0 - s, 0.0)
                if h is not None:
                    d += abs(((h - head + math.pi) % _TWO_PI) - math.pi)
                err = tol * (mag + 1.0)
                lo_list.append(d - err)
                if d + err < best_hi:
                    best_hi = d + err
            candidates = [k for k, lo in enumerate(lo_list) if lo <= best_hi]
            if len(candidates) == 1:
                return self._fr_indexes[candidates[0]]  # see the general case below
            scores = [lanes[k].distance_with_heading(position, heading) for k in candidates]
            return self._fr_indexes[candidates[int(np.argmin(scores))]]

        def interval(k: int) -> tuple[float, float]:
            """[lo, hi] around lane k's stock distance (exact when not approximable)."""
            p = params[k]
            if p is not None:
                s, lat, lane_heading, reliable = _approx_local(p, x, y)
                if reliable:
                    length = p[3]
                    d = abs(lat) + max(s - length, 0.0) + max(0.0 - s, 0.0)
                    if h is not None:
                        d += abs(_wrap(h - lane_heading))
                    err = _REL_TOL * p[1] * (mag + p[2])
                    return d - err, d + err
            d = lanes[k].distance_with_heading(position, heading)  # the stock score
            exact[k] = d
            df = float(d)
            return (-math.inf, math.inf) if math.isnan(df) else (df, df)

        los: dict[int, float] = {}
        best_hi = math.inf
        if bounds is None:  # few lanes: bound every lane
            for k in range(len(lanes)):
                lo, hi = interval(k)
                los[k] = lo
                best_hi = min(best_hi, hi)
        else:
            # Many lanes: a vectorised lower bound of each lane's distance; lanes are
            # bounded in increasing lower-bound order until no other can beat best_hi.
            cx, cy, rad, circ, slack, always = bounds
            t = np.hypot(x - cx, y - cy) - rad
            lb = np.maximum(t, -t * circ) - slack * mag
            lbl = lb.tolist()
            for k in always:
                lo, hi = interval(k)
                los[k] = lo
                best_hi = min(best_hi, hi)
            for k in np.argsort(lb, kind="stable").tolist():
                if lbl[k] > best_hi:
                    break  # this lane and all later ones are certainly farther
                if k not in los:
                    lo, hi = interval(k)
                    los[k] = lo
                    best_hi = min(best_hi, hi)
        candidates = sorted(k for k, lo in los.items() if lo <= best_hi)
        if len(candidates) == 1:
            # The lane achieving best_hi is always a candidate; if it is the only one,
            # every other lane's stock distance is strictly larger (and finite).
            return self._fr_indexes[candidates[0]]
        scores = []
        for k in candidates:
            if k not in exact:
                exact[k] = lanes[k].distance_with_heading(position, heading)
            scores.append(exact[k])
        # Stock rule: first minimum (first NaN) among all lanes; non-candidates are
        # strictly larger than the candidates' minimum, so they cannot change it.
        return self._fr_indexes[candidates[int(np.argmin(scores))]]


_MANY_LANES = 12


def _straight_table(params: list[tuple | None]) -> list[tuple] | None:
    """Per-lane ``(sx, sy, ux, uy, lx, ly, heading, length, tol)`` if all lanes are straight.

    For the inlined hot path of ``get_closest_lane_index``; None otherwise. ``tol`` is
    ``_REL_TOL * gain`` and ``scale`` is folded in (see :func:`_lane_params`).
    """
    if len(params) > _MANY_LANES or any(p is None or p[0] != _STRAIGHT for p in params):
        return None
    table = []
    for p in params:
        assert p is not None
        gain, scale, length = p[1:4]
        # err = _REL_TOL * gain * (mag + scale) <= tol * (mag + 1) with tol below
        tol = _REL_TOL * gain * (1.0 + scale)
        table.append((*p[6:13], length, tol))
    return table


def _lower_bound_table(params: list[tuple | None]) -> tuple | None:
    """Arrays for a cheap lower bound of every lane's stock distance, or None if few lanes.

    Hand-written geometry: the distance ``|lat| + max(s - L, 0) + max(-s, 0) (+ angle)``
    is at least ``| |p - c| - R |`` for a circular lane (c, R) and at least
    ``|p - m| - L/2 - |amplitude|`` for a straight or sine lane (m: mid-point of the
    base segment), since it bounds the length of a path from p to the centre line.
    Returns ``(cx, cy, rad, circ, slack, always)``: the bound is
    ``max(t, -t * circ) - slack * (1 + |x| + |y| + |heading|)`` with
    ``t = hypot(x - cx, y - cy) - rad``; ``always`` lists unsupported lanes.
    """
    if len(params) <= _MANY_LANES:
        return None
    cx: list[float] = []
    cy: list[float] = []
    rad: list[float] = []
    circ: list[float] = []
    slack: list[float] = []
    always: list[int] = []
    for k, p in enumerate(params):
        if p is None:
            always.append(k)
            for column in (cx, cy, rad, circ, slack):
                column.append(0.0)
            continue
        kind, gain, scale, length = p[:4]
        if kind == _CIRCLE:
            c_x, c_y, radius = p[6:9]
            centre_x, centre_y, radius_k, circ_k = c_x, c_y, abs(radius), 1.0
        else:
            sx, sy, ux, uy = p[6:10]
            amp = abs(p[13]) if kind == _SINE else 0.0
            centre_x, centre_y = sx + 0.5 * length * ux, sy + 0.5 * length * uy
            radius_k, circ_k = 0.5 * abs(length) + amp, 0.0
        cx.append(centre_x)
        cy.append(centre_y)
        rad.append(radius_k)
        circ.append(circ_k)
        slack.append(_REL_TOL * gain * (1.0 + scale))
    arrays = [np.array(a, dtype=np.float64) for a in (cx, cy, rad, circ, slack)]
    return (*arrays, always)


# --------------------------------------------------------------------------- road


def _stock_entry(
    lane: AbstractLane,
    lane_id: int,
    i: int,
    obj: Any,
    s_memo: dict[tuple[int, int], float],
    entries: list[tuple[int, float]],
) -> None:
    """The stock on-lane test for one vehicle: memoise its longitudinal [m], keep it if on."""
    pos = obj.position
    s_v, lat_v = lane.local_coordinates(pos)
    s_memo[(lane_id, id(obj))] = s_v
    if lane.on_lane(pos, s_v, lat_v, margin=1):
        entries.append((i, s_v))


class FastRoad(Road):
    """A Road with cached neighbour search and pruned collision checks.

    ``neighbour_vehicles`` during ``act`` and every collision check in ``step`` give the
    stock results bit for bit; outside ``act``, ``neighbour_vehicles`` is the stock code.
    """

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self._fr_init()

    # ---- state

    def _fr_init(self) -> None:
        """Reset the per-act caches (none active); returns None."""
        self._nb_active = False
        self._nb_vlist: list | None = None
        self._nb_olist: list | None = None
        self._nb_nv = -1
        self._nb_no = -1
        self._nb_objs: list = []
        self._nb_xy: list[tuple[float, float] | None] = []
        self._nb_skip: list[bool] = []
        self._nb_index: dict[int, tuple[int, ...]] = {}
        self._nb_lanes: dict[int, tuple[AbstractLane, list[tuple[int, float]]]] = {}
        self._nb_s: dict[tuple[int, int], float] = {}
        self._nb_offsets: dict[LaneIndex, list[tuple[AbstractLane, float]]] = {}
        self._nb_params: dict[int, tuple[AbstractLane, tuple | None]] = {}
        self._nb_lc_memo: dict[int, tuple[AbstractLane, dict[bytes, Any], Any]] = {}
        self._nb_lc_lanes: list[AbstractLane] = []
        self._nb_arr: tuple | None = None

    def __getstate__(self) -> dict[str, Any]:
        """Instance dict with empty caches (deep copies, pickles); returns a dict."""
        keep = {k: v for k, v in self.__dict__.items() if not k.startswith("_nb_")}
        clone = object.__new__(type(self))
        clone._fr_init()
        keep.update({k: v for k, v in clone.__dict__.items() if k.startswith("_nb_")})
        for k in ("_tr_cache", "_tr_times"):
            if k in keep:
                keep[k] = None
        return keep

    # ---- act: neighbour search

    def act(self) -> None:
        """Decide every entity's action (stock code) with the caches on; returns None."""
        self._memo_on()
        try:
            self._nb_build()
            self._nb_active = True
            super().act()
        finally:
            self._nb_active = False
            self._nb_build(clear=True)
            self._memo_off()

    def _memo_on(self) -> None:
        """Shadow each lane's ``local_coordinates`` with its exact memo; returns None.

        Instance attributes on this road's own lanes, removed again by ``_memo_off``, so
        lanes look stock outside ``act``/``step``. The memo survives from ``step`` to the
        next ``act`` (same positions) and is cleared at each ``step``.
        """
        graph = getattr(self.network, "graph", None) or {}
        lanes = [lane for to_dict in graph.values() for ls in to_dict.values() for lane in ls]
        memos = self._nb_lc_memo
        installed = []
        for lane in lanes:
            d = lane.__dict__
            if "local_coordinates" in d:
                continue  # already shadowed (by us or by someone else): leave it
            entry = memos.get(id(lane))
            if entry is None or entry[0] is not lane:
                # one memo and one shadow function per lane, reused for the road's life
                table: dict[bytes, Any] = {}
                entry = (lane, table, _memo_local_coordinates(lane.local_coordinates, table))
                memos[id(lane)] = entry
            d["local_coordinates"] = entry[2]
            installed.append(lane)
        self._nb_lc_lanes = installed

    def _memo_off(self) -> None:
        """Remove the memo shadows installed by ``_memo_on``; returns None."""
        for lane in self._nb_lc_lanes:
            fn = lane.__dict__.get("local_coordinates")
            if getattr(fn, "_taec_memo", False):
                del lane.__dict__["local_coordinates"]
        self._nb_lc_lanes = []

    def _nb_build(self, clear: bool = False) -> None:
        """(Re)build the per-act snapshot of road objects; returns None."""
        self._nb_lanes = {}
        self._nb_s = {}
        self._nb_offsets = {}
        if clear:
            self._nb_objs, self._nb_xy, self._nb_skip, self._nb_index = [], [], [], {}
            self._nb_vlist = self._nb_olist = None
            self._nb_nv = self._nb_no = -1
            return
        objs = self.vehicles + self.objects  # the stock iteration order
        self._nb_vlist, self._nb_olist = self.vehicles, self.objects
        self._nb_nv, self._nb_no = len(self.vehicles), len(self.objects)
        self._nb_objs = objs
        xy: list[tuple[float, float] | None] = []
        index: dict[int, tuple[int, ...]] = {}
        skip: list[bool] = []
        for i, o in enumerate(objs):
            skip.append(isinstance(o, Landmark))
            index[id(o)] = index.get(id(o), ()) + (i,)
            try:
                pos = o.position
                px, py = float(pos[0]), float(pos[1])
                good = len(pos) == 2 and math.isfinite(px) and math.isfinite(py)
            except (TypeError, ValueError, IndexError, AttributeError):
                good = False
            xy.append((px, py) if good else None)
        self._nb_xy, self._nb_index, self._nb_skip = xy, index, skip
        self._nb_arr = None
        if len(objs) >= _VEC_MIN:  # numpy pays off for the pruning from here on
            usable = np.array([q is not None for q in xy], dtype=bool)
            xs = np.array([q[0] if q is not None else 0.0 for q in xy], dtype=np.float64)
            ys = np.array([q[1] if q is not None else 0.0 for q in xy], dtype=np.float64)
            not_skipped = ~np.array(skip, dtype=bool)
            self._nb_arr = (xs, ys, 1.0 + np.abs(xs) + np.abs(ys), usable, not_skipped)

    def _nb_fresh(self) -> bool:
        """Whether the per-act snapshot still matches the road's object lists."""
        return (
            len(self.vehicles) == self._nb_nv
            and len(self.objects) == self._nb_no
            and self.vehicles is self._nb_vlist
            and self.objects is self._nb_olist
        )

    def _nb_lane_params(self, lane: AbstractLane) -> tuple | None:
        entry = self._nb_params.get(id(lane))
        if entry is None or entry[0] is not lane:
            entry = (lane, _lane_params(lane))
            self._nb_params[id(lane)] = entry
        return entry[1]

    def _nb_entries(self, lane: AbstractLane) -> list[tuple[int, float]]:
        """``(object index, stock longitudinal [m])`` of every object on ``lane`` (margin 1 m).

        Same membership as the stock test ``lane.on_lane(p, *lane.local_coordinates(p),
        margin=1)``, in object order.
        """
        cached = self._nb_lanes.get(id(lane))
        if cached is not None and cached[0] is lane:
            return cached[1]
        p = self._nb_lane_params(lane)
        entries: list[tuple[int, float]] = []
        s_memo = self._nb_s
        lane_id = id(lane)
        objs = self._nb_objs
        if p is not None and self._nb_arr is not None:
            for i in _maybe_on_lane(p, *self._nb_arr).tolist():
                _stock_entry(lane, lane_id, i, objs[i], s_memo, entries)
            self._nb_lanes[lane_id] = (lane, entries)
            return entries
        if p is not None:
            _, gain, scale, length, half_width, vlen = p[:6]
            lat_max = half_width + 1.0
        for i, o in enumerate(objs):
            if self._nb_skip[i]:
                continue
            xy = self._nb_xy[i]
            if p is not None and xy is not None:
                s_a, lat_a, _, reliable = _approx_local(p, xy[0], xy[1])
                if reliable:
                    err = _REL_TOL * gain * (1.0 + abs(xy[0]) + abs(xy[1]) + scale)
                    if (
                        abs(lat_a) - err > lat_max
                        or s_a + err < -vlen
                        or s_a - err >= length + vlen
                    ):
                        continue  # certainly off the lane: the stock test says so too
            _stock_entry(lane, lane_id, i, o, s_memo, entries)
        self._nb_lanes[lane_id] = (lane, entries)
        return entries

    def _nb_lanes_offsets(
        self, lane_index: LaneIndex, lane: AbstractLane
    ) -> list[tuple[AbstractLane, float]]:
        """The stock ``lanes_offsets`` list of ``neighbour_vehicles`` (copied code), cached."""
        key = (lane_index, self.neighbour_vehicles_connected_lanes)
        cached = self._nb_offsets.get(key)
        if cached is not None:
            return cached
        lanes_offsets: list[tuple[AbstractLane, float]] = [(lane, 0)]
        if self.neighbour_vehicles_connected_lanes:
            _from, _to, _id = lane_index
            for next_lanes in self.network.graph.get(_to, {}).values():
                if _id < len(next_lanes):
                    lanes_offsets.append((next_lanes[_id], lane.length))
                elif next_lanes:
                    lanes_offsets.append((next_lanes[0], lane.length))
            for to_dict in self.network.graph.values():
                if _from in to_dict:
                    prev_lanes = to_dict[_from]
                    if _id < len(prev_lanes):
                        prev_lane = prev_lanes[_id]
                    elif prev_lanes:
                        prev_lane = prev_lanes[0]
                    else:
                        continue
                    lanes_offsets.append((prev_lane, -prev_lane.length))
        self._nb_offsets[key] = lanes_offsets
        return lanes_offsets

    def neighbour_vehicles(
        self, vehicle: Vehicle, lane_index: LaneIndex = None
    ) -> tuple[Vehicle | None, Vehicle | None]:
        """Preceding and following objects of ``vehicle`` on a lane; returns ``(front, rear)``.

        Identical to :meth:`Road.neighbour_vehicles` (each may be None).
        """
        if not self._nb_active:
            return super().neighbour_vehicles(vehicle, lane_index)
        if not self._nb_fresh():
            self._nb_build()
        lane_index = lane_index or vehicle.lane_index
        if not lane_index:
            return None, None
        lane = self.network.get_lane(lane_index)
        own = self._nb_index.get(id(vehicle), ())
        if own:
            key = (id(lane), id(vehicle))
            s = self._nb_s.get(key)
            if s is None:
                s = lane.local_coordinates(vehicle.position)[0]
                self._nb_s[key] = s
        else:
            s = lane.local_coordinates(vehicle.position)[0]

        lanes_offsets = self._nb_lanes_offsets(lane_index, lane)
        pairs: Any
        if len(lanes_offsets) == 1:
            # offset 0 (the lane itself): stock's s_v + 0 only maps -0.0 to 0.0, which
            # compares the same, so the cached entries are used as they are
            pairs = self._nb_entries(lane)
        else:
            # stock: an object counts on the first lane of the list it is on
            assigned: dict[int, float] = {}
            for search_lane, off in lanes_offsets:
                for i, s_v in self._nb_entries(search_lane):
                    if i not in assigned:
                        assigned[i] = s_v + off
            pairs = sorted(assigned.items())

        # stock selection, in object order (ties: last front, first rear)
        s_front = s_rear = None
        i_front = i_rear = -1
        for i, s_v in pairs:
            if i in own:
                continue  # stock: `v is vehicle`
            if s <= s_v and (s_front is None or s_v <= s_front):
                s_front = s_v
                i_front = i
            if s_v < s and (s_rear is None or s_v > s_rear):
                s_rear = s_v
                i_rear = i
        objs = self._nb_objs
        return (objs[i_front] if i_front >= 0 else None, objs[i_rear] if i_rear >= 0 else None)

    # ---- step: collisions

    def step(self, dt: float) -> None:
        """Step every entity by ``dt`` [s] (stock), then the stock collision checks, pruned."""
        for entry in self._nb_lc_memo.values():
            entry[1].clear()  # positions are about to change
        self._memo_on()
        try:
            for vehicle in self.vehicles:
                vehicle.step(dt)
        finally:
            self._memo_off()
        vehicles, objects = self.vehicles, self.objects
        pairs = _collision_candidates(vehicles, objects, dt)
        if pairs is None:  # few pairs or unusual objects: the stock loop
            for i, vehicle in enumerate(vehicles):
                for other in vehicles[i + 1 :]:
                    vehicle.handle_collisions(other, dt)
                for other in objects:
                    vehicle.handle_collisions(other, dt)
            return
        # handle_collisions only changes impact/crashed/hit, never positions or speeds,
        # so candidates computed up front stay valid; pairs are in the stock order.
        for i, other in pairs:
            vehicles[i].handle_collisions(other, dt)


_FEW_PAIRS = 30


def _collision_candidates(
    vehicles: list[RoadObject], objects: list[RoadObject], dt: float
) -> list[tuple[int, RoadObject]] | None:
    """Pairs ``(i, other)`` that may pass ``vehicles[i]._is_colliding(other, dt)``'s sphere test.

    In the stock order (by i; then later vehicles, then objects). A pair is dropped only
    if its approximate centre distance [m] exceeds the stock bound
    ``(diag_i + diag_j) / 2 + speed_i * dt`` by more than a rigorous rounding margin, in
    which case the stock test also returns "no contact" and handle_collisions does
    nothing. NaN or inf values are kept. Returns None (use the stock loop) for few pairs
    or if the objects cannot be stacked.
    """
    n, m = len(vehicles), len(objects)
    if n * (n - 1) // 2 + n * m < _FEW_PAIRS:
        return None  # numpy overhead would exceed the stock loop's cost
    try:
        pv = np.array([v.position for v in vehicles], dtype=np.float64)
        dv = np.array([v.diagonal for v in vehicles], dtype=np.float64)
        sv = np.array([v.speed for v in vehicles], dtype=np.float64) * dt
        if pv.shape != (n, 2) or dv.shape != (n,) or sv.shape != (n,):
            return None
        if m:
            po = np.array([o.position for o in objects], dtype=np.float64)
            do = np.array([o.diagonal for o in objects], dtype=np.float64)
            if po.shape != (m, 2) or do.shape != (m,):
                return None
    except (TypeError, ValueError, AttributeError):
        return None

    def keep(pa: np.ndarray, da: np.ndarray, pb: np.ndarray, db: np.ndarray) -> np.ndarray:
        delta = pb[None, :, :] - pa[:, None, :]
        dist = np.sqrt(delta[..., 0] ** 2 + delta[..., 1] ** 2)
        bound = (da[:, None] + db[None, :]) / 2 + sv[:, None]
        margin = _REL_TOL * (1.0 + dist + np.abs(bound) + np.abs(pa).sum(1)[:, None])
        with np.errstate(invalid="ignore"):
            far = (dist - bound) > margin  # NaN -> False -> kept
        return ~far

    vv = np.triu(keep(pv, dv, pv, dv), 1)
    ii, jj = np.nonzero(vv)
    if not m:
        return [(i, vehicles[j]) for i, j in zip(ii.tolist(), jj.tolist(), strict=True)]
    io, ko = np.nonzero(keep(pv, dv, po, do))
    merged = [(i, 0, j) for i, j in zip(ii.tolist(), jj.tolist(), strict=True)]
    merged += [(i, 1, k) for i, k in zip(io.tolist(), ko.tolist(), strict=True)]
    merged.sort()
    return [(i, vehicles[j] if kind == 0 else objects[j]) for i, kind, j in merged]


# --------------------------------------------------------------------------- regulation


def _prediction_is_pure(vehicle: Vehicle) -> bool:
    """Whether the stock prediction of ``vehicle`` depends only on its own kinematic state.

    True for ControlledVehicle's predictor (lane, position, speed, route) and for
    Vehicle's one (a deep copy stepped with stock ``act``/``step``) when those methods are
    the stock ones; such predictions cannot change during one rule pass, which only
    edits ``target_speed``/``color``/yield flags.
    """
    t = type(vehicle)
    predictor = getattr(t, "predict_trajectory_constant_speed", None)
    if predictor is ControlledVehicle.predict_trajectory_constant_speed:
        return True
    return (
        predictor is Vehicle.predict_trajectory_constant_speed
        and t.act is Vehicle.act
        and t.step is Vehicle.step
        and t.clip_actions is Vehicle.clip_actions
        and t.on_state_update is Vehicle.on_state_update
    )


class FastRegulatedRoad(RegulatedRoad, FastRoad):
    """RegulatedRoad (intersection) on FastRoad, with trajectory predictions cached per rule pass.

    MRO: FastRegulatedRoad, RegulatedRoad, FastRoad, Road, so ``RegulatedRoad.step``
    enforces the rules and then calls ``FastRoad.step``.
    """

    def _fr_init(self) -> None:
        super()._fr_init()
        self._tr_cache: dict[int, tuple] | None = None
        self._tr_times: dict[tuple[float, float], np.ndarray] | None = None

    def enforce_road_rules(self) -> None:
        """Stock ``RegulatedRoad.enforce_road_rules`` with the prediction cache on; returns None."""
        self._tr_cache = {}
        self._tr_times = {}
        try:
            super().enforce_road_rules()
        finally:
            self._tr_cache = None
            self._tr_times = None

    @staticmethod
    def is_conflict_possible(
        v1: ControlledVehicle,
        v2: ControlledVehicle,
        horizon: int = 3,
        step: float = 0.25,
    ) -> bool | None:
        """Stock ``RegulatedRoad.is_conflict_possible``: True if a conflict is possible, else None.

        Predictions are reused within one ``enforce_road_rules`` pass and time points whose
        centres are certainly farther than ``v1.LENGTH`` [m] are skipped (the stock loop
        ``continue``s on them).
        """
        road = getattr(v1, "road", None)
        cache = getattr(road, "_tr_cache", None)
        if cache is None or getattr(v2, "road", None) is not road:
            return RegulatedRoad.is_conflict_possible(v1, v2, horizon, step)
        assert isinstance(road, FastRegulatedRoad)
        p1, h1, a1 = _cached_prediction(road, v1, horizon, step)
        p2, h2, a2 = _cached_prediction(road, v2, horizon, step)
        n = min(len(p1), len(p2))
        length1 = v1.LENGTH
        if a1 is not None and a2 is not None:
            d = a2[:n] - a1[:n]
            dist = np.sqrt(d[:, 0] ** 2 + d[:, 1] ** 2)
            margin = _REL_TOL * (1.0 + dist + abs(length1) + np.abs(a1[:n]).sum(1))
            with np.errstate(invalid="ignore"):
                far = (dist - length1) > margin
            steps: list[int] = np.flatnonzero(~far).tolist()
        else:
            steps = list(range(n))
        for t in steps:
            position_1, heading_1, position_2, heading_2 = p1[t], h1[t], p2[t], h2[t]
            # stock code from here
            if np.linalg.norm(position_2 - position_1) > v1.LENGTH:
                continue
            if utils.rotated_rectangles_intersect(
                (position_1, 1.5 * v1.LENGTH, 0.9 * v1.WIDTH, heading_1),
                (position_2, 1.5 * v2.LENGTH, 0.9 * v2.WIDTH, heading_2),
            ):
                return True
        return None


def _cached_prediction(
    road: FastRegulatedRoad, vehicle: Vehicle, horizon: float, step: float
) -> tuple[Any, Any, np.ndarray | None]:
    """Stock ``predict_trajectory_constant_speed`` of ``vehicle`` for the regulation times.

    Returns ``(positions [m], headings [rad], positions stacked as an (T, 2) array or
    None)``; cached for the current rule pass when the vehicle uses a stock predictor.
    """
    times_key = (horizon, step)
    cache, times_cache = road._tr_cache, road._tr_times
    cacheable = cache is not None and times_cache is not None and _prediction_is_pure(vehicle)
    if cache is not None and times_cache is not None and cacheable:
        hit = cache.get(id(vehicle))
        if hit is not None and hit[0] is vehicle and hit[1] == times_key:
            return hit[2]
        times = times_cache.get(times_key)
        if times is None:
            times = np.arange(step, horizon, step)  # as in the stock code
            times_cache[times_key] = times
    else:
        times = np.arange(step, horizon, step)
    positions, headings = vehicle.predict_trajectory_constant_speed(times)
    stacked: np.ndarray | None
    try:
        stacked = np.array(positions, dtype=np.float64)
        if stacked.shape != (len(positions), 2):
            stacked = None
    except (TypeError, ValueError):
        stacked = None
    result = (positions, headings, stacked)
    if cache is not None and cacheable:
        cache[id(vehicle)] = (vehicle, times_key, result)
    return result


# --------------------------------------------------------------------------- install

_FAST_CLASSES: dict[type, type] = {Road: FastRoad, RegulatedRoad: FastRegulatedRoad}


def make_road_fast(road: Road) -> Road:
    """Turn ``road`` (a stock Road or RegulatedRoad) into its fast version in place; returns it.

    Swaps the instance's class (and its exact-``RoadNetwork`` network's class): state is
    untouched, only this instance is affected. Other Road subclasses are left stock,
    with a warning.
    """
    if isinstance(road, FastRoad):
        return road
    target = _FAST_CLASSES.get(type(road))
    if target is None:
        warnings.warn(
            f"use_fast_road: {type(road).__name__} is not supported, left stock",
            stacklevel=2,
        )
        return road
    road.__class__ = target
    road._fr_init()
    network = road.network
    if type(network) is RoadNetwork:
        network.__class__ = FastRoadNetwork
        network._fr_reset()
    return road


def _after_road_built(env: Any) -> None:
    """Make ``env.road`` fast if there is one, then apply the env's road upgrade (the
    traffic core's, :func:`taec.envs.core_road.use_core_road`) if it has one; returns None."""
    road = getattr(env, "road", None)
    if road is not None:
        make_road_fast(road)
        upgrade = env.__dict__.get("_taec_road_upgrade")
        if upgrade is not None:
            upgrade(road)


# Hand-written hooks, bound to one env instance by use_fast_road. Module-level functions
# bound with types.MethodType, so copy.deepcopy(env) rebinds them to the copy.
def _hook_create_road(self: Any, *args: Any, **kwargs: Any) -> Any:
    result = self._taec_orig_create_road(*args, **kwargs)
    _after_road_built(self)
    return result


def _hook_make_road(self: Any, *args: Any, **kwargs: Any) -> Any:
    result = self._taec_orig_make_road(*args, **kwargs)
    _after_road_built(self)
    return result


def _hook_reset(self: Any, *args: Any, **kwargs: Any) -> Any:
    result = self._taec_orig_reset(*args, **kwargs)
    _after_road_built(self)
    return result


_HOOKS = {"_create_road": _hook_create_road, "_make_road": _hook_make_road, "_reset": _hook_reset}


def use_fast_road(env: Any) -> None:
    """Make a highway-env env (a ``gym.make`` result or its ``.unwrapped``) use FastRoad.

    Returns None. The current road (if any) is converted now, and the env instance's
    ``_create_road`` / ``_make_road`` (right after the road is built, so the reset
    warm-up is fast too) and ``_reset`` (fallback) are wrapped so that every future
    ``reset()`` converts the new road. Only this env instance is touched: the wrappers
    are instance attributes (bound methods, so ``copy.deepcopy(env)`` rebinds them), the
    installed package and the classes are not modified. Calling it twice is harmless.
    """
    u = getattr(env, "unwrapped", env)
    if not u.__dict__.get("_taec_fast_road", False):
        for name, hook in _HOOKS.items():
            if not callable(getattr(type(u), name, None)):
                continue
            setattr(u, f"_taec_orig{name}", getattr(u, name))  # the current bound method
            setattr(u, name, types.MethodType(hook, u))
        u._taec_fast_road = True
    _after_road_built(u)
