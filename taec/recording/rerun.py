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
``bev_composite``            the same BEV, all five channels in one class image
===========================  =====================================================

The default blueprint opens on a top-down scene that follows the ego (its 3-D eye
tracks ``world/ego``), with the whole road one tab away, and the BEV composite with the
raw channels one tab away.

Evaluation and preview files embed the default blueprint; training-episode files leave it
out and the run's ``recordings/taec.rbl`` holds it. The run metadata and the outcome are
recording properties (``run``, ``outcome``); the
recording id is the episode id. Whole columns go in with ``send_columns``, so logging
costs little more than building the arrays.
"""

from __future__ import annotations

import contextlib
import functools
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
import rerun as rr
import rerun.blueprint as rrb
import rerun_bindings

from taec.envs.bev import ROUTE
from taec.recording.episode import EpisodeLog
from taec.recording.scene import RoadLines, to_display

__all__ = [
    "write_rrd",
    "write_blueprint",
    "default_blueprint",
    "follow_eye",
    "bev_composite",
    "bev_annotation",
    "resave_rrd",
    "BEV_CLASSES",
    "TRAIL_STEPS",
    "APP_ID",
    "EGO_ENTITY",
    "BEV_ENTITY",
    "BEV_COMPOSITE_ENTITY",
]

APP_ID = "taec"
TRAIL_STEPS = 50
"""Ego trail length [steps] (5 s at 10 Hz)."""

EGO_RGBA = (40, 200, 90, 255)
OTHER_RGBA = (70, 130, 230, 255)
PLAN_RGBA = (230, 60, 200, 255)
ROUTE_RGBA = (255, 170, 40, 255)

EGO_ENTITY = "world/ego"
BEV_ENTITY = "bev"
BEV_COMPOSITE_ENTITY = "bev_composite"
FOLLOW_HEIGHT_M = 45.0
"""Height of the following eye above the ego [m]: about 45 m of road across the view,
a car some 80-100 px long in a 900 px wide scene view."""

BEV_CLASSES: tuple[tuple[int, str, tuple[int, int, int]], ...] = (
    (0, "off-road", (0, 0, 0)),
    (1, "road", (70, 70, 70)),
    (2, "route", (150, 100, 25)),
    (3, "vehicles t-2", (30, 55, 100)),
    (4, "vehicles t-1", (45, 85, 160)),
    (5, "ego history", EGO_RGBA[:3]),
    (6, "vehicles t", OTHER_RGBA[:3]),
)
"""The BEV composite's classes: id, label, colour."""
# Which channel, at or above which value, paints each class; painted in class order, so
# later classes lie on top (vehicles at t over their past, everything over the road).
_BEV_LAYERS: tuple[tuple[int, int, int], ...] = (
    (0, 1, 1),  # any lane
    (0, ROUTE, 2),  # the route's lanes
    (4, 1, 3),
    (3, 1, 4),
    (1, 1, 5),
    (2, 1, 6),
)


def follow_eye(height_m: float = FOLLOW_HEIGHT_M) -> rrb.EyeControls3D:
    """An orbital eye almost straight above the ego, following ``world/ego``.

    Returns the eye; +X (the highway's direction of travel) runs right and +Y up. It is
    tilted by a few degrees because an orbital eye looking exactly along its up axis has
    no defined screen up.
    """
    return rrb.EyeControls3D(
        kind=rrb.Eye3DKind.Orbital,
        position=[0.0, -0.08 * height_m, height_m],
        look_target=[0.0, 0.0, 0.0],
        eye_up=[0.0, 0.0, 1.0],
        tracking_entity=EGO_ENTITY,
    )


def default_blueprint() -> rrb.Blueprint:
    """The default layout: returns a blueprint of the scene (following the ego, or the
    whole road), time series of speed, controls and reward, and the BEV (colour
    composite, or the raw channel tensor)."""
    scene = rrb.Tabs(
        rrb.Spatial3DView(origin="world", name="follow ego", eye_controls=follow_eye()),
        rrb.Spatial3DView(origin="world", name="whole road"),
        active_tab=0,
    )
    bev = rrb.Tabs(
        rrb.Spatial2DView(origin=BEV_COMPOSITE_ENTITY, name="BEV (5 channels)"),
        rrb.TensorView(origin=BEV_ENTITY, name="BEV raw channels"),
        active_tab=0,
    )
    return rrb.Blueprint(
        rrb.Horizontal(
            scene,
            rrb.Vertical(
                rrb.TimeSeriesView(origin="speed", name="speed [m/s]"),
                rrb.TimeSeriesView(origin="controls", name="controls"),
                rrb.TimeSeriesView(origin="reward", name="reward"),
                bev,
                row_shares=[1, 1, 1, 2],
            ),
            column_shares=[2, 1],
        ),
        collapse_panels=True,
    )


def bev_composite(bev: np.ndarray) -> np.ndarray:
    """All five BEV channels ``(5, H, W)`` uint8 in one picture: returns ``(H, W)`` uint8
    class ids of :data:`BEV_CLASSES` (road, route, vehicles at t-2, t-1, ego history,
    vehicles at t), which ``write_rrd`` logs as a segmentation image coloured by an
    annotation context.

    A class image rather than an RGB ``rr.Image``: one byte a pixel instead of three
    (evaluation files grow by a quarter instead of 40 %), and hovering a pixel in the
    viewer names its class.
    """
    out = np.zeros(bev.shape[1:], dtype=np.uint8)
    for channel, threshold, cls in _BEV_LAYERS:
        out[bev[channel] >= threshold] = cls
    return out


def bev_annotation() -> rr.AnnotationContext:
    """Returns the annotation context that colours and names the BEV composite's classes."""
    return rr.AnnotationContext(
        [rr.AnnotationInfo(id=i, label=label, color=rgb) for i, label, rgb in BEV_CLASSES]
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
    # rrb.Blueprint.save, with its stream released (_blueprint_stream)
    with _blueprint_stream(default_blueprint()) as stream:
        rerun_bindings.save_blueprint(str(path), stream.to_native())
    del stream  # its file sink's thread goes with the last reference, in the sweep
    rerun_bindings.flush_and_cleanup_orphaned_recordings()


def write_rrd(log: EpisodeLog, path: str | Path, embed_blueprint: bool = True) -> None:
    """Write ``log`` to ``path`` (call through :mod:`taec.recording.writer` for atomicity).

    ``embed_blueprint=False`` leaves out the default blueprint (about 75 kB, half of
    a short training episode's file); open such a file with the run's ``taec.rbl``.
    """
    blueprint = default_blueprint() if embed_blueprint else None
    _write_file(path, log.episode_id, blueprint, functools.partial(_log_episode, log=log))


def _write_file(
    path: str | Path,
    recording_id: str,
    blueprint: rrb.Blueprint | None,
    fill: Callable[[rr.RecordingStream], None],
) -> None:
    """Save to ``path`` the recording ``recording_id`` that ``fill`` logs, then release its
    stream.

    Rerun's Rust SDK keeps every stream made from Python alive after ``disconnect()``
    (rerun#2116): two threads and about 0.4 MB each, measured with rerun-sdk 0.47, so a
    training process writing one file per episode grew by 2,000 threads and 440 MB per
    1,000 episodes. ``rr.init`` sweeps such streams with
    ``flush_and_cleanup_orphaned_recordings``; these files are written without
    ``rr.init`` (no global stream), so the sweep is done here, once the last reference
    to the stream is gone. An embedded ``blueprint`` is logged into a stream of its own,
    which the sweep does not reach: ``rr.save(default_blueprint=...)`` makes one per
    file and never disconnects it (two threads per evaluation file, a few hundred per
    run), so :func:`_blueprint_stream` makes and disconnects it here.
    """
    rec = rr.RecordingStream(APP_ID, recording_id=recording_id, send_properties=False)
    # Every row is placed on the episode's own `step` and `sim_time` timelines; Rerun's
    # automatic wall-clock `log_time` and `log_tick` would make equal episodes differ.
    rr.set_log_time_enabled(False, recording=rec)
    rr.set_log_tick_enabled(False, recording=rec)
    try:
        with contextlib.ExitStack() as blueprint_scope:
            storage = None
            if blueprint is not None:
                stream = blueprint_scope.enter_context(_blueprint_stream(blueprint))
                storage = stream.memory_recording().storage
            # rr.RecordingStream.save, with the blueprint's stream released (above)
            rerun_bindings.save(
                path=str(path),
                default_blueprint=storage,
                recording=rec.to_native(),
                write_footer=True,
            )
        fill(rec)
        rec.flush()
    finally:
        rec.disconnect()
        del rec  # the stream is now orphaned, and the sweep frees it
        rerun_bindings.flush_and_cleanup_orphaned_recordings()


@contextlib.contextmanager
def _blueprint_stream(blueprint: rrb.Blueprint) -> Iterator[rr.RecordingStream]:
    """Yield a blueprint stream holding ``blueprint``; disconnect it on leaving.

    This is what ``rr.save(default_blueprint=...)`` (through ``create_in_memory_blueprint``)
    and ``rrb.Blueprint.save`` build, but they never disconnect it, so each call leaves
    two threads behind (``tests/test_recording.py``). Leave the block only once the
    file has taken the blueprint: a stream disconnected before ``rerun_bindings.save``
    leaves the file without it. A memory store made from the stream is drained by the
    file it goes to, so each file needs its own stream.
    """
    stream = rr.RecordingStream._from_native(
        rerun_bindings.new_blueprint(
            application_id=APP_ID,
            make_default=False,
            make_thread_default=False,
            default_enabled=True,
        )
    )
    try:
        stream.set_time("blueprint", sequence=0)
        blueprint._log_to_stream(stream)
        yield stream
    finally:
        stream.flush()
        stream.disconnect()


def _log_episode(rec: rr.RecordingStream, log: EpisodeLog) -> None:
    """Log every entity of the module docstring's table for ``log`` into ``rec``."""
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
    _send_boxes(rec, EGO_ENTITY, index, ego, [1] * len(ego), EGO_RGBA)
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

    if any(f.bev is not None for f in frames):
        rec.log(BEV_COMPOSITE_ENTITY, bev_annotation(), static=True)
    for f in frames:
        if f.bev is not None:
            rec.set_time("step", sequence=f.step)
            rec.set_time("sim_time", duration=f.time_s)
            rec.log(BEV_ENTITY, rr.Tensor(f.bev, dim_names=["channel", "row", "col"]))
            rec.log(BEV_COMPOSITE_ENTITY, rr.SegmentationImage(bev_composite(f.bev)))


def _bev_rows(chunk: Any) -> list[tuple[int, Any, np.ndarray]]:
    """The ``(step, sim_time, bev)`` rows of a ``/bev`` chunk read back from a file."""
    batch = chunk.to_record_batch()
    rows = zip(
        batch.column("step").to_pylist(),
        batch.column("sim_time").to_pylist(),
        batch.column("Tensor:data").to_pylist(),
        strict=True,
    )
    return [
        (step, t, np.asarray(d["buffer"], dtype=np.uint8).reshape(d["shape"]))
        for step, t, (d,) in rows
    ]


def resave_rrd(src: str | Path, dst: str | Path) -> None:
    """Write ``src``'s recording to ``dst`` with the current default blueprint embedded,
    adding the BEV composite if ``src`` (recorded before it existed) lacks it.

    For files whose embedded blueprint is older than :func:`default_blueprint`: opening
    such a file together with a new ``.rbl`` leaves it to chance which one the viewer
    shows (both arrive at once), while a file holding one blueprint opens with it.
    """
    from rerun.chunk import RrdReader

    reader = RrdReader(str(src))
    store = reader.recordings()[0]
    chunks = list(reader.stream(store=store))
    _write_file(dst, store.recording_id, default_blueprint(), lambda rec: _resend(rec, chunks))


def _resend(rec: rr.RecordingStream, chunks: list[Any]) -> None:
    """Send ``chunks`` (read from a file) into ``rec``, with a BEV composite if they lack one."""
    rec.send_chunks(chunks)
    if not any(str(c.entity_path) == f"/{BEV_COMPOSITE_ENTITY}" for c in chunks):
        bev_chunks = [c for c in chunks if str(c.entity_path) == f"/{BEV_ENTITY}"]
        bev = [row for c in bev_chunks for row in _bev_rows(c)]
        if bev:
            rec.log(BEV_COMPOSITE_ENTITY, bev_annotation(), static=True)
        for step, sim_time, img in bev:
            rec.set_time("step", sequence=step)
            rec.set_time("sim_time", duration=sim_time)
            rec.log(BEV_COMPOSITE_ENTITY, rr.SegmentationImage(bev_composite(img)))
