"""Routes to a destination and a tracker of progress along them.

A route is the polyline of the centre lines of the lanes from the ego's spawn point to
the destination, sampled every ``step_m`` metres with ``lane.position(s, 0)``. On every
road it takes the lane that continues the previous one (the roundabout's outer ring,
where the entry and the exit join it), and consecutive points are never more than
``MAX_JUMP_M`` apart. Where highway-env's lanes do not meet (the roundabout's entry
and exit end ~6 m from the ring), the route blends them with a cubic Hermite curve
over ``BRIDGE_M`` of each (the blend crosses gaps between lane polygons, so points near
the route count as road: ``ScenarioEnv.is_off_road``); any other jump is an error.

Progress is the arc length of the nearest point on the polyline, searched only in a
window around the previous progress, counted only while the ego is within the
corridor (``corridor_m`` of the route), and never allowed to decrease, so that loops,
lane changes and wrong turns cannot make it jump or grow. ``lateral_m`` is the distance
to the route, which the reward's lateral factor and the ``off_road`` termination use.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from highway_env.road.road import LaneIndex, RoadNetwork

__all__ = ["Route", "build_route", "RouteTracker", "MAX_JUMP_M"]

MAX_JUMP_M = 0.5
"""Largest allowed distance between consecutive route points [m]."""
BRIDGE_M = 4.0
"""Where two lanes do not meet, this much of each is replaced by a smooth blend [m]."""


@dataclass(frozen=True)
class Route:
    """A sampled route; ``points (M, 2)`` [m] and cumulative arc length ``s (M,)`` [m]."""

    points: np.ndarray
    s: np.ndarray
    lanes: tuple[LaneIndex, ...]

    @property
    def length(self) -> float:
        """Route length [m]."""
        return float(self.s[-1])

    def distance(self, xy: np.ndarray, s_lo: float, s_hi: float) -> np.ndarray:
        """Distance [m] of points ``xy (N, 2)`` to the route between arc lengths s_lo..s_hi."""
        lo = max(0, int(np.searchsorted(self.s, s_lo)) - 1)
        hi = min(len(self.s) - 1, max(int(np.searchsorted(self.s, s_hi)), lo + 1))
        a, b = self.points[lo:hi], self.points[lo + 1 : hi + 1]
        ab = b - a
        seg2 = np.maximum((ab * ab).sum(-1), 1e-12)
        rel = xy[:, None, :] - a[None]
        u = np.clip((rel * ab[None]).sum(-1) / seg2, 0.0, 1.0)
        d = rel - u[..., None] * ab[None]
        return np.sqrt((d * d).sum(-1)).min(axis=1)


def build_route(
    network: RoadNetwork,
    start: LaneIndex,
    start_longitudinal: float,
    nodes: list[str],
    end_longitudinal: float | None,
    step_m: float = 0.5,
) -> Route:
    """Sample the route that starts on lane ``start`` at ``start_longitudinal`` [m].

    Args:
        network: the road network.
        start: the spawn lane ``(from, to, id)``.
        start_longitudinal: spawn position along that lane [m].
        nodes: further nodes to pass through after ``start[1]``; the route follows lane
            ``id`` on every edge when it exists, else lane 0.
        end_longitudinal: where the route ends on its last lane [m]; ``None`` is the
            lane's end.
        step_m: sampling distance [m].

    Returns:
        The :class:`Route`.
    """
    lanes: list[LaneIndex] = [start]
    prev = start[1]
    for node in nodes:
        # the lane of this road whose start continues the previous lane's end
        last = network.get_lane(lanes[-1])
        end = last.position(last.length, 0.0)
        group = network.graph[prev][node]
        best = min(
            range(len(group)), key=lambda i: float(np.hypot(*(group[i].position(0, 0) - end)))
        )
        lanes.append((prev, node, best))
        prev = node
    segs: list[np.ndarray] = []
    for i, idx in enumerate(lanes):
        lane = network.get_lane(idx)
        a = start_longitudinal if i == 0 else 0.0
        b = lane.length if i < len(lanes) - 1 or end_longitudinal is None else end_longitudinal
        if b <= a:
            raise ValueError(f"route lane {idx}: end {b} m is not after start {a} m")
        # 0.8: a sine lane's longitudinal coordinate is shorter than its arc
        n = max(2, int(np.ceil((b - a) / (0.8 * step_m))) + 1)
        segs.append(np.array([lane.position(s, 0.0) for s in np.linspace(a, b, n)]))
    points = segs[0]
    for seg in segs[1:]:
        gap = float(np.hypot(*(seg[0] - points[-1])))
        if gap > MAX_JUMP_M:
            # highway-env's lanes do not always meet (the roundabout's entries and exits
            # end ~6 m from the ring): blend the two lanes with a cubic Hermite curve.
            points, seg = _bridge(points, seg, BRIDGE_M, BRIDGE_M, step_m)
        points = np.concatenate([points, seg[1:] if gap <= 1e-9 else seg])
    d = np.hypot(*np.diff(points, axis=0).T)
    if d.size and d.max() > MAX_JUMP_M:
        k = int(np.argmax(d))
        raise ValueError(
            f"route {lanes} does not connect: a {d[k]:.2f} m jump at point {k} "
            f"(at most {MAX_JUMP_M} m)"
        )
    keep = np.concatenate([[True], d > 1e-9])
    points = points[keep]
    s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(points, axis=0).T))])
    return Route(points=points, s=s, lanes=tuple(lanes))


def _bridge(
    a: np.ndarray, b: np.ndarray, trim_a_m: float, trim_b_m: float, step_m: float
) -> tuple[np.ndarray, np.ndarray]:
    """Join polylines ``a`` then ``b`` smoothly; returns ``(a with the bridge, rest of b)``.

    Drops up to ``trim_a_m`` [m] from the end of ``a`` and ``trim_b_m`` from the start of
    ``b`` (at most half of each) and joins the cut points with a cubic Hermite curve
    whose end tangents are the polylines' directions there, sampled at most ``step_m``
    apart.
    """

    def cut(p: np.ndarray, from_end: bool) -> int:
        s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(p, axis=0).T))])
        length = min(trim_a_m if from_end else trim_b_m, 0.5 * s[-1])
        if from_end:
            return max(1, int(np.searchsorted(s, s[-1] - length)))
        return min(len(p) - 2, int(np.searchsorted(s, length)))

    ia, ib = cut(a, True), cut(b, False)
    p0, p1 = a[ia], b[ib]
    t0 = a[ia] - a[ia - 1]
    t1 = b[ib + 1] - b[ib]
    chord = float(np.hypot(*(p1 - p0)))
    t0 = t0 / max(float(np.hypot(*t0)), 1e-12) * chord
    t1 = t1 / max(float(np.hypot(*t1)), 1e-12) * chord
    n = max(3, int(np.ceil(2.5 * chord / step_m)) + 1)
    u = np.linspace(0.0, 1.0, n)[:, None]
    h00, h10 = 2 * u**3 - 3 * u**2 + 1, u**3 - 2 * u**2 + u
    h01, h11 = -2 * u**3 + 3 * u**2, u**3 - u**2
    curve = h00 * p0 + h10 * t0 + h01 * p1 + h11 * t1
    return np.concatenate([a[:ia], curve[:-1]]), b[ib:]


@dataclass
class RouteTracker:
    """Monotone progress along a route, within a corridor around it.

    ``window_back_m`` / ``window_ahead_m`` bound the search around the last progress, so
    a pass close to a later part of the route (a roundabout) is not mistaken for it.
    """

    route: Route
    corridor_m: float = 4.0
    """Progress counts only within this distance of the route [m]."""
    window_back_m: float = 5.0
    window_ahead_m: float = 25.0
    progress_m: float = field(default=0.0, init=False)
    lateral_m: float = field(default=0.0, init=False)
    """Distance from the ego to the route [m]."""
    heading_rad: float = field(default=0.0, init=False)
    """The route's direction at the nearest point [rad]."""

    def reset(self, position: np.ndarray) -> float:
        """Start tracking at ``position`` [m] (searched over the first window); returns progress."""
        self.progress_m = 0.0
        return self.update(position)

    def update(self, position: np.ndarray) -> float:
        """Advance with the ego's ``position (2,)`` [m]; returns the progress [m]."""
        r = self.route
        lo = int(np.searchsorted(r.s, self.progress_m - self.window_back_m, side="left"))
        hi = int(np.searchsorted(r.s, self.progress_m + self.window_ahead_m, side="right"))
        lo, hi = max(0, lo - 1), min(len(r.s) - 1, max(hi, lo + 1))
        a, b = r.points[lo:hi], r.points[lo + 1 : hi + 1]
        ab = b - a
        seg_len2 = np.maximum((ab * ab).sum(-1), 1e-12)
        t = np.clip(((position - a) * ab).sum(-1) / seg_len2, 0.0, 1.0)
        proj = a + t[:, None] * ab
        dist = np.hypot(*(position - proj).T)
        k = int(np.argmin(dist))
        s_here = float(r.s[lo + k] + t[k] * np.sqrt(seg_len2[k]))
        self.lateral_m = float(dist[k])
        self.heading_rad = float(np.arctan2(ab[k, 1], ab[k, 0]))
        if self.lateral_m <= self.corridor_m:
            self.progress_m = max(self.progress_m, min(s_here, r.length))
        return self.progress_m

    @property
    def in_corridor(self) -> bool:
        """True while the ego is within ``corridor_m`` of the route."""
        return self.lateral_m <= self.corridor_m

    def completion(self, goal_tolerance_m: float = 0.0) -> float:
        """Road completion in [0, 1]: progress / (length - tolerance); 1 at the goal."""
        goal = self.route.length - goal_tolerance_m
        return min(1.0, self.progress_m / goal) if goal > 0 else 1.0
