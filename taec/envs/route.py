"""Routes to a destination and a tracker of progress along them.

A route is the polyline of the centre lines of the lanes from the ego's spawn point to
the destination, sampled every ``step_m`` metres with ``lane.position(s, 0)``. Progress
is the arc length of the nearest point on the polyline, searched only in a window
around the previous progress and never allowed to decrease, so that loops, lane
changes and wrong turns cannot make it jump.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from highway_env.road.road import LaneIndex, RoadNetwork

__all__ = ["Route", "build_route", "RouteTracker"]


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
        n_lanes = len(network.graph[prev][node])
        lanes.append((prev, node, start[2] if start[2] < n_lanes else 0))
        prev = node
    pts: list[np.ndarray] = []
    for i, idx in enumerate(lanes):
        lane = network.get_lane(idx)
        a = start_longitudinal if i == 0 else 0.0
        b = lane.length if i < len(lanes) - 1 or end_longitudinal is None else end_longitudinal
        if b <= a:
            raise ValueError(f"route lane {idx}: end {b} m is not after start {a} m")
        n = max(2, int(np.ceil((b - a) / step_m)) + 1)
        ss = np.linspace(a, b, n)
        seg = np.array([lane.position(s, 0.0) for s in ss])
        pts.append(seg if i == 0 else seg[1:])
    points = np.concatenate(pts)
    d = np.hypot(*np.diff(points, axis=0).T)
    keep = np.concatenate([[True], d > 1e-9])
    points = points[keep]
    s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(points, axis=0).T))])
    return Route(points=points, s=s, lanes=tuple(lanes))


@dataclass
class RouteTracker:
    """Monotone progress along a route.

    ``window_back_m`` / ``window_ahead_m`` bound the search around the last progress, so
    a pass close to a later part of the route (a roundabout) is not mistaken for it.
    """

    route: Route
    window_back_m: float = 5.0
    window_ahead_m: float = 25.0
    progress_m: float = field(default=0.0, init=False)
    lateral_m: float = field(default=0.0, init=False)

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
        self.progress_m = max(self.progress_m, min(s_here, r.length))
        return self.progress_m

    def completion(self, goal_tolerance_m: float = 0.0) -> float:
        """Road completion in [0, 1]: progress / (length - tolerance); 1 at the goal."""
        goal = self.route.length - goal_tolerance_m
        return min(1.0, self.progress_m / goal) if goal > 0 else 1.0
