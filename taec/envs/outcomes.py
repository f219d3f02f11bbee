"""Episode returns of canonical driving outcomes under the real reward.

A reward design ranks behaviours: a policy learns whatever the reward pays most for.
This module drives an idealised ego along a straight stretch of route (on the lane
centre, no heading error) with a simple longitudinal profile, feeds every step to the
real :func:`taec.envs.reward.reward_terms`, and sums the step rewards into an episode
return. Any change to the reward code or its weights therefore shows up in the numbers,
and a table of them answers questions such as "does waiting 6 s and then reaching the
goal still beat crashing early?".

The episode mirrors :class:`taec.envs.scenarios.ScenarioEnv.step`:

* the step counter starts at 1; the time limit is ``round(duration_s / dt_s)`` steps;
* each step first moves (highway-env's explicit Euler: position advances by the speed at
  the start of the step times ``dt``, then the speed changes by ``a * dt``), then decides
  the termination (crash, off_road, success, timeout, in this order, as the env does);
* the reward sees the speed after the step, ``progress_delta_m`` = distance moved in the
  step, and jerk = ``(a_t - a_{t-1}) / dt`` with ``a_{-1} = 0``.

Run ``python -m taec.envs.outcomes params.yaml --route highway=250 --route roundabout=90
--route intersection=80`` to print the table (returns, one row per outcome).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass

from taec.envs.reward import StepSignals, reward_terms
from taec.params import Params, RewardParams, load_params_or_exit

__all__ = [
    "OUTCOMES",
    "Episode",
    "Outcome",
    "crash_return_at",
    "main",
    "outcome_returns",
    "outcome_table",
    "simulate_episode",
]

_WAIT_FRACTION = 0.4
"""Where the waiting outcomes stop, as a fraction of the route length."""
_WAIT_S = 6.0
"""How long ``success_after_wait_6s`` stands still [s]."""
_EPS_M = 1e-9
"""Slack for floating-point sums of distances [m]."""


@dataclass(frozen=True)
class Outcome:
    """A canonical way for an episode to end."""

    name: str
    description: str


OUTCOMES: tuple[Outcome, ...] = (
    Outcome("success", "cruise to the end of the route"),
    Outcome(
        "success_after_wait_6s",
        "brake to a stop at 40 % of the route, stand 6 s, accelerate back, reach the end",
    ),
    Outcome("crash_at_30pct", "cruise; crash when progress reaches 30 % of the route"),
    Outcome("crash_at_60pct", "cruise; crash when progress reaches 60 % of the route"),
    Outcome("wait_then_timeout", "brake to a stop at 40 % of the route, stand until the limit"),
    Outcome("timeout_standing", "stand still (speed 0) from the start until the time limit"),
    Outcome("off_road_early", "cruise; leave the road when progress reaches 10 % of the route"),
)
"""Every outcome :func:`outcome_returns` computes, in table order."""


@dataclass(frozen=True)
class Episode:
    """One simulated episode."""

    ret: float
    """Sum of the step rewards (undiscounted return)."""
    steps: int
    """Steps taken, the terminal one included."""
    termination: str
    """How it ended: success, crash, off_road or timeout."""
    progress_m: float
    """Route progress at the end [m]."""
    terms: dict[str, float]
    """Each reward term summed over the episode; the values sum to ``ret``."""


# A policy maps (step index starting at 1, progress [m], speed [m/s]) to an
# acceleration [m/s^2]; an event maps (progress [m]) to a termination or None.
_Policy = Callable[[int, float, float], float]
_Event = Callable[[float], str | None]


def simulate_episode(
    reward: RewardParams,
    route_length_m: float,
    duration_s: float,
    dt_s: float,
    speed_max_mps: float,
    policy: _Policy,
    *,
    start_mps: float,
    event: _Event | None = None,
    lane_width_m: float = 4.0,
    goal_tolerance_m: float = 0.0,
) -> Episode:
    """Run one episode of a straight-line drive and return its :class:`Episode`.

    ``policy(step, progress_m, speed_mps)`` gives the acceleration [m/s^2] of each step
    (the speed is clipped at 0, never reversing); ``event(progress_m)`` may return
    ``"crash"`` or ``"off_road"`` after a step's motion, which then ends the episode
    before success and timeout are checked. Success is progress >= route length minus
    ``goal_tolerance_m`` [m]; timeout is step == ``round(duration_s / dt_s)``.
    """
    max_steps = int(round(duration_s / dt_s))
    if max_steps < 1:
        raise ValueError(f"duration_s {duration_s} is shorter than one step of {dt_s} s")
    progress, speed, last_accel = 0.0, float(start_mps), 0.0
    total = 0.0
    sums: dict[str, float] = {}
    step = 0
    while True:
        step += 1
        accel = float(policy(step, progress, speed))
        accel = max(accel, -speed / dt_s)  # stop at 0, never reverse
        delta = speed * dt_s
        progress += delta
        speed += accel * dt_s
        if abs(speed) < 1e-12:
            speed = 0.0
        jerk = (accel - last_accel) / dt_s
        last_accel = accel
        termination = event(progress) if event is not None else None
        if termination is None and progress >= route_length_m - goal_tolerance_m - _EPS_M:
            termination = "success"
        if termination is None and step >= max_steps:
            termination = "timeout"
        terms = reward_terms(
            StepSignals(
                progress_delta_m=delta,
                lateral_offset_m=0.0,
                lane_width_m=lane_width_m,
                speed_mps=speed,
                speed_max_mps=speed_max_mps,
                heading_error_rad=0.0,
                jerk_mps3=jerk,
                termination=termination,
            ),
            reward,
        )
        for k, v in terms.items():
            sums[k] = sums.get(k, 0.0) + v
        total += sum(terms.values())
        if termination is not None:
            return Episode(
                ret=total, steps=step, termination=termination, progress_m=progress, terms=sums
            )


def _cruise(cruise_mps: float, accel_mps2: float, dt_s: float) -> _Policy:
    """Accelerate (or brake) at ``accel_mps2`` towards ``cruise_mps``, then hold it."""

    def policy(step: int, progress: float, speed: float) -> float:
        del step, progress
        return max(-accel_mps2, min(accel_mps2, (cruise_mps - speed) / dt_s))

    return policy


def _braking_distance(speed: float, accel_mps2: float, dt_s: float) -> float:
    """Distance covered [m] braking from ``speed`` to 0 at ``accel_mps2``, Euler steps."""
    dist = 0.0
    while speed > 0.0:
        dist += speed * dt_s
        speed = max(speed - accel_mps2 * dt_s, 0.0)
    return dist


def _stop_and_go(
    stop_at_m: float,
    wait_s: float | None,
    cruise_mps: float,
    accel_mps2: float,
    dt_s: float,
) -> _Policy:
    """Cruise, brake at ``accel_mps2`` so as to stop near ``stop_at_m``, stand ``wait_s``.

    Braking starts at the first step whose braking distance reaches ``stop_at_m`` (so the
    stop lies at most one step's travel beyond it). After ``round(wait_s / dt)`` steps
    standing, it accelerates back to ``cruise_mps``; ``wait_s=None`` stands for ever.
    """
    cruise = _cruise(cruise_mps, accel_mps2, dt_s)
    wait_steps = None if wait_s is None else int(round(wait_s / dt_s))
    phase, stood = "cruise", 0

    def policy(step: int, progress: float, speed: float) -> float:
        nonlocal phase, stood
        if phase == "cruise":
            # Braking this step moves speed * dt first, then the rest of the stop.
            ahead = speed * dt_s + _braking_distance(
                max(speed - accel_mps2 * dt_s, 0.0), accel_mps2, dt_s
            )
            if speed > 0.0 and progress + ahead < stop_at_m:
                return cruise(step, progress, speed)
            phase = "brake"
        if phase == "brake":
            if speed > 0.0:
                return -accel_mps2
            phase = "stand"
        if phase == "stand":
            if wait_steps is None or stood < wait_steps:
                stood += 1
                return 0.0
            phase = "go"
        return cruise(step, progress, speed)

    return policy


def _at_fraction(termination: str, at_m: float) -> _Event:
    def event(progress: float) -> str | None:
        return termination if progress >= at_m - _EPS_M else None

    return event


def _expect(name: str, ep: Episode, want: str, duration_s: float) -> Episode:
    if ep.termination != want:
        raise ValueError(
            f"outcome {name!r} does not fit: it ended in {ep.termination!r} after"
            f" {ep.steps} steps at {ep.progress_m:.1f} m, not in {want!r}"
            f" (time limit {duration_s} s)"
        )
    return ep


def crash_return_at(
    reward: RewardParams,
    route_length_m: float,
    duration_s: float,
    dt_s: float,
    speed_max_mps: float,
    fraction: float,
    *,
    termination: str = "crash",
    cruise_mps: float = 7.0,
    lane_width_m: float = 4.0,
) -> float:
    """Return of cruising at ``cruise_mps`` [m/s] and ending at ``fraction`` of the route.

    The step whose progress reaches ``fraction * route_length_m`` carries
    ``termination`` (``"crash"`` or ``"off_road"``). Raises ``ValueError`` when the time
    limit comes first. Returns the undiscounted episode return (reward units).
    """
    if not 0.0 < fraction <= 1.0:
        raise ValueError(f"fraction must lie in (0, 1], got {fraction}")
    if termination not in ("crash", "off_road"):
        raise ValueError(f"termination must be 'crash' or 'off_road', got {termination!r}")
    ep = simulate_episode(
        reward,
        route_length_m,
        duration_s,
        dt_s,
        speed_max_mps,
        _cruise(cruise_mps, 0.0, dt_s),
        start_mps=cruise_mps,
        event=_at_fraction(termination, fraction * route_length_m),
        lane_width_m=lane_width_m,
    )
    name = f"{termination}_at_{fraction:g}"
    return _expect(name, ep, termination, duration_s).ret


def _outcome_runs(
    reward: RewardParams,
    route_length_m: float,
    duration_s: float,
    dt_s: float,
    speed_max_mps: float,
    cruise_mps: float,
    accel_mps2: float,
    lane_width_m: float,
    goal_tolerance_m: float,
) -> dict[str, tuple[Episode, str]]:
    """Every outcome's episode and the termination it is meant to end in."""
    if not 0.0 < cruise_mps <= speed_max_mps:
        raise ValueError(f"cruise_mps must lie in (0, {speed_max_mps}], got {cruise_mps}")
    if accel_mps2 <= 0.0:
        raise ValueError(f"accel_mps2 must be > 0, got {accel_mps2}")

    def run(policy: _Policy, start_mps: float, event: _Event | None = None) -> Episode:
        return simulate_episode(
            reward,
            route_length_m,
            duration_s,
            dt_s,
            speed_max_mps,
            policy,
            start_mps=start_mps,
            event=event,
            lane_width_m=lane_width_m,
            goal_tolerance_m=goal_tolerance_m,
        )

    cruise = _cruise(cruise_mps, accel_mps2, dt_s)
    stop_at = _WAIT_FRACTION * route_length_m
    wait_and_go = _stop_and_go(stop_at, _WAIT_S, cruise_mps, accel_mps2, dt_s)
    wait_for_ever = _stop_and_go(stop_at, None, cruise_mps, accel_mps2, dt_s)
    runs = {
        "success": (run(cruise, cruise_mps), "success"),
        "success_after_wait_6s": (run(wait_and_go, cruise_mps), "success"),
        "crash_at_30pct": (
            run(cruise, cruise_mps, _at_fraction("crash", 0.3 * route_length_m)),
            "crash",
        ),
        "crash_at_60pct": (
            run(cruise, cruise_mps, _at_fraction("crash", 0.6 * route_length_m)),
            "crash",
        ),
        "wait_then_timeout": (run(wait_for_ever, cruise_mps), "timeout"),
        "timeout_standing": (run(lambda *_: 0.0, 0.0), "timeout"),
        "off_road_early": (
            run(cruise, cruise_mps, _at_fraction("off_road", 0.1 * route_length_m)),
            "off_road",
        ),
    }
    assert list(runs) == [o.name for o in OUTCOMES]
    return runs


def outcome_returns(
    reward: RewardParams,
    route_length_m: float,
    duration_s: float,
    dt_s: float,
    speed_max_mps: float,
    cruise_mps: float = 7.0,
    accel_mps2: float = 2.0,
    lane_width_m: float = 4.0,
    goal_tolerance_m: float = 0.0,
) -> dict[str, float]:
    """Episode return (reward units, undiscounted) of every outcome in :data:`OUTCOMES`.

    The ego starts at ``cruise_mps`` [m/s] (``timeout_standing``: at 0) on a route of
    ``route_length_m`` [m] with a time limit of ``duration_s`` [s] at steps of ``dt_s``
    [s]; it brakes and accelerates at ``accel_mps2`` [m/s^2]; lanes are
    ``lane_width_m`` [m] wide. Success is progress >= ``route_length_m -
    goal_tolerance_m``. Raises ``ValueError`` naming the outcome when one cannot happen
    within the time limit (e.g. the 6 s wait leaves too little time to reach the end).
    Returns ``{outcome name: return}`` in :data:`OUTCOMES` order.
    """
    runs = _outcome_runs(
        reward,
        route_length_m,
        duration_s,
        dt_s,
        speed_max_mps,
        cruise_mps,
        accel_mps2,
        lane_width_m,
        goal_tolerance_m,
    )
    return {name: _expect(name, ep, want, duration_s).ret for name, (ep, want) in runs.items()}


def outcome_table(
    params: Params,
    route_lengths_m: dict[str, float],
    *,
    cruise_mps: float = 7.0,
    accel_mps2: float = 2.0,
) -> str:
    """A Markdown table of outcome returns: one row per outcome, one column per scenario.

    ``route_lengths_m`` maps scenario names (highway, roundabout, intersection) to route
    lengths [m]; each column uses that scenario's ``duration_s``, and every column the
    reward weights, ``vehicle.dt_s``, ``vehicle.speed_max_mps`` and
    ``scenarios.goal_tolerance_m`` of ``params``. Returns are rounded to 1 decimal; a
    cell reads ``n/a`` where the outcome does not fit the time limit, with the reason in
    a note under the table. Returns the table text, ending in a newline.
    """
    if not route_lengths_m:
        raise ValueError("route_lengths_m names no scenario")
    columns: dict[str, dict[str, str]] = {}
    notes: list[str] = []
    for scenario, length in route_lengths_m.items():
        if scenario not in ("highway", "roundabout", "intersection"):
            raise ValueError(
                f"unknown scenario {scenario!r}; known: highway, roundabout, intersection"
            )
        duration = float(getattr(params.scenarios, scenario).duration_s)
        runs = _outcome_runs(
            params.reward,
            float(length),
            duration,
            params.vehicle.dt_s,
            params.vehicle.speed_max_mps,
            cruise_mps,
            accel_mps2,
            4.0,
            params.scenarios.goal_tolerance_m,
        )
        cells: dict[str, str] = {}
        for name, (ep, want) in runs.items():
            try:
                cells[name] = f"{_expect(name, ep, want, duration).ret:.1f}"
            except ValueError as err:
                cells[name] = "n/a"
                notes.append(f"{scenario}: {err}")
        columns[f"{scenario} ({length:g} m, {duration:g} s)"] = cells
    lines = [
        "| outcome | " + " | ".join(columns) + " |",
        "|---|" + "---:|" * len(columns),
    ]
    for o in OUTCOMES:
        lines.append(f"| {o.name} | " + " | ".join(c[o.name] for c in columns.values()) + " |")
    lines.append("")
    lines.append(
        f"Cruise {cruise_mps:g} m/s, brake/accelerate {accel_mps2:g} m/s^2, dt"
        f" {params.vehicle.dt_s:g} s, goal tolerance {params.scenarios.goal_tolerance_m:g} m;"
        " undiscounted returns."
    )
    lines.extend(f"- {n}" for n in notes)
    return "\n".join(lines) + "\n"


def _route_arg(text: str) -> tuple[str, float]:
    name, sep, value = text.partition("=")
    if not sep:
        raise argparse.ArgumentTypeError(f"expected SCENARIO=METRES, got {text!r}")
    try:
        length = float(value)
    except ValueError:
        raise argparse.ArgumentTypeError(f"route length must be a number, got {value!r}") from None
    if length <= 0:
        raise argparse.ArgumentTypeError(f"route length must be > 0, got {length}")
    return name.strip(), length


def main(argv: Sequence[str] | None = None) -> int:
    """Print the outcome table for a params file; returns the exit code (0, or 2)."""
    ap = argparse.ArgumentParser(
        prog="python -m taec.envs.outcomes",
        description="Episode returns of canonical outcomes under the params' reward.",
    )
    ap.add_argument("params", nargs="?", default="params.yaml", help="params file")
    ap.add_argument(
        "--route",
        action="append",
        type=_route_arg,
        default=None,
        metavar="SCENARIO=METRES",
        help="a scenario and its route length [m]; repeat per scenario"
        " (default: highway=route_length_m of the params, roundabout=90, intersection=80)",
    )
    ap.add_argument("--cruise", type=float, default=7.0, help="cruise speed [m/s]")
    ap.add_argument("--accel", type=float, default=2.0, help="brake/accel magnitude [m/s^2]")
    args = ap.parse_args(argv)
    params = load_params_or_exit(args.params)
    routes = (
        dict(args.route)
        if args.route
        else {
            "highway": params.scenarios.highway.route_length_m,
            "roundabout": 90.0,
            "intersection": 80.0,
        }
    )
    try:
        table = outcome_table(params, routes, cruise_mps=args.cruise, accel_mps2=args.accel)
    except ValueError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    sys.stdout.write(table)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
