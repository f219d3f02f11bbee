"""Write an :class:`~taec.recording.episode.EpisodeLog` as an MCAP file (Foxglove).

Written with foxglove-sdk (protobuf Foxglove schemas; about 3x faster than
mcap-protobuf-support here, REFERENCE §4), each file through its own
:class:`foxglove.Context` so that channels never leak between files. Message times are
simulation time (nanoseconds from the episode start), so Foxglove's timeline is the
episode's clock. Topics, in the display frame (:mod:`taec.recording.scene`):

==================  =====================  ==============================================
topic               schema                 content
==================  =====================  ==============================================
``/road``           foxglove.SceneUpdate   lane centres, edges and route (once, at t=0)
``/scene``          foxglove.SceneUpdate   per step: entity ``ego`` (box and trail) and
                                           entity ``vehicles`` (one cube per vehicle)
``/plan``           foxglove.SceneUpdate   the decoded skill at each decision
``/tf``             foxglove.FrameTransform  ``world`` -> ``ego`` per step
``/ego``            taec.EgoState (JSON)   speed, executed controls, progress
``/reward``         taec.Reward (JSON)     the step reward and its named terms
``/bev/ch{k}``      foxglove.RawImage      BEV channel k, mono8 (evaluation episodes)
==================  =====================  ==============================================

MCAP metadata records ``run`` (scenario, method, seed, kind, iteration, params hash,
episode seed) and ``outcome`` (termination, success, completion, return, steps).
"""

from __future__ import annotations

import functools
import math
from pathlib import Path
from typing import Any

import foxglove
import numpy as np
from foxglove.channels import FrameTransformChannel, RawImageChannel, SceneUpdateChannel
from foxglove.messages import (
    Color,
    CubePrimitive,
    Duration,
    FrameTransform,
    LinePrimitive,
    Point3,
    Pose,
    Quaternion,
    RawImage,
    SceneEntity,
    SceneUpdate,
    Timestamp,
    Vector3,
)

from taec.recording.episode import EpisodeLog, StepRecord
from taec.recording.scene import RoadLines, to_display

__all__ = ["write_mcap", "EGO_SCHEMA", "REWARD_SCHEMA", "TOPICS"]

TOPICS = ("/road", "/scene", "/plan", "/tf", "/ego", "/reward")
"""Topics every episode has (``/plan`` only for latent-skill methods, ``/bev/*`` only
with the BEV)."""

EGO_SCHEMA: dict[str, Any] = {
    "title": "taec.EgoState",
    "type": "object",
    "properties": {
        "step": {"type": "integer"},
        "time_s": {"type": "number", "description": "simulation time [s]"},
        "speed_mps": {"type": "number", "description": "ego speed [m/s]"},
        "accel_mps2": {"type": "number", "description": "executed acceleration [m/s^2]"},
        "steer_rad": {"type": "number", "description": "executed steering angle [rad]"},
    },
}
REWARD_SCHEMA: dict[str, Any] = {
    "title": "taec.Reward",
    "type": "object",
    "properties": {
        "step": {"type": "integer"},
        "total": {"type": "number"},
        "terms": {"type": "object", "additionalProperties": {"type": "number"}},
    },
}

_EGO = Color(r=0.16, g=0.78, b=0.35, a=1.0)
_OTHER = Color(r=0.27, g=0.51, b=0.9, a=1.0)
_PLAN = Color(r=0.9, g=0.24, b=0.78, a=1.0)
_ROUTE = Color(r=1.0, g=0.67, b=0.16, a=0.8)
_CENTRE = Color(r=0.35, g=0.35, b=0.35, a=1.0)
_EDGE = Color(r=0.86, g=0.86, b=0.86, a=1.0)


def _ns(t: float) -> int:
    return int(round(t * 1e9))


def _stamp(t: float) -> Timestamp:
    ns = _ns(t)
    return Timestamp(sec=ns // 1_000_000_000, nsec=ns % 1_000_000_000)


def _yaw_quat(yaw: float) -> Quaternion:
    return Quaternion(x=0.0, y=0.0, z=math.sin(yaw / 2.0), w=math.cos(yaw / 2.0))


def _cubes(rows: np.ndarray, color: Color) -> list[CubePrimitive]:
    """World boxes ``(n, 5)`` x, y, heading, length, width as display-frame cubes.

    The geometry is computed for all boxes at once in numpy and handed over as plain
    floats: building the protobuf objects is most of an MCAP step's cost.
    """
    if len(rows) == 0:
        return []
    xy, yaw = to_display(rows[:, :2], rows[:, 2])
    cols = np.column_stack([xy, np.sin(yaw / 2.0), np.cos(yaw / 2.0), rows[:, 3:5]]).tolist()
    return [
        CubePrimitive(
            pose=Pose(
                position=Vector3(x=x, y=y, z=0.75),
                orientation=Quaternion(x=0.0, y=0.0, z=qz, w=qw),
            ),
            size=Vector3(x=length, y=width, z=1.5),
            color=color,
        )
        for x, y, qz, qw, length, width in cols
    ]


def _line(points: np.ndarray, color: Color, thickness: float, z: float = 0.0) -> LinePrimitive:
    """A world polyline ``(n, 2+)`` as a display-frame line strip."""
    xy = to_display(np.asarray(points)[:, :2]).tolist()
    return LinePrimitive(
        points=[Point3(x=x, y=y, z=z) for x, y in xy],
        color=color,
        thickness=thickness,
    )


@functools.lru_cache(maxsize=32)
def _road_update(road: RoadLines) -> SceneUpdate:
    """The static road as one scene entity; built once per road (the recorder reuses them)."""
    lines = [_line(p, _CENTRE, 0.1) for p in road.centres]
    lines += [_line(p, _EDGE, 0.15) for p in road.edges]
    lines.append(_line(road.route, _ROUTE, 0.5, z=0.02))
    entity = SceneEntity(timestamp=_stamp(0.0), frame_id="world", id="road", lines=lines)
    return SceneUpdate(entities=[entity])


def _scene_update(f: StepRecord, prev_xy: np.ndarray | None, trail_s: float) -> SceneUpdate:
    """The ego box, one trail segment (kept ``trail_s`` seconds) and the other vehicles.

    The trail is one short line entity per step with a lifetime, so Foxglove draws the
    last ``trail_s`` seconds of path while each message carries only two points.
    """
    ts = _stamp(f.time_s)
    entities = [
        SceneEntity(timestamp=ts, frame_id="world", id="ego", cubes=_cubes(f.ego[None], _EGO)),
        SceneEntity(timestamp=ts, frame_id="world", id="vehicles", cubes=_cubes(f.others, _OTHER)),
    ]
    if prev_xy is not None:
        entities.append(
            SceneEntity(
                timestamp=ts,
                frame_id="world",
                id=f"trail/{f.step}",
                lifetime=Duration.from_secs(trail_s),
                lines=[_line(np.stack([prev_xy, f.ego[:2]]), _EGO, 0.2, z=0.05)],
            )
        )
    return SceneUpdate(entities=entities)


def write_mcap(log: EpisodeLog, path: str | Path, trail_s: float = 5.0) -> None:
    """Write ``log`` to ``path`` (call through :mod:`taec.recording.writer` for atomicity)."""
    ctx = foxglove.Context()
    writer = foxglove.open_mcap(str(path), allow_overwrite=True, context=ctx)
    try:
        road = SceneUpdateChannel("/road", context=ctx)
        scene = SceneUpdateChannel("/scene", context=ctx)
        plan = SceneUpdateChannel("/plan", context=ctx)
        tf = FrameTransformChannel("/tf", context=ctx)
        ego_ch = foxglove.Channel("/ego", schema=EGO_SCHEMA, context=ctx)
        reward_ch = foxglove.Channel("/reward", schema=REWARD_SCHEMA, context=ctx)
        bev_chs: list[RawImageChannel] = []

        road.log(_road_update(log.road), log_time=0)
        frames = log.frames
        ego_xy = np.stack([f.ego[:2] for f in frames])
        for i, f in enumerate(frames):
            t = _ns(f.time_s)
            prev = ego_xy[i - 1] if i > 0 else None
            scene.log(_scene_update(f, prev, trail_s), log_time=t)
            xy, yaw = to_display(f.ego[:2], f.ego[2])
            tf.log(
                FrameTransform(
                    timestamp=_stamp(f.time_s),
                    parent_frame_id="world",
                    child_frame_id="ego",
                    translation=Vector3(x=float(xy[0]), y=float(xy[1]), z=0.0),
                    rotation=_yaw_quat(float(yaw)),
                ),
                log_time=t,
            )
            ego_ch.log(
                {
                    "step": f.step,
                    "time_s": f.time_s,
                    "speed_mps": f.speed_mps,
                    "accel_mps2": f.accel_mps2,
                    "steer_rad": f.steer_rad,
                },
                log_time=t,
            )
            reward_ch.log({"step": f.step, "total": f.reward, "terms": f.reward_terms}, log_time=t)
            if f.plan is not None:
                # Decided at the state one step before the step it rides on.
                td = (f.step - 1) * log.dt_s
                entity = SceneEntity(
                    timestamp=_stamp(td),
                    frame_id="world",
                    id="plan",
                    lines=[_line(f.plan, _PLAN, 0.3, 0.1)],
                )
                plan.log(SceneUpdate(entities=[entity]), log_time=_ns(td))
            if f.bev is not None:
                if not bev_chs:
                    bev_chs = [
                        RawImageChannel(f"/bev/ch{k}", context=ctx) for k in range(len(f.bev))
                    ]
                for k, ch in enumerate(bev_chs):
                    img = np.ascontiguousarray(f.bev[k])
                    ch.log(
                        RawImage(
                            timestamp=_stamp(f.time_s),
                            frame_id="bev",
                            width=img.shape[1],
                            height=img.shape[0],
                            encoding="mono8",
                            step=img.shape[1],
                            data=img.tobytes(),
                        ),
                        log_time=t,
                    )
        writer.write_metadata("run", {k: str(v) for k, v in {**log.meta, "dt_s": log.dt_s}.items()})
        writer.write_metadata("outcome", {k: str(v) for k, v in log.outcome.items()})
    finally:
        writer.close()
