"""Compiled kernels of the traffic core (:mod:`taec.envs.core_road`): IDM/MOBIL decisions,
the kinematic bicycle, closest-lane search and the collision pre-check, on arrays.

Every kernel replays highway-env 1.12.1's own arithmetic in its own order, so that each
position, heading and speed is the stock value bit for bit. Two rules make that so:

* **Only IEEE-exact operations here.** +, -, *, /, sqrt, abs, comparisons, ``%`` and
  cos/sin give the same bits under numba as NumPy's scalar calls on this machine
  (checked on 200k inputs each: ``tests/test_core_road.py``).
  ``np.power``, ``np.tan``, ``np.arctan`` and ``np.arcsin`` do not: NumPy sends float64
  inputs to SVML (AVX-512) and numba to libm, and they differ in the last bit on 0.1-8 %
  of inputs. Those four are computed by NumPy itself, vectorised over every vehicle,
  outside the kernels (a vectorised NumPy call gives the same bits as the scalar call
  highway-env makes).
  ``np.power(r, 2)`` is the exception: NumPy squares for a scalar exponent of 2, so it is
  ``r * r`` here.
* **Python's min/max.** ``max(a, b)`` returns ``a`` unless ``b > a``; :func:`_pymax` and
  :func:`_pymin` keep that tie rule (it decides the sign of a zero).

IDM's powers sit inside MOBIL's branches, so :func:`act_kernel` cannot call NumPy
mid-loop. It *records* every power it needs (base, exponent) and *replays* results
given to it: a first run records with libm's approximation, NumPy computes the exact
powers of that record, and a second run consumes them in order. A power whose input is
not the recorded one (a branch that the approximation flipped) is recorded anew and
flagged, and the caller runs again; in practice two runs suffice.

Shapes: ``n`` vehicles (the road's ``vehicles`` list, in order), ``m`` lanes (the
network's lanes in ``RoadNetwork.graph`` iteration order, as highway-env searches them).
"""

from __future__ import annotations

import math

import numba
import numpy as np

__all__ = [
    "LANE_FIELDS",
    "NPC_CONSTANTS",
    "local_coordinates",
    "after_end_mask",
    "act_kernel",
    "step_kernel",
    "collision_candidates",
    "separated",
]

LANE_FIELDS = (
    "sx sy ux uy lx ly length width heading vlen forbidden speed_limit road left right"
).split()
"""Columns of the ``(m, 15)`` lane table: start, direction, lateral direction, length,
width [m], heading [rad], VEHICLE_LENGTH [m], forbidden (0/1), speed limit [m/s] (NaN:
none), road id, and the lane ids of the side lanes ``_id - 1`` and ``_id + 1`` (-1: none)."""

(
    _SX,
    _SY,
    _UX,
    _UY,
    _LX,
    _LY,
    _LEN,
    _WID,
    _HEAD,
    _VLEN,
    _FORB,
    _VLIM,
    _ROAD,
    _LEFT,
    _RIGHT,
) = range(len(LANE_FIELDS))

NPC_CONSTANTS = (
    "COMFORT_ACC_MAX COMFORT_ACC_MIN DISTANCE_WANTED TIME_WANTED POLITENESS "
    "LANE_CHANGE_MIN_ACC_GAIN LANE_CHANGE_MAX_BRAKING_IMPOSED LANE_CHANGE_DELAY ACC_MAX "
    "LENGTH"
).split()
"""The IDM/MOBIL class constants :func:`act_kernel` takes, in this order (``(10,)``)."""

_A_MAX, _A_MIN, _D0, _TAU, _POLITE, _GAIN, _BRAKE, _DELAY, _ACC_MAX, _LENGTH = range(
    len(NPC_CONSTANTS)
)


@numba.njit(cache=True)
def _pymax(a: float, b: float) -> float:
    """Python's ``max(a, b)``: ``a`` unless ``b > a``."""
    return b if b > a else a


@numba.njit(cache=True)
def _pymin(a: float, b: float) -> float:
    """Python's ``min(a, b)``: ``a`` unless ``b < a``."""
    return b if b < a else a


@numba.njit(cache=True)
def _clip(x: float, lo: float, hi: float) -> float:
    """``min(max(x, lo), hi)`` with Python's tie rules."""
    return _pymin(_pymax(x, lo), hi)


@numba.njit(cache=True)
def _not_zero(x: float) -> float:
    """``highway_env.utils.not_zero`` (eps 1e-2)."""
    if abs(x) > 1e-2:
        return x
    if x >= 0:
        return 1e-2
    return -1e-2


@numba.njit(cache=True)
def local_coordinates(
    lanes: np.ndarray, x: np.ndarray, y: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Every vehicle's ``StraightLane.local_coordinates`` on every lane.

    ``lanes (m, 15)``, ``x, y (n,)`` [m]. Returns ``(s (m, n), lat (m, n))`` [m]: the
    stock ``np.dot(position - start, direction)``, which is ``dx*ux + dy*uy``.
    """
    m, n = lanes.shape[0], x.shape[0]
    s = np.empty((m, n))
    lat = np.empty((m, n))
    for k in range(m):
        sx, sy = lanes[k, _SX], lanes[k, _SY]
        ux, uy, lx, ly = lanes[k, _UX], lanes[k, _UY], lanes[k, _LX], lanes[k, _LY]
        for i in range(n):
            dx = x[i] - sx
            dy = y[i] - sy
            s[k, i] = dx * ux + dy * uy
            lat[k, i] = dx * lx + dy * ly
    return s, lat


@numba.njit(cache=True)
def after_end_mask(
    lanes: np.ndarray, s: np.ndarray, target: np.ndarray, active: np.ndarray
) -> np.ndarray:
    """Which active vehicles have passed their target lane's end (``lane.after_end``):
    ``follow_road`` must pick their next lane. Returns ``(n,)`` bool."""
    n = target.shape[0]
    out = np.zeros(n, dtype=np.bool_)
    for i in range(n):
        if active[i]:
            t = target[i]
            out[i] = s[t, i] > lanes[t, _LEN] - lanes[t, _VLEN] / 2
    return out


# ---------------------------------------------------------------- power replay


@numba.njit(cache=True)
def _power(b: float, e: float, rec: np.ndarray, st: np.ndarray) -> float:
    """``np.power(b, e)`` from the replay record ``rec (K, 3)`` (base, exponent, result).

    ``st`` = [cursor, valid records, flag]: flag 1 means an input was not the recorded
    one (recorded now, result approximate: run again), 2 that the record is full.
    """
    c = st[0]
    st[0] = c + 1
    if c < st[1]:
        rb, re = rec[c, 0], rec[c, 1]
        same_b = rb == b and math.copysign(1.0, rb) == math.copysign(1.0, b)
        if (same_b or (rb != rb and b != b)) and re == e:
            return rec[c, 2]
    st[2] = max(st[2], 1)
    st[1] = c + 1
    if c < rec.shape[0]:
        rec[c, 0] = b
        rec[c, 1] = e
    else:
        st[2] = 2
    return b**e


# ---------------------------------------------------------------- IDM / MOBIL


@numba.njit(cache=True)
def _neighbours(q: int, lane: int, lanes: np.ndarray, s: np.ndarray, lat: np.ndarray) -> tuple:
    """``Road.neighbour_vehicles(vehicle q, lane)``: ``(front, rear)`` rows, -1 for none.

    Stock rule: every other vehicle within the lane's width / 2 + 1 m and its
    [-VEHICLE_LENGTH, length + VEHICLE_LENGTH) span; front is the last nearest at or
    ahead (ties: last), rear the first nearest behind.
    """
    sq = s[lane, q]
    half = lanes[lane, _WID] / 2 + 1
    vlen, length = lanes[lane, _VLEN], lanes[lane, _LEN]
    front = -1
    rear = -1
    s_front = 0.0
    s_rear = 0.0
    for v in range(s.shape[1]):
        if v == q:
            continue
        sv = s[lane, v]
        if not (abs(lat[lane, v]) <= half and -vlen <= sv and sv < length + vlen):
            continue
        if sq <= sv and (front < 0 or sv <= s_front):
            s_front = sv
            front = v
        if sv < sq and (rear < 0 or sv > s_rear):
            s_rear = sv
            rear = v
    return front, rear


@numba.njit(cache=True)
def _desired_gap(
    x_: int, y_: int, speed: np.ndarray, ch: np.ndarray, sh: np.ndarray, const: np.ndarray
) -> float:
    """``IDMVehicle.desired_gap(X, Y)`` (projected) [m]."""
    ab = -const[_A_MAX] * const[_A_MIN]
    dvx = speed[x_] * ch[x_] - speed[y_] * ch[y_]
    dvy = speed[x_] * sh[x_] - speed[y_] * sh[y_]
    dv = dvx * ch[x_] + dvy * sh[x_]
    return const[_D0] + speed[x_] * const[_TAU] + speed[x_] * dv / (2 * np.sqrt(ab))


@numba.njit(cache=True)
def _acceleration(
    c: int,
    x_: int,
    y_: int,
    lanes: np.ndarray,
    s: np.ndarray,
    lane: np.ndarray,
    speed: np.ndarray,
    target_speed: np.ndarray,
    delta: np.ndarray,
    ch: np.ndarray,
    sh: np.ndarray,
    const: np.ndarray,
    rec: np.ndarray,
    st: np.ndarray,
) -> float:
    """``c.acceleration(ego_vehicle=X, front_vehicle=Y)``: stock IDM [m/s^2] (0 for no X)."""
    if x_ < 0:
        return 0.0
    v0 = target_speed[x_]
    limit = lanes[lane[x_], _VLIM]
    if limit == limit:  # not NaN: the lane has a speed limit
        v0 = _clip(v0, 0.0, limit)
    base = _pymax(speed[x_], 0.0) / abs(_not_zero(v0))
    acc = const[_A_MAX] * (1 - _power(base, delta[c], rec, st))
    if y_ >= 0:
        d = s[lane[x_], y_] - s[lane[x_], x_]
        gap = _desired_gap(x_, y_, speed, ch, sh, const)
        r = gap / _not_zero(d)
        acc -= const[_A_MAX] * (r * r)  # NumPy's power(r, 2) is r * r exactly
    return acc


@numba.njit(cache=True)
def act_kernel(
    lanes: np.ndarray,
    s: np.ndarray,
    lat: np.ndarray,
    lane: np.ndarray,
    target_in: np.ndarray,
    followed: np.ndarray,
    speed: np.ndarray,
    heading: np.ndarray,
    target_speed: np.ndarray,
    timer_in: np.ndarray,
    delta: np.ndarray,
    npc: np.ndarray,
    controlled: np.ndarray,
    crashed: np.ndarray,
    lane_change: np.ndarray,
    const: np.ndarray,
    rec: np.ndarray,
    st: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``IDMVehicle.act`` of every NPC (``npc``), in the road's order, minus steering.

    Inputs as gathered by :mod:`taec.envs.core_road` (``(n,)`` each; ``s, lat (m, n)``
    from :func:`local_coordinates`; ``followed`` the target lanes after ``follow_road``).
    Pure: the inputs are not modified. Returns ``(target lane (n,), acceleration
    [m/s^2] (n,), timer [s] (n,))``; a crashed NPC keeps its target and timer (its
    acceleration entry is unused).
    """
    n = lane.shape[0]
    target = target_in.copy()
    timer = timer_in.copy()
    acc_out = np.zeros(n)
    ch = np.cos(heading)
    sh = np.sin(heading)
    for c in range(n):
        if not npc[c] or crashed[c]:
            continue
        target[c] = followed[c]
        if lane_change[c]:
            _change_lane_policy(
                c, lanes, s, lat, lane, target, speed, target_speed, timer, delta,
                controlled, ch, sh, const, rec, st,
            )  # fmt: skip
        front, _rear = _neighbours(c, lane[c], lanes, s, lat)
        acc = _acceleration(
            c, c, front, lanes, s, lane, speed, target_speed, delta, ch, sh, const, rec, st
        )
        if lane[c] != target[c]:
            front2, _r = _neighbours(c, target[c], lanes, s, lat)
            acc2 = _acceleration(
                c, c, front2, lanes, s, lane, speed, target_speed, delta, ch, sh, const, rec, st
            )
            acc = _pymin(acc, acc2)
        acc_out[c] = _clip(acc, -const[_ACC_MAX], const[_ACC_MAX])
    return target, acc_out, timer


@numba.njit(cache=True)
def _change_lane_policy(
    c: int,
    lanes: np.ndarray,
    s: np.ndarray,
    lat: np.ndarray,
    lane: np.ndarray,
    target: np.ndarray,
    speed: np.ndarray,
    target_speed: np.ndarray,
    timer: np.ndarray,
    delta: np.ndarray,
    controlled: np.ndarray,
    ch: np.ndarray,
    sh: np.ndarray,
    const: np.ndarray,
    rec: np.ndarray,
    st: np.ndarray,
) -> None:
    """``IDMVehicle.change_lane_policy`` of NPC ``c`` (writes ``target``, ``timer``)."""
    here = lane[c]
    if here != target[c]:
        if lanes[here, _ROAD] == lanes[target[c], _ROAD]:
            for v in range(lane.shape[0]):
                if v != c and lane[v] != target[c] and controlled[v] and target[v] == target[c]:
                    d = s[here, v] - s[here, c]
                    d_star = _desired_gap(c, v, speed, ch, sh, const)
                    if 0 < d and d < d_star:
                        target[c] = here
                        break
        return
    if not (const[_DELAY] < timer[c]):
        return
    timer[c] = 0.0
    for side in (_LEFT, _RIGHT):
        cand = int(lanes[here, side])
        if cand < 0:
            continue
        if lanes[cand, _FORB] != 0:
            continue
        sc, lc = s[cand, c], lat[cand, c]
        if not (
            abs(lc) <= 2 * lanes[cand, _WID]
            and 0 <= sc
            and sc < lanes[cand, _LEN] + lanes[cand, _VLEN]
        ):
            continue
        if abs(speed[c]) < 1:
            continue
        if _mobil(c, cand, lanes, s, lat, lane, speed, target_speed, delta, ch, sh, const, rec, st):
            target[c] = cand


@numba.njit(cache=True)
def _mobil(
    c: int,
    cand: int,
    lanes: np.ndarray,
    s: np.ndarray,
    lat: np.ndarray,
    lane: np.ndarray,
    speed: np.ndarray,
    target_speed: np.ndarray,
    delta: np.ndarray,
    ch: np.ndarray,
    sh: np.ndarray,
    const: np.ndarray,
    rec: np.ndarray,
    st: np.ndarray,
) -> bool:
    """``IDMVehicle.mobil(cand)`` for an NPC without a route: is the change worth it?"""
    new_pre, new_fol = _neighbours(c, cand, lanes, s, lat)
    args = (lanes, s, lane, speed, target_speed, delta, ch, sh, const, rec, st)
    new_fol_a = _acceleration(c, new_fol, new_pre, *args)
    new_fol_pred_a = _acceleration(c, new_fol, c, *args)
    if new_fol_pred_a < -const[_BRAKE]:
        return False
    old_pre, old_fol = _neighbours(c, lane[c], lanes, s, lat)
    self_pred_a = _acceleration(c, c, new_pre, *args)
    self_a = _acceleration(c, c, old_pre, *args)
    old_fol_a = _acceleration(c, old_fol, c, *args)
    old_fol_pred_a = _acceleration(c, old_fol, old_pre, *args)
    jerk = (
        self_pred_a
        - self_a
        + const[_POLITE] * (new_fol_pred_a - new_fol_a + old_fol_pred_a - old_fol_a)
    )
    return not (jerk < const[_GAIN])


# ---------------------------------------------------------------- the bicycle


@numba.njit(cache=True)
def step_kernel(
    lanes: np.ndarray,
    x: np.ndarray,
    y: np.ndarray,
    heading: np.ndarray,
    speed: np.ndarray,
    acc: np.ndarray,
    beta: np.ndarray,
    impact_x: np.ndarray,
    impact_y: np.ndarray,
    has_impact: np.ndarray,
    crashed: np.ndarray,
    no_reverse: np.ndarray,
    half_length: np.ndarray,
    dt: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``Vehicle.step(dt)`` for each row: the stock kinematic bicycle, impact, lane update.

    ``acc`` [m/s^2] is the clipped command (``clip_actions`` done), ``beta`` [rad]
    ``arctan(tan(steering) / 2)`` (NumPy's), ``half_length`` ``LENGTH / 2`` [m],
    ``no_reverse`` RuleVehicle's speed floor at 0. Returns new ``(x, y, heading, speed,
    crashed, lane)``; the lane is ``RoadNetwork.get_closest_lane_index`` (first minimum
    of ``distance_with_heading``).
    """
    n = x.shape[0]
    xo, yo, ho, vo = x.copy(), y.copy(), heading.copy(), speed.copy()
    co = crashed.copy()
    lane = np.empty(n, dtype=np.int64)
    for i in range(n):
        v = speed[i]
        xo[i] = x[i] + v * np.cos(heading[i] + beta[i]) * dt
        yo[i] = y[i] + v * np.sin(heading[i] + beta[i]) * dt
        if has_impact[i]:
            xo[i] = xo[i] + impact_x[i]
            yo[i] = yo[i] + impact_y[i]
            co[i] = True
        ho[i] = heading[i] + v * np.sin(beta[i]) / half_length[i] * dt
        vo[i] = v + acc[i] * dt
        if no_reverse[i] and vo[i] < 0.0:
            vo[i] = 0.0
        lane[i] = _closest_lane(lanes, xo[i], yo[i], ho[i])
    return xo, yo, ho, vo, co, lane


@numba.njit(cache=True)
def _closest_lane(lanes: np.ndarray, x: float, y: float, h: float) -> int:
    """``RoadNetwork.get_closest_lane_index`` on straight lanes: the first lane with the
    least ``|lat| + max(s - length, 0) + max(0 - s, 0) + |wrap(h - lane heading)|``."""
    best = -1
    best_d = 0.0
    for k in range(lanes.shape[0]):
        dx = x - lanes[k, _SX]
        dy = y - lanes[k, _SY]
        s = dx * lanes[k, _UX] + dy * lanes[k, _UY]
        r = dx * lanes[k, _LX] + dy * lanes[k, _LY]
        angle = abs(((h - lanes[k, _HEAD] + np.pi) % (2 * np.pi)) - np.pi)
        d = abs(r) + _pymax(s - lanes[k, _LEN], 0.0) + _pymax(0 - s, 0.0) + 1.0 * angle
        if best < 0 or d < best_d:
            best = k
            best_d = d
    return best


# ---------------------------------------------------------------- collisions


@numba.njit(cache=True)
def collision_candidates(
    x: np.ndarray, y: np.ndarray, diagonal: np.ndarray, speed: np.ndarray, dt: float
) -> np.ndarray:
    """Pairs ``(i, j)``, ``i < j``, in the stock loop order, that pass the sphere
    pre-check of ``RoadObject._is_colliding`` (centre distance not greater than
    ``(diag_i + diag_j) / 2 + speed_i * dt``). Only these can collide; the caller runs
    the stock ``handle_collisions`` on them. Returns ``(p, 2)`` int64.
    """
    n = x.shape[0]
    out = np.empty((n * (n - 1) // 2, 2), dtype=np.int64)
    p = 0
    for i in range(n):
        for j in range(i + 1, n):
            dx = x[j] - x[i]
            dy = y[j] - y[i]
            dist = np.sqrt(dx * dx + dy * dy)
            if not (dist > (diagonal[i] + diagonal[j]) / 2 + speed[i] * dt):
                out[p, 0] = i
                out[p, 1] = j
                p += 1
    return out[:p]


@numba.njit(cache=True)
def _corners(x: float, y: float, h: float, length: float, width: float) -> np.ndarray:
    """``RoadObject.polygon()``'s four corners, ``(4, 2)`` (approximate: pruning only)."""
    c, s = np.cos(h), np.sin(h)
    out = np.empty((4, 2))
    px = (-length / 2, -length / 2, length / 2, length / 2)
    py = (-width / 2, width / 2, width / 2, -width / 2)
    for k in range(4):
        out[k, 0] = c * px[k] - s * py[k] + x
        out[k, 1] = s * px[k] + c * py[k] + y
    return out


@numba.njit(cache=True)
def separated(
    pairs: np.ndarray,
    x: np.ndarray,
    y: np.ndarray,
    heading: np.ndarray,
    speed: np.ndarray,
    length: np.ndarray,
    width: np.ndarray,
    dt: float,
) -> np.ndarray:
    """For each candidate pair, whether ``utils.are_polygons_intersecting`` certainly
    returns (False, False, ·): some edge normal of either rectangle separates them, A's
    interval swept by the relative displacement over ``dt`` included, by more than a
    margin far above rounding error (1e-6 m + 1e-12 of the coordinates). Then the stock
    ``handle_collisions`` does nothing and may be skipped. Returns ``(p,)`` bool.
    """
    out = np.zeros(pairs.shape[0], dtype=np.bool_)
    for p in range(pairs.shape[0]):
        i, j = pairs[p, 0], pairs[p, 1]
        a = _corners(x[i], y[i], heading[i], length[i], width[i])
        b = _corners(x[j], y[j], heading[j], length[j], width[j])
        ddx = speed[i] * np.cos(heading[i]) * dt - speed[j] * np.cos(heading[j]) * dt
        ddy = speed[i] * np.sin(heading[i]) * dt - speed[j] * np.sin(heading[j]) * dt
        margin = 1e-6 + 1e-12 * (abs(x[i]) + abs(y[i]) + abs(x[j]) + abs(y[j]))
        for poly in (a, b):
            for k in range(4):
                k2 = (k + 1) % 4
                nx = -poly[k2, 1] + poly[k, 1]
                ny = poly[k2, 0] - poly[k, 0]
                norm = np.sqrt(nx * nx + ny * ny)
                nx /= norm
                ny /= norm
                min_a = max_a = a[0, 0] * nx + a[0, 1] * ny
                min_b = max_b = b[0, 0] * nx + b[0, 1] * ny
                for q in range(1, 4):
                    pa = a[q, 0] * nx + a[q, 1] * ny
                    pb = b[q, 0] * nx + b[q, 1] * ny
                    min_a, max_a = min(min_a, pa), max(max_a, pa)
                    min_b, max_b = min(min_b, pb), max(max_b, pb)
                vp = nx * ddx + ny * ddy
                if vp < 0:
                    min_a += vp
                else:
                    max_a += vp
                dist = min_b - max_a if min_a < min_b else min_a - max_b
                if dist > margin:
                    out[p] = True
    return out
