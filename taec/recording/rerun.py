"""Write an :class:`~taec.recording.episode.EpisodeLog` as a Rerun ``.rrd`` file.

Timelines ``step`` (sequence) and ``sim_time`` (duration, seconds). Entities, all in the
display frame (:mod:`taec.recording.scene`):

===========================  =====================================================
``world/road/centres``       lane centre lines (static)
``world/road/edges``         lane edges (static)
``world/route``              the route to the destination (static)
``world/ego``                the ego box, one per step
``world/ego_trail``          the ego's last ``TRAIL_STEPS`` positions
``world/vehicles``           one box per other vehicle present, per step
``world/plan``               the decoded skill at each decision (taec / flat_taec)
``speed``                    ego speed [m/s]
``controls/acceleration``    executed acceleration [m/s^2]
``controls/steering``        executed steering angle [rad]
``reward/total``             the step reward, and ``reward/<term>`` for each term
``bev``                      the BEV observation ``(channel, row, col)`` uint8
===========================  =====================================================

Evaluation and preview files embed the default blueprint; training-episode files leave it
out and the run's ``recordings/taec.rbl`` holds it. The run metadata and the outcome are
recording properties (``run``, ``outcome``); the
recording id is the episode id. Whole columns go in with ``send_columns``, so logging
costs little more than building the arrays.
"""

from __future__ import annotations

import functools
from pathlib import Path
from typing import Any

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from taec.recording.episode import EpisodeLog
from taec.recording.scene import RoadLines, to_display

__all__ = ["write_rrd", "write_blueprint", "default_blueprint", "TRAIL_STEPS", "APP_ID"]

APP_ID = "taec"
TRAIL_STEPS = 50
"""Ego trail length [steps] (5 s at 10 Hz)."""

EGO_RGBA = (40, 200, 90, 255)
OTHER_RGBA = (70, 130, 230, 255)
PLAN_RGBA = (230, 60, 200, 255)
ROUTE_RGBA = (255, 170, 40, 255)


def default_blueprint() -> rrb.Blueprint:
    """Scene view, time series of speed, controls and reward, and the BEV tensor."""
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Spatial3DView(origin="world", name="scene"),
            rrb.Vertical(
                rrb.TimeSeriesView(origin="speed", name="speed [m/s]"),
                rrb.TimeSeriesView(origin="controls", name="controls"),
                rrb.TimeSeriesView(origin="reward", name="reward"),
                rrb.TensorView(origin="bev", name="BEV"),
            ),
            column_shares=[2, 1],
        ),
        collapse_panels=True,
    )


def _quaternions(yaw: np.ndarray) -> np.ndarray:
    """Rotations about +z by ``yaw (n,)`` [rad] as ``(n, 4)`` xyzw quaternions."""
    q = np.zeros((len(yaw), 4), dtype=np.float32)
    q[:, 2] = np.sin(yaw / 2.0)
    q[:, 3] = np.cos(yaw / 2.0)
    return q


def _boxes(rows: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(n, 5)`` world boxes -> display centres ``(n, 3)``, half sizes, quaternions."""
    xy, yaw = to_display(rows[:, :2], rows[:, 2])
    centres = np.column_stack([xy, np.full(len(rows), 0.75)])
    half = np.column_stack([rows[:, 3] / 2.0, rows[:, 4] / 2.0, np.full(len(rows), 0.75)])
    return centres, half, _quaternions(yaw)


def _strips3d(lines: list[np.ndarray], z: float = 0.0) -> list[np.ndarray]:
    return [np.column_stack([to_display(p), np.full(len(p), z)]) for p in lines]


@functools.lru_cache(maxsize=32)
def _road_archetypes(road: RoadLines) -> list[tuple[str, rr.LineStrips3D]]:
    """The static road entities; built once per road (the recorder reuses its roads)."""
    return [
        (entity, rr.LineStrips3D(_strips3d(lines, z), colors=rgba, radii=radius))
        for entity, lines, z, rgba, radius in (
            ("world/road/centres", road.centres, 0.0, (90, 90, 90), 0.05),
            ("world/road/edges", road.edges, 0.0, (220, 220, 220), 0.08),
            ("world/route", [road.route], 0.02, ROUTE_RGBA, 0.25),
        )
    ]


def _send_boxes(
    rec: rr.RecordingStream,
    entity: str,
    index: list[rr.TimeColumn],
    rows: np.ndarray,
    counts: list[int],
    rgba: tuple[int, int, int, int],
) -> None:
    """Log world boxes ``rows (sum(counts), 5)`` as ``counts[i]`` boxes at time row i."""
    c, h, q = _boxes(rows)
    columns = rr.Boxes3D.columns(centers=c, half_sizes=h, quaternions=q, colors=[rgba] * len(c))
    rec.send_columns(entity, indexes=index, columns=columns.partition(counts))


def _plan_strip(plan: np.ndarray) -> np.ndarray:
    """A world-frame plan ``(T + 1, 4)`` as a display-frame strip ``(T + 1, 3)``."""
    return np.column_stack([to_display(plan[:, :2]), np.full(len(plan), 0.1)])


def write_blueprint(path: str | Path) -> None:
    """Save :func:`default_blueprint` as a ``.rbl`` file: ``rerun EPISODE.rrd taec.rbl``."""
    default_blueprint().save(APP_ID, str(path))


def write_rrd(log: EpisodeLog, path: str | Path, embed_blueprint: bool = True) -> None:
    """Write ``log`` to ``path`` (call through :mod:`taec.recording.writer` for atomicity).

    ``embed_blueprint=False`` leaves out the default blueprint (about 49 kB, a third of
    a short training episode's file); open such a file with the run's ``taec.rbl``.
    """
    rec = rr.RecordingStream(APP_ID, recording_id=log.episode_id, send_properties=False)
    # Every row is placed on the episode's own `step` and `sim_time` timelines; Rerun's
    # automatic wall-clock `log_time` and `log_tick` would make equal episodes differ.
    rr.set_log_time_enabled(False, recording=rec)
    rr.set_log_tick_enabled(False, recording=rec)
    rec.save(str(path), default_blueprint=default_blueprint() if embed_blueprint else None)
    rec.send_recording_name(log.episode_id)
    run: dict[str, Any] = {k: v for k, v in log.meta.items() if v is not None}
    run["dt_s"] = log.dt_s
    outcome: dict[str, Any] = {k: ("none" if v is None else v) for k, v in log.outcome.items()}
    rec.send_property("run", rr.AnyValues(**run))
    rec.send_property("outcome", rr.AnyValues(**outcome))

    for entity, archetype in _road_archetypes(log.road):
        rec.log(entity, archetype, static=True)

    frames = log.frames
    steps = np.array([f.step for f in frames], dtype=np.int64)
    times = np.array([f.time_s for f in frames], dtype=np.float64)
    index = [rr.TimeColumn("step", sequence=steps), rr.TimeColumn("sim_time", duration=times)]

    ego = np.stack([f.ego for f in frames])
    _send_boxes(rec, "world/ego", index, ego, [1] * len(ego), EGO_RGBA)
    trail_xy = np.column_stack([to_display(ego[:, :2]), np.full(len(ego), 0.05)])
    trails = [trail_xy[max(0, i - TRAIL_STEPS) : i + 1] for i in range(len(ego))]
    rec.send_columns(
        "world/ego_trail",
        indexes=index,
        columns=rr.LineStrips3D.columns(strips=trails, colors=[EGO_RGBA] * len(trails)).partition(
            [1] * len(trails)
        ),
    )
    counts = [len(f.others) for f in frames]
    others = np.concatenate([f.others for f in frames]) if sum(counts) else np.zeros((0, 5))
    _send_boxes(rec, "world/vehicles", index, others, counts, OTHER_RGBA)

    decided = [f for f in frames if f.plan is not None]
    if decided:
        # A plan rides on the first step it drives; it was decided one step earlier.
        plans = [_plan_strip(f.plan) for f in decided if f.plan is not None]
        rec.send_columns(
            "world/plan",
            indexes=[
                rr.TimeColumn("step", sequence=[f.step - 1 for f in decided]),
                rr.TimeColumn("sim_time", duration=[(f.step - 1) * log.dt_s for f in decided]),
            ],
            columns=rr.LineStrips3D.columns(
                strips=plans, colors=[PLAN_RGBA] * len(plans)
            ).partition([1] * len(plans)),
        )

    scalars = {
        "speed": [f.speed_mps for f in frames],
        "controls/acceleration": [f.accel_mps2 for f in frames],
        "controls/steering": [f.steer_rad for f in frames],
        "reward/total": [f.reward for f in frames],
    }
    terms = sorted({k for f in frames for k in f.reward_terms})
    for t in terms:
        scalars[f"reward/{t}"] = [f.reward_terms.get(t, 0.0) for f in frames]
    for entity, values in scalars.items():
        rec.send_columns(
            entity, indexes=index, columns=rr.Scalars.columns(scalars=np.asarray(values, float))
        )

    for f in frames:
        if f.bev is not None:
            rec.set_time("step", sequence=f.step)
            rec.set_time("sim_time", duration=f.time_s)
            rec.log("bev", rr.Tensor(f.bev, dim_names=["channel", "row", "col"]))
    rec.flush()
    rec.disconnect()
