"""Static scene geometry for recordings, and the display frame both formats use.

highway-env's world is x right, y *down* on its screen, with a positive heading turning
from +x towards +y (clockwise on screen). Rerun and Foxglove draw a right-handed frame
with z up, seen from above with +y up. Logging highway-env coordinates unchanged would
show every scene mirrored against highway-env's own window and our BEV (which is that
window rotated, never mirrored). So both formats log in the **display frame**::

    X = x,   Y = -y,   yaw = -heading        (metres, radians)

and a person sees what highway-env shows: the same left turns, the same lane order.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from taec.envs.bev import lane_samples

__all__ = ["RoadLines", "to_display", "road_lines", "split_runs"]

LANE_SAMPLE_M = 2.0
"""Spacing of lane samples [m]; curves stay smooth at roundabout radii."""


def to_display(xy: np.ndarray, heading: np.ndarray | float | None = None) -> Any:
    """highway-env world ``(..., 2)`` [m] -> display frame (``Y = -y``); headings negated.

    Returns the display ``(..., 2)`` array, or ``(xy, yaw)`` when ``heading`` is given.
    """
    out = np.array(xy, dtype=np.float64, copy=True)
    out[..., 1] *= -1.0
    if heading is None:
        return out
    return out, -np.asarray(heading, dtype=np.float64)


def split_runs(points: np.ndarray, keep: np.ndarray) -> list[np.ndarray]:
    """The contiguous runs of ``points (n, 2)`` where ``keep (n,)`` holds, each >= 2 points."""
    runs: list[np.ndarray] = []
    idx = np.flatnonzero(keep)
    if idx.size == 0:
        return runs
    breaks = np.flatnonzero(np.diff(idx) > 1)
    for part in np.split(idx, breaks + 1):
        if part.size >= 2:
            runs.append(points[part])
    return runs


@dataclass(frozen=True, eq=False)
class RoadLines:
    """Polylines of the road in highway-env world coordinates [m], each ``(n, 2)``.

    Compared and hashed by identity: the recorder reuses one object per road, so the
    writers can cache what they build from it.
    """

    centres: list[np.ndarray]
    """Lane centre lines."""
    edges: list[np.ndarray]
    """Lane edges (both sides of every lane; shared edges appear twice)."""
    route: np.ndarray
    """The route to the destination, ``(n, 2)``."""


def road_lines(
    network: Any, route_points: np.ndarray, margin_m: float = 60.0, ds_m: float = LANE_SAMPLE_M
) -> RoadLines:
    """Every lane's centre line and edges near the route, and the route itself.

    Lanes are clipped to the route's bounding box grown by ``margin_m`` (highway-v0's
    lanes are 10 km long; an episode sees a few hundred metres of them).
    """
    route = np.asarray(route_points, dtype=np.float64)
    lo = route.min(axis=0) - margin_m
    hi = route.max(axis=0) + margin_m
    centres: list[np.ndarray] = []
    edges: list[np.ndarray] = []
    for tos in network.graph.values():
        for lanes in tos.values():
            for lane in lanes:
                centre, unit, width = lane_samples(lane, ds_m)
                inside = np.all((centre >= lo) & (centre <= hi), axis=1)
                centres += split_runs(centre, inside)
                half = (width / 2.0)[:, None]
                edges += split_runs(centre + unit * half, inside)
                edges += split_runs(centre - unit * half, inside)
    return RoadLines(centres=centres, edges=edges, route=route)
