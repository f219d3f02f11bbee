"""Opening a rollout shows the drive: the blueprint, the BEV composite, the web viewer."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time
import urllib.request
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import rerun.blueprint as rrb

from taec.envs.bev import ROAD, ROUTE
from taec.envs.reward import StepSignals, reward_terms
from taec.params import RewardParams
from taec.recording import cli
from taec.recording.episode import EpisodeLog, StepRecord
from taec.recording.rerun import (
    BEV_CLASSES,
    BEV_COMPOSITE_ENTITY,
    EGO_ENTITY,
    bev_composite,
    write_blueprint,
)
from taec.recording.scene import RoadLines
from taec.recording.verify import read_blueprint, read_rrd, rerun_executable
from tests.helpers import REPO

TABS = rrb.components.ContainerKind.Tabs.value
HORIZONTAL = rrb.components.ContainerKind.Horizontal.value


# the real reward's terms, so that the Foxglove layout's plots are checked against them
TERMS = reward_terms(StepSignals(1.0, 0.0, 4.0, 10.0, 15.0, 0.0, 0.0, None), RewardParams())


def _frame(step: int, bev: bool) -> StepRecord:
    """A straight drive at 10 m/s along +x, one other car 12 m ahead; a plan at step 1."""
    x = float(step)
    img = np.zeros((5, 8, 8), dtype=np.uint8)
    img[0, :, 2:6], img[0, :, 3:5], img[2, 1:3, 4] = ROAD, ROUTE, 255
    plan = np.array([[x - 1.0, 0.0, 0.0, 10.0], [x + 9.0, 0.0, 0.0, 10.0]])
    return StepRecord(
        step=step,
        time_s=0.1 * step,
        ego=np.array([x, 0.0, 0.0, 5.0, 2.0]),
        speed_mps=10.0,
        others=np.array([[x + 12.0, 4.0, 0.0, 5.0, 2.0]]),
        accel_mps2=0.0,
        steer_rad=0.0,
        reward=0.1,
        reward_terms=dict(TERMS),
        bev=img if bev else None,
        plan=plan if step == 1 else None,
    )


def _synthetic_log() -> EpisodeLog:
    """Six steps of :func:`_frame`, the BEV every other step."""
    line = np.column_stack([np.linspace(-10, 60, 36), np.zeros(36)])
    road = RoadLines(centres=[line], edges=[line + [0, 2], line - [0, 2]], route=line)
    meta = {"scenario": "highway", "method": "taec", "seed": 0, "kind": "eval", "iteration": 0}
    log = EpisodeLog("eval-it0000000-seed1", meta, road, _frame(0, True), 0.1)
    log.steps = [_frame(k, k % 2 == 0) for k in range(1, 7)]
    log.outcome = {"termination": "timeout", "success": False, "road_completion": 0.1}
    log.outcome |= {"return": 0.6, "steps": 6}
    return log


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, str]:
    """A run's recordings directory with one short synthetic evaluation episode."""
    from taec.recording.writer import RecordingWriter

    log = _synthetic_log()
    out = tmp_path_factory.mktemp("viewer") / "recordings"
    writer = RecordingWriter(out)
    writer(log)
    writer.flush_index()
    return out, log.episode_id


def _views(bp: dict[str, dict[str, Any]]) -> dict[str, dict[str, Any]]:
    """Views of a read-back blueprint by display name, each with its ``id`` added."""
    out = {}
    for entity, comps in bp.items():
        if "ViewBlueprint:display_name" in comps:
            out[comps["ViewBlueprint:display_name"]] = {**comps, "id": entity.lstrip("/")}
    return out


def _check_blueprint(bp: dict[str, dict[str, Any]]) -> None:
    views = _views(bp)
    follow, whole = views["follow ego"], views["whole road"]
    assert (
        follow["ViewBlueprint:class_identifier"] == "3D" == whole["ViewBlueprint:class_identifier"]
    )
    assert follow["ViewBlueprint:space_origin"] == "world" == whole["ViewBlueprint:space_origin"]
    eye = bp[f"/{follow['id']}/EyeControls3D"]
    assert eye["EyeControls3D:tracking_entity"] == EGO_ENTITY
    offset = np.subtract(eye["EyeControls3D:position"], eye["EyeControls3D:look_target"])
    # top-down: above the ego, within 10 degrees of vertical, 20-80 m up (a car is visible)
    assert 20.0 <= offset[2] <= 80.0 and np.hypot(*offset[:2]) < offset[2] * np.tan(0.175)
    assert f"/{whole['id']}/EyeControls3D" not in bp  # the overview frames the whole road
    composite, raw = views["BEV (5 channels)"], views["BEV raw channels"]
    assert composite["ViewBlueprint:class_identifier"] == "2D"
    assert composite["ViewBlueprint:space_origin"] == BEV_COMPOSITE_ENTITY
    assert raw["ViewBlueprint:class_identifier"] == "Tensor"
    tabs = {
        tuple(c["ContainerBlueprint:contents"]): c["ContainerBlueprint:active_tab"]
        for c in bp.values()
        if c.get("ContainerBlueprint:container_kind") == TABS
    }
    # the scene and the BEV are tab pairs opening on the follow view and the composite
    assert tabs == {
        (follow["id"], whole["id"]): follow["id"],
        (composite["id"], raw["id"]): composite["id"],
    }
    for name in ("speed [m/s]", "controls", "reward"):
        assert views[name]["ViewBlueprint:class_identifier"] == "TimeSeries"


def test_blueprint_follows_the_ego_with_overview_and_bev_tabs(tmp_path: Path) -> None:
    path = tmp_path / "taec.rbl"
    write_blueprint(path)
    _check_blueprint(read_blueprint(path))


def test_evaluation_file_embeds_it_and_logs_the_composite(run_dir) -> None:
    out, episode = run_dir
    _check_blueprint(read_blueprint(out / f"{episode}.rrd"))
    r = read_rrd(out / f"{episode}.rrd")
    # one composite per BEV row (steps 0, 2, 4, 6), plus the static annotation context
    assert r.rows["/bev"] == 4 and r.steps[f"/{BEV_COMPOSITE_ENTITY}"] == {0, 2, 4, 6}
    assert r.rows[f"/{BEV_COMPOSITE_ENTITY}"] == 5


def test_bev_composite_paints_every_channel_in_class_order() -> None:
    bev = np.zeros((5, 2, 4), dtype=np.uint8)
    bev[0, 0, :] = ROAD
    bev[0, 1, :] = ROUTE
    bev[4, :, 1] = bev[3, :, 2] = bev[2, :, 3] = 255  # vehicles at t-2, t-1, t
    bev[1, 1, 1:] = 255  # the ego history under vehicles at t, over their past
    ids = {label: i for i, label, _ in BEV_CLASSES}
    got = bev_composite(bev)
    assert got.dtype == np.uint8 and got.shape == (2, 4)
    assert list(got[0]) == [ids[k] for k in ("road", "vehicles t-2", "vehicles t-1", "vehicles t")]
    assert list(got[1]) == [ids[k] for k in ("route", "ego history", "ego history", "vehicles t")]
    assert bev_composite(np.zeros((5, 3, 3), np.uint8)).max() == ids["off-road"] == 0


def test_serve_command_binds_localhost_with_both_ports() -> None:
    cmd = cli.serve_command(["a.rrd", "b.rbl"], web_port=1234, grpc_port=5678)
    assert Path(cmd[0]).name == "rerun"
    assert cmd[1:] == [
        "--serve-web",
        "--bind",
        "127.0.0.1",
        "--web-viewer-port",
        "1234",
        "--port",
        "5678",
        "a.rrd",
        "b.rbl",
    ]
    assert cli.viewer_url(1234, 5678) == (
        "http://127.0.0.1:1234/?url=rerun%2Bhttp%3A%2F%2F127.0.0.1%3A5678%2Fproxy"
    )


def _free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _answers(url: str) -> bool:
    try:
        with urllib.request.urlopen(url, timeout=1) as resp:
            return bool(resp.status == 200)
    except OSError:
        return False


def _children(pid: int) -> list[int]:
    """``pid``'s descendants (from /proc), children first."""
    kids: list[int] = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid:
            kids.append(int(stat.parent.name))
    return kids + [g for k in kids for g in _children(k)]


def _alive(pid: int) -> bool:
    """Whether ``pid`` runs (a zombie, exited but not yet reaped, does not)."""
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


def test_open_web_run_serves_the_episode_and_stops_on_ctrl_c(run_dir) -> None:
    out, episode = run_dir
    web, grpc = _free_port(), _free_port()
    argv = ["open", "--web", "--run", episode, str(out.parent)]
    argv += ["--web-port", str(web), "--grpc-port", str(grpc)]
    # Started as a background job of a script would be (`cmd &`): SIGINT ignored, which
    # the viewer would inherit; the CLI must still stop it at the first SIGINT.
    proc = subprocess.Popen(
        [sys.executable, "-m", "taec.recording", *argv],
        cwd=REPO,
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        text=True,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_IGN),
    )
    viewer: list[int] = []
    try:
        assert proc.stdout is not None
        line = proc.stdout.readline()
        url = re.search(r"http://\S+", line)
        assert url and url.group(0) == cli.viewer_url(web, grpc), line
        end = time.monotonic() + 10.0
        while not _answers(f"http://127.0.0.1:{web}/") and time.monotonic() < end:
            time.sleep(0.2)
        assert _answers(url.group(0))
        viewer = _children(proc.pid)
        assert viewer  # the launcher, and the binary below it
        proc.send_signal(signal.SIGINT)  # to the CLI only: it must stop the viewer itself
        start = time.monotonic()
        assert proc.wait(timeout=60) == 0
        # by SIGINT, not by the SIGTERM that follows it after 10 s
        assert time.monotonic() - start < cli.STOP_GRACE_S
        assert not _answers(f"http://127.0.0.1:{web}/")  # the viewer is gone too
        time.sleep(0.5)
        assert not [pid for pid in viewer if _alive(pid)], "a viewer process was left"
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        for pid in viewer:  # never leave a server behind, whatever failed
            if _alive(pid):
                os.kill(pid, signal.SIGKILL)


def test_open_run_needs_web(run_dir, capsys) -> None:
    out, episode = run_dir
    assert cli.main(["open", "--run", episode, str(out.parent)]) == 2
    assert "--web" in capsys.readouterr().err


def test_open_run_files_training_with_the_runs_blueprint_old_files_resaved(
    run_dir, tmp_path: Path
) -> None:
    import pandas as pd

    from taec.recording.rerun import write_rrd

    out, episode = run_dir
    row = pd.Series({"dir": str(out), "rrd": f"{episode}.rrd", "kind": "train"})
    assert cli._episode_files(row, tmp_path) == [out / f"{episode}.rrd", out / "taec.rbl"]
    row["kind"] = "eval"  # embeds the current blueprint: opened as it is
    assert cli._episode_files(row, tmp_path) == [out / f"{episode}.rrd"]
    # a file without it (as recorded before this blueprint) is re-saved with it
    from taec.recording.verify import rrd_content

    old = tmp_path / "old"
    old.mkdir()
    write_rrd(_synthetic_log(), tmp_path / "new.rrd", embed_blueprint=False)
    drop = ["rrd", "filter", "--drop-entity", f"/{BEV_COMPOSITE_ENTITY}", str(tmp_path / "new.rrd")]
    subprocess.run([str(rerun_executable()), *drop, "-o", str(old / "ep.rrd")], check=True)
    assert f"/{BEV_COMPOSITE_ENTITY}" not in read_rrd(old / "ep.rrd").rows
    row = pd.Series({"dir": str(old), "rrd": "ep.rrd", "kind": "eval"})
    (resaved,) = cli._episode_files(row, tmp_path)
    assert resaved.parent == tmp_path
    _check_blueprint(read_blueprint(resaved))
    # the same content as a file recorded today: the composite is added back
    assert rrd_content(resaved) == rrd_content(tmp_path / "new.rrd")


def _mosaic_leaves(node: Any) -> list[str]:
    if isinstance(node, str):
        return [node]
    assert set(node) >= {"first", "second", "direction"} and node["direction"] in ("row", "column")
    return _mosaic_leaves(node["first"]) + _mosaic_leaves(node["second"])


def _mcap_content(path: Path) -> tuple[set[str], dict[str, Any], set[str]]:
    """Topics, one decoded message per topic, and the child frames ``/tf`` names."""
    from mcap.reader import make_reader
    from mcap_protobuf.decoder import DecoderFactory

    from taec.recording.verify import _JsonDecoderFactory

    first: dict[str, Any] = {}
    frames: set[str] = set()
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory(), _JsonDecoderFactory()])
        for _, channel, _, msg in reader.iter_decoded_messages():
            first.setdefault(channel.topic, msg)
            if channel.topic == "/tf":
                frames.add(msg.child_frame_id)
    return set(first), first, frames


def _path_value(message: dict[str, Any], fields: list[str]) -> Any:
    for field in fields:
        message = message[field]
    return message


def test_foxglove_layout_panels_read_the_recorded_topics(run_dir) -> None:
    import json

    out, episode = run_dir
    layout = json.loads(cli.FOXGLOVE_LAYOUT.read_text())
    assert set(layout) == {"configById", "globalVariables", "userNodes", "playbackConfig", "layout"}
    configs = layout["configById"]
    leaves = _mosaic_leaves(layout["layout"])
    assert sorted(leaves) == sorted(configs)  # every panel placed once, none without config
    kinds = sorted(panel.split("!")[0] for panel in configs)
    assert kinds == ["3D"] + ["Image"] * 5 + ["Plot"] * 3
    topics, first, frames = _mcap_content(out / f"{episode}.mcap")
    scene = configs["3D!taec"]
    assert scene["followTf"] in frames and scene["followMode"] == "follow-position"
    assert scene["cameraState"]["perspective"] is False  # Foxglove's 2-D mode: top-down
    assert set(scene["topics"]) == {"/road", "/scene", "/plan"} <= topics
    images = [c["imageMode"]["imageTopic"] for k, c in configs.items() if k.startswith("Image!")]
    assert images == [f"/bev/ch{k}" for k in range(5)] and set(images) <= topics
    plotted = set()
    for key, conf in configs.items():
        if not key.startswith("Plot!"):
            continue
        for path in conf["paths"]:
            plotted.add(path["value"])
            topic, *fields = path["value"].split(".")
            assert topic in topics, path
            value = _path_value(first[topic], fields)
            assert isinstance(value, float | int), path
            assert path["timestampMethod"] == "receiveTime" and path["enabled"]
    expected = {"/ego.speed_mps", "/ego.accel_mps2", "/ego.steer_rad", "/reward.total"}
    assert plotted == expected | {f"/reward.terms.{t}" for t in TERMS}
