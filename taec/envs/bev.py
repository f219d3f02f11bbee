"""Ego-centric five-channel bird's-eye view (BEV), rasterised in plain numpy.

The observation is a ``uint8`` array of shape ``(5, H, W)`` with ``H = W = size_px``
(paper: 200 x 200 px at 0.25 m/px; default here 64 px at 0.8 m/px, 51.2 m across):

====  ==========================================  ==========================================
 ch   content                                     pixel values
====  ==========================================  ==========================================
 0    drivable road and the route                 0 off-road, ``ROAD`` = 100 on any lane,
                                                  ``ROUTE`` = 255 on the route's lanes
 1    ego history: polyline through the most      0, ``HISTORY`` = 255 on the polyline
      recent K ego centre positions (current one
      included), drawn in the *current* ego frame
 2    other vehicles' footprints at t             0, ``VEHICLE`` = 255 inside the
 3    the same at t-1                             length x width rectangle of a vehicle;
 4    the same at t-2                             t-1 and t-2 are drawn in the *current*
                                                  ego frame, so motion shows as a shift
====  ==========================================  ==========================================

Conventions
-----------
World coordinates are highway-env's: x, y in metres, heading in radians, a positive
heading turning from +x towards +y. highway-env draws +y *down*, so on its screen a car
driving towards +x has +y on its right. The BEV is highway-env's own screen rotated
(not mirrored) so that the ego faces UP::

    highway-env screen (+y down)          BEV image, ego heading up
                                              col 0 ...........  col W-1
     o----------> +x               row 0      .      ahead      .
     |    [ego]=>                             .        ^        .
     |                                        .  -d  [ego]  +d  .
     v +y  (the ego's right)                  .      behind     .
                                   row H-1    ...................

In the ego frame a point has forward offset ``f`` (along the ego heading) and lateral
offset ``d`` (``d > 0`` towards highway-env's +y when the heading is 0, i.e. to the ego's
right on highway-env's screen)::

    world = ego_xy + f * (cos psi, sin psi) + d * (-sin psi, cos psi)

Pixel ``(row i, col j)`` covers ``[i, i + 1) x [j, j + 1)`` in continuous pixel
coordinates; its centre is ``(i + 0.5, j + 0.5)``. The ego sits at continuous pixel
``(ego_row, ego_col) = (ego_ahead_fraction * H, W / 2)``, and::

    row = ego_row - f / m_per_px        (row 0 is furthest ahead)
    col = ego_col + d / m_per_px        (d > 0 appears to the RIGHT: larger column)

The ego itself is not drawn (it is always at the same place, facing up).

Speed
-----
The static road is rasterised once per episode into a world-frame grid
(:class:`RoadRaster`), which has a one-cell zero border so that clipping out-of-range
indices into it reads "off-road" with no masking. Each step then takes one vectorised
nearest-neighbour gather over precomputed pixel offsets (:func:`crop_world_raster`).
Vehicles are culled by their centre, then every kept vehicle tests the pixel centres of a
small square patch around it, all vehicles and all three time frames in one broadcast
(:func:`vehicle_footprints`). On stock highway-v0 (50 vehicles) a render costs about
0.15-0.2 ms at 64 x 64, 0.25 ms at 128 x 128 and 0.45 ms at the paper's 200 x 200 on the
2-core dev machine, against 4-5 ms for highway-env's Kinematics ``observe()``
(``benchmarks/bev.py``). Building the road raster costs ~0.1-0.2 s for highway-v0's 10-km
lanes, ~15 ms with ``bounds`` around the reachable 1.6 km; highway-v0's network is the
same every episode, so a caller may also reuse the raster while the route is unchanged.

Why hand-written rasterisation instead of pygame or OpenCV (``cv2.fillPoly``,
``cv2.warpAffine``): OpenCV is not installed in this project and is not worth a
dependency; pygame needs a display surface, anti-aliasing settings and a round trip
through a ``Surface``; and point-in-rectangle tests on pixel centres are exact,
deterministic and easy to test.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Hashable, Iterable, Sequence
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np

__all__ = [
    "ROAD",
    "ROUTE",
    "HISTORY",
    "VEHICLE",
    "N_CHANNELS",
    "BevSpec",
    "RoadRaster",
    "BevRenderer",
    "LaneIndex",
    "pixel_offsets_m",
    "world_to_ego",
    "world_to_pixel",
    "crop_world_raster",
    "vehicle_footprints",
    "ego_history",
    "vehicles_array",
    "lane_samples",
]

ROAD: int = 100
"""Channel 0 value on any lane's drivable area."""
ROUTE: int = 255
"""Channel 0 value on the route's lanes (overrides ``ROAD``)."""
HISTORY: int = 255
"""Channel 1 value on the ego-history polyline."""
VEHICLE: int = 255
"""Channels 2-4 value inside a vehicle's footprint."""
N_CHANNELS: int = 5

LaneIndex = tuple[Hashable, Hashable, int | None]
"""highway-env lane index ``(from_node, to_node, lane_id)``; ``lane_id = None`` means
every parallel lane of that edge."""


@dataclass(frozen=True)
class BevSpec:
    """Geometry of the BEV image.

    Attributes:
        size_px: image height and width H = W [px].
        m_per_px: ground resolution [m/px].
        ego_ahead_fraction: fraction of the image height *ahead* of the ego, in
            (0, 1]; 0.5 (default) puts the ego at the centre, 0.75 shows three times as
            much road ahead as behind. The ego's continuous pixel row is
            ``ego_ahead_fraction * size_px``.
    """

    size_px: int = 64
    m_per_px: float = 0.8
    ego_ahead_fraction: float = 0.5

    def __post_init__(self) -> None:
        if int(self.size_px) != self.size_px or self.size_px < 2:
            raise ValueError(f"size_px must be an integer >= 2, got {self.size_px!r}")
        if not self.m_per_px > 0:
            raise ValueError(f"m_per_px must be > 0, got {self.m_per_px!r}")
        if not 0.0 < self.ego_ahead_fraction <= 1.0:
            raise ValueError(
                f"ego_ahead_fraction must be in (0, 1], got {self.ego_ahead_fraction!r}"
            )

    @property
    def shape(self) -> tuple[int, int, int]:
        """Observation shape ``(5, H, W)``."""
        return (N_CHANNELS, self.size_px, self.size_px)

    @property
    def ego_pixel(self) -> tuple[float, float]:
        """The ego's continuous pixel coordinates ``(row, col)``."""
        return (self.ego_ahead_fraction * self.size_px, self.size_px / 2.0)

    @property
    def view_m(self) -> float:
        """Side length of the viewed square [m]."""
        return self.size_px * self.m_per_px


# --------------------------------------------------------------------------- geometry


@lru_cache(maxsize=32)
def pixel_offsets_m(spec: BevSpec) -> tuple[np.ndarray, np.ndarray]:
    """Ego-frame offsets of every pixel centre, cached per spec (read-only arrays).

    Returns:
        ``(forward, lateral)``, each ``(H, W)`` float64 [m]: ``forward`` decreases down
        the rows, ``lateral`` increases along the columns.
    """
    n = spec.size_px
    r0, c0 = spec.ego_pixel
    centres = np.arange(n, dtype=np.float64) + 0.5
    fwd = np.repeat(((r0 - centres) * spec.m_per_px)[:, None], n, axis=1)
    lat = np.repeat(((centres - c0) * spec.m_per_px)[None, :], n, axis=0)
    fwd.flags.writeable = False
    lat.flags.writeable = False
    return fwd, lat


def world_to_ego(xy: np.ndarray, ego_xy: Sequence[float], ego_heading: float) -> np.ndarray:
    """World points to the ego frame.

    Args:
        xy: ``(N, 2)`` world positions [m].
        ego_xy: ego position ``(2,)`` [m]; ego_heading: ego yaw [rad].

    Returns:
        ``(N, 2)`` ``(forward, lateral)`` [m]; lateral > 0 towards world +y at heading 0.
    """
    p = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
    dx = p[:, 0] - float(ego_xy[0])
    dy = p[:, 1] - float(ego_xy[1])
    c, s = math.cos(ego_heading), math.sin(ego_heading)
    return np.stack([dx * c + dy * s, -dx * s + dy * c], axis=1)


def world_to_pixel(
    xy: np.ndarray, ego_xy: Sequence[float], ego_heading: float, spec: BevSpec
) -> np.ndarray:
    """World points to continuous BEV pixel coordinates.

    Args:
        xy: ``(N, 2)`` world positions [m]; ego_xy ``(2,)`` [m]; ego_heading [rad].

    Returns:
        ``(N, 2)`` float ``(row, col)``; pixel ``(i, j)`` holds the point iff
        ``floor(row) == i`` and ``floor(col) == j``.
    """
    fl = world_to_ego(xy, ego_xy, ego_heading)
    r0, c0 = spec.ego_pixel
    return np.stack([r0 - fl[:, 0] / spec.m_per_px, c0 + fl[:, 1] / spec.m_per_px], axis=1)


# ------------------------------------------------------------------------------- road


def lane_samples(lane: Any, ds_m: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Sample a highway-env lane's centreline every ``ds_m`` metres (both ends included).

    ``StraightLane`` and ``CircularLane`` are evaluated in closed form, vectorised (their
    ``position`` is affine in the lateral offset); any other lane type (``SineLane``,
    ``PolyLane``, ...) falls back to calling ``lane.position`` / ``lane.width_at`` per
    sample, with the lateral direction taken as ``position(s, 1) - position(s, 0)``.

    Returns:
        ``(centre (n, 2) [m], lateral_unit (n, 2), width (n,) [m])``.
    """
    from highway_env.road.lane import CircularLane, StraightLane

    length = float(lane.length)
    n = max(2, int(math.ceil(length / ds_m)) + 1)
    s = np.linspace(0.0, length, n)
    if type(lane) is StraightLane:
        centre = lane.start[None, :] + s[:, None] * lane.direction[None, :]
        unit = np.broadcast_to(lane.direction_lateral, (n, 2))
        width = np.full(n, float(lane.width))
    elif type(lane) is CircularLane:
        phi = lane.direction * s / lane.radius + lane.start_phase
        radial = np.stack([np.cos(phi), np.sin(phi)], axis=1)
        centre = np.asarray(lane.center, dtype=np.float64)[None, :] + lane.radius * radial
        unit = -lane.direction * radial
        width = np.full(n, float(lane.width))
    else:  # generic lane: one Python call per sample (slower, still once per episode)
        centre = np.array([lane.position(si, 0.0) for si in s], dtype=np.float64)
        unit = np.array([lane.position(si, 1.0) for si in s], dtype=np.float64) - centre
        width = np.array([lane.width_at(si) for si in s], dtype=np.float64)
    return centre, np.asarray(unit, dtype=np.float64), width


@dataclass(frozen=True)
class RoadRaster:
    """The static road, rasterised once per episode in the world frame.

    Attributes:
        cells: ``(nx, ny)`` uint8, indexed ``cells[ix, iy]`` with ``ix`` along world x;
            the outermost ring of cells is always 0 (off-road) so that out-of-range
            look-ups can be clipped onto it.
        origin_xy: world position of the corner of cell ``[0, 0]`` [m]: cell
            ``[ix, iy]`` covers ``[x0 + ix m, x0 + (ix + 1) m) x [y0 + iy m, ...)``.
        m_per_cell: cell size [m]. Use at most half the BEV's ``m_per_px`` so that the
            nearest-neighbour crop does not alias.
    """

    cells: np.ndarray
    origin_xy: tuple[float, float]
    m_per_cell: float

    @classmethod
    def from_network(
        cls,
        network: Any,
        route: Iterable[LaneIndex] = (),
        m_per_cell: float = 0.4,
        bounds: tuple[float, float, float, float] | None = None,
        margin_m: float = 2.0,
        max_cells: int = 64_000_000,
    ) -> RoadRaster:
        """Rasterise a highway-env ``RoadNetwork``: every lane ``ROAD``, route lanes ``ROUTE``.

        Each lane is sampled every ``0.7 m_per_cell`` along its length and across its
        width (vectorised, see :func:`lane_samples`) and every cell hit is filled: a
        cell lying wholly on a lane is always filled, and road edges are accurate to
        one cell. Lanes are filled in graph order, then the route lanes on top.

        Args:
            network: ``highway_env.road.road.RoadNetwork``; its ``graph[from][to]`` is a
                list of lanes with ``.length``, ``.position(s, lateral)``, ``.width_at(s)``.
            route: lane indices ``(from, to, lane_id)`` to mark with ``ROUTE``;
                ``lane_id = None`` marks every lane of the edge.
            m_per_cell: raster resolution [m].
            bounds: optional world box ``(xmin, ymin, xmax, ymax)`` [m] to rasterise
                (e.g. around the stretch an episode can reach on highway-v0, whose lanes
                are 10 km long); default: the bounding box of all lanes plus ``margin_m``.
            max_cells: refuse rasters larger than this (memory guard).
        """
        lanes: dict[tuple[Hashable, Hashable, int], Any] = {}
        for frm, tos in network.graph.items():
            for to, lane_list in tos.items():
                for i, lane in enumerate(lane_list):
                    lanes[(frm, to, i)] = lane
        route_keys: set[tuple[Hashable, Hashable, int]] = set()
        for frm, to, lane_id in route:
            ids = range(len(network.graph[frm][to])) if lane_id is None else [int(lane_id)]
            route_keys.update((frm, to, i) for i in ids)
        missing = route_keys - lanes.keys()
        if missing:
            raise KeyError(f"route lanes not in the network: {sorted(map(str, missing))}")
        road_lanes = [lane for k, lane in lanes.items() if k not in route_keys]
        route_lanes = [lanes[k] for k in sorted(route_keys, key=str)]
        return cls.from_lanes(road_lanes, route_lanes, m_per_cell, bounds, margin_m, max_cells)

    @classmethod
    def from_lanes(
        cls,
        lanes: Sequence[Any],
        route_lanes: Sequence[Any] = (),
        m_per_cell: float = 0.4,
        bounds: tuple[float, float, float, float] | None = None,
        margin_m: float = 2.0,
        max_cells: int = 64_000_000,
    ) -> RoadRaster:
        """Rasterise plain lane objects: ``lanes`` as ``ROAD``, ``route_lanes`` as ``ROUTE``.

        Same arguments as :meth:`from_network`, with lanes given directly.
        """
        if not m_per_cell > 0:
            raise ValueError(f"m_per_cell must be > 0, got {m_per_cell!r}")
        # Sample spacing below m / sqrt(2): every cell lying wholly on a lane gets a sample.
        step = 0.7 * m_per_cell
        groups = [(ROAD, list(lanes)), (ROUTE, list(route_lanes))]
        samples = [(value, lane_samples(lane, step)) for value, group in groups for lane in group]
        if bounds is None:
            if not samples:
                raise ValueError("no lanes to rasterise and no bounds given")
            lo = np.full(2, np.inf)
            hi = np.full(2, -np.inf)
            for _, (centre, _, width) in samples:
                half = float(width.max()) / 2.0
                lo = np.minimum(lo, centre.min(axis=0) - half)
                hi = np.maximum(hi, centre.max(axis=0) + half)
            lo -= margin_m
            hi += margin_m
        else:
            lo = np.array(bounds[:2], dtype=np.float64)
            hi = np.array(bounds[2:], dtype=np.float64)
            if not np.all(hi > lo):
                raise ValueError(f"empty bounds {bounds!r}")
        n_inner = np.ceil((hi - lo) / m_per_cell).astype(np.int64)
        nx, ny = int(n_inner[0]) + 2, int(n_inner[1]) + 2  # + the zero border ring
        if nx * ny > max_cells:
            raise ValueError(
                f"road raster of {nx} x {ny} cells exceeds max_cells={max_cells}; "
                "pass bounds or a coarser m_per_cell"
            )
        x0, y0 = float(lo[0]) - m_per_cell, float(lo[1]) - m_per_cell
        cells = np.zeros((nx, ny), dtype=np.uint8)
        inv = 1.0 / m_per_cell
        for value, (centre, unit, width) in samples:
            cx = (centre[:, 0] - x0) * inv  # centreline in cell units
            cy = (centre[:, 1] - y0) * inv
            reach = 0.5 * width * inv + 1.0
            near = (cx > -reach) & (cx < nx + reach) & (cy > -reach) & (cy < ny + reach)
            if not near.any():
                continue
            cx, cy, w = cx[near, None], cy[near, None], width[near, None] * inv
            ux, uy = unit[near, :1], unit[near, 1:]
            # Lateral samples as fractions of the width, so that varying widths work.
            n_lat = int(math.ceil(float(w.max()) / (step * inv))) + 1
            off = w * np.linspace(-0.5, 0.5, n_lat)[None, :]  # (n, n_lat) [cells]
            gx = cx + off * ux
            gy = cy + off * uy
            ok = (gx >= 1.0) & (gx < nx - 1) & (gy >= 1.0) & (gy < ny - 1)
            # Truncation is floor here: every kept index is >= 1.
            flat = gx[ok].astype(np.intp)
            flat *= ny
            flat += gy[ok].astype(np.intp)
            cells.reshape(-1)[flat] = value
        return cls(cells=cells, origin_xy=(x0, y0), m_per_cell=float(m_per_cell))

    def value_at(self, xy: np.ndarray) -> np.ndarray:
        """Raster values at world points ``(N, 2)`` [m] -> ``(N,)`` uint8 (0 outside)."""
        p = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        ix = np.floor((p[:, 0] - self.origin_xy[0]) / self.m_per_cell).astype(np.int64)
        iy = np.floor((p[:, 1] - self.origin_xy[1]) / self.m_per_cell).astype(np.int64)
        nx, ny = self.cells.shape
        ok = (ix >= 0) & (ix < nx) & (iy >= 0) & (iy < ny)
        out = np.zeros(p.shape[0], dtype=np.uint8)
        out[ok] = self.cells[ix[ok], iy[ok]]
        return out


@lru_cache(maxsize=32)
def _cell_offsets(spec: BevSpec, m_per_cell: float) -> tuple[np.ndarray, np.ndarray]:
    """Pixel-centre ego offsets in raster cells, flattened: ``(H*W,)`` twice."""
    fwd, lat = pixel_offsets_m(spec)
    f = (fwd / m_per_cell).ravel()
    d = (lat / m_per_cell).ravel()
    f.flags.writeable = False
    d.flags.writeable = False
    return f, d


def crop_world_raster(
    raster: RoadRaster,
    ego_xy: Sequence[float],
    ego_heading: float,
    spec: BevSpec,
    out: np.ndarray | None = None,
) -> np.ndarray:
    """Ego-rotated nearest-neighbour crop of a world raster.

    Args:
        raster: the episode's :class:`RoadRaster`.
        ego_xy: ego position ``(2,)`` [m]; ego_heading: ego yaw [rad].
        spec: the BEV geometry.
        out: optional ``(H, W)`` uint8 array to write into.

    Returns:
        ``(H, W)`` uint8: the raster value under every pixel centre (0 off the raster).
    """
    f, d = _cell_offsets(spec, raster.m_per_cell)
    c, s = math.cos(ego_heading), math.sin(ego_heading)
    inv = 1.0 / raster.m_per_cell
    nx, ny = raster.cells.shape
    # Float cell index of each pixel centre. Truncation toward zero (astype) equals floor
    # for every index >= 0; the (-1, 0) band it maps to 0 is the zero border, and the
    # clip sends everything further out onto the border too, so no mask is needed.
    gx = f * c
    gx -= d * s
    gx += (float(ego_xy[0]) - raster.origin_xy[0]) * inv
    gy = f * s
    gy += d * c
    gy += (float(ego_xy[1]) - raster.origin_xy[1]) * inv
    ix = gx.astype(np.intp)
    iy = gy.astype(np.intp)
    np.clip(ix, 0, nx - 1, out=ix)
    np.clip(iy, 0, ny - 1, out=iy)
    ix *= ny
    ix += iy
    flat = np.take(raster.cells.ravel(), ix)
    if out is None:
        return flat.reshape(spec.size_px, spec.size_px)
    out[...] = flat.reshape(spec.size_px, spec.size_px)
    return out


# --------------------------------------------------------------------------- vehicles


def _footprint_flat_indices(
    vehicles: np.ndarray,
    frame: np.ndarray,
    ego_xy: Sequence[float],
    ego_heading: float,
    spec: BevSpec,
) -> np.ndarray:
    """Flat indices into ``(F, H, W)`` of pixels whose centre lies in a footprint.

    Args:
        vehicles: ``(N, >=5)`` world ``x, y`` [m], ``heading`` [rad], ``length``,
            ``width`` [m]; frame: ``(N,)`` int frame index of each row.
    """
    n_px = spec.size_px
    if vehicles.shape[0] == 0:
        return np.empty(0, dtype=np.intp)
    m = spec.m_per_px
    r0, c0 = spec.ego_pixel
    ce, se = math.cos(ego_heading), math.sin(ego_heading)
    dx = vehicles[:, 0] - float(ego_xy[0])
    dy = vehicles[:, 1] - float(ego_xy[1])
    row = r0 - (dx * ce + dy * se) / m  # continuous pixel row of the centre
    col = c0 + (-dx * se + dy * ce) / m
    hl = 0.5 * vehicles[:, 3] / m  # half length / width [px]
    hw = 0.5 * vehicles[:, 4] / m
    rad = np.hypot(hl, hw)
    # Cheap cull on the centre: skip anything whose circumscribed circle misses the view.
    keep = (row > -rad) & (row < n_px + rad) & (col > -rad) & (col < n_px + rad)
    if not keep.any():
        return np.empty(0, dtype=np.intp)
    row, col, hl, hw = row[keep], col[keep], hl[keep], hw[keep]
    rel = vehicles[keep, 2] - ego_heading
    cr, sr = np.cos(rel), np.sin(rel)
    fr = frame[keep]
    # Square patch of P x P pixels around every kept vehicle (P from the largest one).
    p = 2 * int(math.ceil(float(rad[keep].max()))) + 3
    ar = np.arange(p)
    i = (np.floor(row).astype(np.intp) - p // 2)[:, None] + ar[None, :]  # (K, P)
    j = (np.floor(col).astype(np.intp) - p // 2)[:, None] + ar[None, :]
    dr = (i + 0.5 - row[:, None])[:, :, None]  # (K, P, 1) [px]
    dc = (j + 0.5 - col[:, None])[:, None, :]  # (K, 1, P)
    # Vehicle axes in (row, col): forward (-cos rel, sin rel), lateral (sin rel, cos rel).
    u = dc * sr[:, None, None] - dr * cr[:, None, None]
    v = dr * sr[:, None, None] + dc * cr[:, None, None]
    inside = (np.abs(u) <= hl[:, None, None]) & (np.abs(v) <= hw[:, None, None])
    inside &= ((i >= 0) & (i < n_px))[:, :, None] & ((j >= 0) & (j < n_px))[:, None, :]
    flat = (fr * (n_px * n_px))[:, None, None] + i[:, :, None] * n_px + j[:, None, :]
    return flat[inside]


def _flat_view(a: np.ndarray) -> np.ndarray:
    """A 1-D *view* of a C-contiguous array (writes through), else ValueError."""
    if not a.flags.c_contiguous:
        raise ValueError("out must be a C-contiguous uint8 array")
    return a.reshape(-1)


def _as_vehicles(vehicles: np.ndarray | None) -> np.ndarray:
    if vehicles is None:
        return np.zeros((0, 5), dtype=np.float64)
    a = np.asarray(vehicles, dtype=np.float64)
    if a.ndim != 2 or a.shape[1] < 5:
        if a.size == 0:
            return np.zeros((0, 5), dtype=np.float64)
        raise ValueError(f"vehicles must be (N, >=5) [x, y, heading, length, width], got {a.shape}")
    return a[:, :5]


def vehicle_footprints(
    vehicles: np.ndarray,
    ego_xy: Sequence[float],
    ego_heading: float,
    spec: BevSpec,
    out: np.ndarray | None = None,
    value: int = VEHICLE,
) -> np.ndarray:
    """Draw oriented vehicle rectangles into an ego-frame image.

    A pixel is lit iff its centre lies inside a vehicle's ``length x width`` rectangle.

    Args:
        vehicles: ``(N, >=5)`` world ``x, y`` [m], ``heading`` [rad], ``length``,
            ``width`` [m] (extra columns ignored).
        ego_xy: ego position ``(2,)`` [m]; ego_heading: ego yaw [rad].
        spec: the BEV geometry.
        out: optional ``(H, W)`` uint8 image to draw into (not cleared).
        value: pixel value to write.

    Returns:
        ``(H, W)`` uint8 (``out`` if given).
    """
    veh = _as_vehicles(vehicles)
    if out is None:
        out = np.zeros((spec.size_px, spec.size_px), dtype=np.uint8)
    idx = _footprint_flat_indices(veh, np.zeros(veh.shape[0], np.intp), ego_xy, ego_heading, spec)
    _flat_view(out)[idx] = value
    return out


# ------------------------------------------------------------------------ ego history


def ego_history(
    points_xy: np.ndarray,
    ego_xy: Sequence[float],
    ego_heading: float,
    spec: BevSpec,
    out: np.ndarray | None = None,
    value: int = HISTORY,
) -> np.ndarray:
    """Draw a polyline through past ego positions, in the current ego frame.

    Each segment is sampled every half pixel and every pixel hit is lit; a single point
    lights one pixel.

    Args:
        points_xy: ``(K, 2)`` world positions [m], oldest first.
        ego_xy: current ego position ``(2,)`` [m]; ego_heading: current yaw [rad].
        spec: the BEV geometry.
        out: optional ``(H, W)`` uint8 image to draw into (not cleared).

    Returns:
        ``(H, W)`` uint8 (``out`` if given).
    """
    n = spec.size_px
    if out is None:
        out = np.zeros((n, n), dtype=np.uint8)
    pts = np.asarray(points_xy, dtype=np.float64).reshape(-1, 2)
    if pts.shape[0] == 0:
        return out
    px = world_to_pixel(pts, ego_xy, ego_heading, spec)  # (K, 2) (row, col)
    if px.shape[0] == 1:
        samples = px
    else:
        a, b = px[:-1], px[1:]
        seg = float(np.abs(b - a).max())
        # Cap the samples per segment: a teleport longer than the view gets drawn sparsely.
        k = min(int(math.ceil(2.0 * seg)) + 1, 4 * n)
        t = np.linspace(0.0, 1.0, k)
        samples = (a[:, None, :] + t[None, :, None] * (b - a)[:, None, :]).reshape(-1, 2)
    ij = np.floor(samples).astype(np.intp)
    ok = (ij[:, 0] >= 0) & (ij[:, 0] < n) & (ij[:, 1] >= 0) & (ij[:, 1] < n)
    _flat_view(out)[ij[ok, 0] * n + ij[ok, 1]] = value
    return out


# --------------------------------------------------------------------------- renderer


def vehicles_array(vehicles: Iterable[Any], exclude: Any = None) -> np.ndarray:
    """Stack highway-env vehicles into the ``(N, 5)`` array the BEV expects.

    Args:
        vehicles: objects with ``.position (2,)``, ``.heading``, ``.LENGTH``, ``.WIDTH``
            (e.g. ``env.unwrapped.road.vehicles``).
        exclude: a vehicle to leave out (normally the ego), compared by identity.

    Returns:
        ``(N, 5)`` float64 ``x, y`` [m], ``heading`` [rad], ``length``, ``width`` [m].
    """
    rows = [
        (v.position[0], v.position[1], v.heading, v.LENGTH, v.WIDTH)
        for v in vehicles
        if v is not exclude
    ]
    if not rows:
        return np.zeros((0, 5), dtype=np.float64)
    return np.array(rows, dtype=np.float64)


class BevRenderer:
    """Stateful BEV: keeps the ego history and the t-1, t-2 vehicle snapshots.

    Call :meth:`reset` at every episode start (with the episode's road raster), then
    :meth:`render` once per observation. :meth:`push` records a state without drawing
    (e.g. at every simulation step inside a multi-step skill) and :meth:`draw` renders
    the latest pushed state; ``render = push + draw``. Until three states have been
    pushed, the missing t-1 / t-2 frames repeat the oldest snapshot available.

    Args:
        spec: the BEV geometry.
        road: the episode's :class:`RoadRaster` (``None``: channel 0 stays empty).
        history: K, how many ego positions (current one included) channel 1 shows.
    """

    def __init__(self, spec: BevSpec, road: RoadRaster | None = None, history: int = 10) -> None:
        if history < 1:
            raise ValueError(f"history must be >= 1, got {history}")
        self.spec = spec
        self.road = road
        self.history = int(history)
        self._ego: deque[tuple[float, float]] = deque(maxlen=self.history)
        self._heading = 0.0
        self._snapshots: deque[np.ndarray] = deque(maxlen=3)

    def reset(self, road: RoadRaster | None = None) -> None:
        """Forget the ego history and vehicle snapshots; optionally swap the road raster."""
        if road is not None:
            self.road = road
        self._ego.clear()
        self._snapshots.clear()

    def push(self, ego_xy: Sequence[float], ego_heading: float, others: np.ndarray) -> None:
        """Record one state: ego position ``(2,)`` [m], yaw [rad], others ``(N, >=5)``.

        ``others`` rows are world ``x, y`` [m], ``heading`` [rad], ``length``, ``width``
        [m], excluding the ego; it is copied.
        """
        self._ego.append((float(ego_xy[0]), float(ego_xy[1])))
        self._heading = float(ego_heading)
        self._snapshots.append(np.array(_as_vehicles(others), dtype=np.float64))

    def draw(self, out: np.ndarray | None = None) -> np.ndarray:
        """Render the latest pushed state.

        Returns:
            ``(5, H, W)`` uint8 (``out``, cleared and filled, if given).
        """
        if not self._ego:
            raise RuntimeError("push() a state before draw()")
        spec = self.spec
        if out is None:
            out = np.zeros(spec.shape, dtype=np.uint8)
        else:
            out[...] = 0
        ego = self._ego[-1]
        psi = self._heading
        if self.road is not None:
            crop_world_raster(self.road, ego, psi, spec, out=out[0])
        ego_history(np.asarray(self._ego), ego, psi, spec, out=out[1])
        snaps = list(self._snapshots)
        while len(snaps) < 3:
            snaps.insert(0, snaps[0])
        frames = [snaps[-1], snaps[-2], snaps[-3]]  # channels 2, 3, 4 = t, t-1, t-2
        veh = np.concatenate(frames, axis=0)
        fr = np.repeat(np.arange(3, dtype=np.intp), [f.shape[0] for f in frames])
        idx = _footprint_flat_indices(veh, fr, ego, psi, spec)
        _flat_view(out[2:])[idx] = VEHICLE
        return out

    def render(
        self,
        ego_xy: Sequence[float],
        ego_heading: float,
        others: np.ndarray,
        out: np.ndarray | None = None,
    ) -> np.ndarray:
        """Push one state and draw it: ``(5, H, W)`` uint8 (see :meth:`push`, :meth:`draw`)."""
        self.push(ego_xy, ego_heading, others)
        return self.draw(out=out)
