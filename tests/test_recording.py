"""Recordings: both formats read back whole, counts match the steps, bad files are caught."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import torch
from rerun.chunk import RrdReader

from taec.envs.scenarios import make_scenario
from taec.methods.agents import method_env
from taec.params import Params
from taec.recording import cli
from taec.recording.episode import EpisodeLog
from taec.recording.index import read_index
from taec.recording.scene import to_display
from taec.recording.session import RunRecordings
from taec.recording.verify import RecordingError, read_mcap, read_rrd, rrd_verify_cli
from taec.recording.writer import RecordingWriter
from taec.vae.model import SkillVAE, VaeConfig
from tests.helpers import tiny_dict

META = {"scenario": "highway", "method": "taec", "seed": 3, "params_hash": "abc123"}


TRUTH: list[dict[str, np.ndarray]] = []
"""What the simulator held after each step of the ``recorded`` episodes, read straight
from highway-env (not through the recorder's snapshot): the action the scenario got
([-1, 1] x 2), the ego's x, y, heading and every other vehicle's x, y, heading."""


def _capture_truth(scenario) -> None:  # type: ignore[no-untyped-def]
    step = scenario.step

    def recording_step(action):  # type: ignore[no-untyped-def]
        out = step(action)
        road, ego = scenario.inner.road, scenario.ego
        TRUTH.append(
            {
                "action": np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0),
                "ego": np.array([*ego.position, ego.heading]),
                "others": np.array(
                    [[*v.position, v.heading] for v in road.vehicles if v is not ego]
                ).reshape(-1, 3),
            }
        )
        return out

    scenario.step = recording_step


@pytest.fixture(scope="module")
def recorded(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, list[EpisodeLog]]:
    """Two evaluation episodes of taec on highway (random decoder), BEV every 3 steps."""
    d = tiny_dict()
    d["recording"] = {"bev_every_steps": 3, "scene_radius_m": 40.0}
    params = Params.model_validate(d)
    torch.manual_seed(0)
    vae = SkillVAE(VaeConfig.from_params(params, 10, 5))
    out = tmp_path_factory.mktemp("rec") / "recordings"
    recs = RunRecordings(out, params.recording, META)
    logs: list[EpisodeLog] = []
    writer = recs.writer
    recs.writer = lambda log: (logs.append(log), writer(log))  # type: ignore[assignment]
    recs.bind(lambda: 40)
    scenario = make_scenario("highway", params)
    _capture_truth(scenario)
    env = method_env("taec", recs.wrap_eval(scenario), vae, params)
    rng = np.random.default_rng(0)
    for seed in (1_000_000, 1_000_001):
        env.reset(seed=seed)
        while True:
            *_, term, trunc, _ = env.step(rng.uniform(-0.5, 0.5, 5))
            if term or trunc:
                break
    env.close()
    recs.writer = writer
    recs.writer.flush_index()
    return out, logs


def test_mcap_reads_back_with_one_box_per_vehicle_each_step(recorded) -> None:
    out, logs = recorded
    for log in logs:
        m = read_mcap(out / f"{log.episode_id}.mcap")
        n = len(log.frames)
        assert n == log.outcome["steps"] + 1 > 1
        for topic in ("/scene", "/tf", "/ego", "/reward"):
            assert m.messages[topic] == n, topic
        assert m.messages["/road"] == 1
        assert m.vehicles_per_step == [1 + len(f.others) for f in log.frames]
        decisions = sum(f.plan is not None for f in log.steps)
        assert m.messages["/plan"] == decisions == math.ceil(log.outcome["steps"] / 10)
        assert m.messages["/bev/ch0"] == m.messages["/bev/ch4"] == len(range(0, n, 3))
        assert m.schemas["/scene"] == "foxglove.SceneUpdate"
        assert m.schemas["/ego"] == "taec.EgoState"
        assert m.metadata["run"]["params_hash"] == "abc123"
        assert m.metadata["run"]["iteration"] == "40"
        assert m.metadata["run"]["episode_seed"] in ("1000000", "1000001")
        assert m.metadata["outcome"]["termination"] == str(log.outcome["termination"])


def test_rrd_reads_back_with_the_expected_entities_and_steps(recorded) -> None:
    out, logs = recorded
    for log in logs:
        path = out / f"{log.episode_id}.rrd"
        r = read_rrd(path)
        n = len(log.frames)
        assert r.recording_id == log.episode_id and r.application_id == "taec"
        for entity in ("/world/ego", "/world/vehicles", "/speed", "/controls/steering"):
            assert r.rows[entity] == n, entity
            assert r.steps[entity] == set(range(n)), entity
        assert r.rows["/world/road/edges"] == 1 and r.rows["/world/route"] == 1
        assert r.rows["/world/plan"] == sum(f.plan is not None for f in log.steps)
        assert r.rows["/bev"] == len(range(0, n, 3))
        assert r.properties["run"]["seed"] == 3
        assert r.properties["outcome"]["steps"] == log.outcome["steps"]
        assert "1 file verified without error" in rrd_verify_cli(path)
        assert len(RrdReader(str(path)).blueprints()) == 1  # evaluation files embed it


def test_recorded_controls_and_boxes_equal_what_the_simulator_executed(recorded) -> None:
    _, logs = recorded
    steps = [f for log in logs for f in log.steps]
    assert len(steps) == len(TRUTH) > 20
    for f, truth in zip(steps, TRUTH, strict=True):
        # the controls: the action the scenario executed, in the vehicle's units
        # (ContinuousAction maps [-1, 1] linearly onto +-5 m/s^2 and +-pi/4)
        assert f.accel_mps2 == pytest.approx(5.0 * truth["action"][0], abs=1e-9)
        assert f.steer_rad == pytest.approx(math.pi / 4 * truth["action"][1], abs=1e-9)
        np.testing.assert_allclose(f.ego[:3], truth["ego"], atol=1e-9)
        # the boxes: every vehicle of the road within 40 m, no other
        near = truth["others"][np.hypot(*(truth["others"][:, :2] - truth["ego"][:2]).T) <= 40.0]
        got = f.others[:, :3]
        assert len(got) == len(near)
        key = np.lexsort(near[:, :2].T[::-1])
        np.testing.assert_allclose(got[np.lexsort(got[:, :2].T[::-1])], near[key], atol=1e-9)
    assert any(abs(f.steer_rad) > 1e-3 for f in steps)  # the test sees real steering


def test_recorded_boxes_and_controls_are_the_simulated_ones(recorded) -> None:
    _, logs = recorded
    log = logs[0]
    first = log.steps[0]
    # controls come from the ego's executed action, within the vehicle limits
    assert all(
        abs(f.accel_mps2) <= 5.0 + 1e-9 and abs(f.steer_rad) <= math.pi / 4 + 1e-9
        for f in log.steps
    )
    # the trajectory is continuous: no step moves the ego more than v_max * dt (+ slack)
    xy = np.stack([f.ego[:2] for f in log.frames])
    assert np.all(np.linalg.norm(np.diff(xy, axis=0), axis=1) <= 15.0 * 0.1 + 1e-6)
    assert first.step == 1 and log.initial.step == 0
    # each decoded skill starts where the ego was when it was decided (drawn in place)
    frames = log.frames
    for f in log.steps:
        if f.plan is not None:
            before = frames[f.step - 1]
            np.testing.assert_allclose(f.plan[0, :3], before.ego[:3], atol=1e-6)
    # other vehicles: exactly those within scene_radius_m (40 m here) of the ego
    for f in log.frames:
        assert np.all(np.hypot(*(f.others[:, :2] - f.ego[:2]).T) <= 40.0)
    assert any(len(f.others) for f in log.frames)
    assert log.road.route.shape[1] == 2 and len(log.road.edges) >= 2 * len(log.road.centres)


def test_display_frame_matches_highway_env_screen() -> None:
    # highway-env draws +y down: a car at +y with heading 0 is on the ego's right on
    # screen. In the display frame (y up) it must be below (negative Y), i.e. still right.
    xy, yaw = to_display(np.array([[10.0, 4.0]]), np.array([0.3]))
    np.testing.assert_allclose(xy, [[10.0, -4.0]])
    np.testing.assert_allclose(yaw, [-0.3])  # clockwise on screen stays clockwise


def test_truncated_files_are_detected(recorded, tmp_path: Path) -> None:
    out, logs = recorded
    for suffix, reader in ((".mcap", read_mcap), (".rrd", read_rrd)):
        data = (out / f"{logs[0].episode_id}{suffix}").read_bytes()
        for cut in (len(data) // 2, len(data) - 1):
            bad = tmp_path / f"cut{cut}{suffix}"
            bad.write_bytes(data[:cut])
            with pytest.raises(RecordingError):
                reader(bad)
    bad = tmp_path / "half.rrd"
    data = (out / f"{logs[0].episode_id}.rrd").read_bytes()
    bad.write_bytes(data[: len(data) // 2])
    with pytest.raises(RecordingError):
        rrd_verify_cli(bad)


def test_a_failed_write_leaves_no_file(recorded, tmp_path: Path, monkeypatch) -> None:
    _, logs = recorded

    def boom(log, path, **kwargs) -> None:
        Path(path).write_bytes(b"half")
        raise RuntimeError("disk full")

    monkeypatch.setattr("taec.recording.writer.write_rrd", boom)
    w = RecordingWriter(tmp_path / "r")
    with pytest.raises(RuntimeError, match="disk full"):
        w(logs[0])
    leftovers = sorted(p.name for p in (tmp_path / "r").iterdir())
    # the complete .mcap and the run's blueprint; no .rrd, no temp file
    assert leftovers == [f"{logs[0].episode_id}.mcap", "taec.rbl"]


def test_resumed_writer_keeps_only_what_its_checkpoint_indexed(recorded, tmp_path: Path) -> None:
    _, logs = recorded
    w = RecordingWriter(tmp_path / "r")
    early, late = logs
    early.meta["iteration"], late.meta["iteration"] = 20, 40
    w(early)
    w.flush_index()
    w(late)  # written after the checkpoint's index: a killed segment's episode
    w2 = RecordingWriter(tmp_path / "r", keep_until_iteration=20)
    assert [r["episode_id"] for r in w2.rows] == [early.episode_id]
    assert sorted(p.name for p in (tmp_path / "r").iterdir()) == sorted(
        ["index.parquet", "taec.rbl", f"{early.episode_id}.mcap", f"{early.episode_id}.rrd"]
    )
    early.meta["iteration"] = late.meta["iteration"] = 40


def test_cli_lists_opens_and_verifies(recorded, capsys) -> None:
    out, logs = recorded
    index = read_index(out.parent)
    assert len(index) == 2 and set(index["kind"]) == {"eval"}
    assert list(index["steps"]) == [log.outcome["steps"] for log in logs]
    assert cli.main(["list", str(out.parent)]) == 0
    assert logs[0].episode_id in capsys.readouterr().out
    end = str(logs[0].outcome["termination"])
    assert cli.main(["list", str(out.parent), "--termination", end, "--last-eval"]) == 0
    assert cli.main(["list", str(out.parent), "--kind", "train"]) == 1
    capsys.readouterr()
    assert cli.main(["open", logs[0].episode_id, str(out.parent), "--web"]) == 0
    cmd = capsys.readouterr().out.strip()
    assert cmd.startswith("rerun --serve-web --bind 127.0.0.1 ") and cmd.endswith(".rrd")
    assert Path(cmd.split()[-1]).exists()
    assert cli.main(["verify", str(out.parent)]) == 0
    assert "2 of 2 episode(s) verified" in capsys.readouterr().out
    assert cli.main(["list", str(out.parent / "nowhere")]) == 2


def test_two_writes_of_an_episode_agree_in_content(recorded, tmp_path: Path) -> None:
    # Issue 17: .rrd files of identical runs differed everywhere, wall-clock log_time
    # included. MCAP is byte-identical; .rrd agrees in every value but Rerun's row ids.
    from taec.recording.verify import rrd_content
    from taec.recording.writer import write_episode

    _, logs = recorded
    a, b = tmp_path / "a", tmp_path / "b"
    a.mkdir()
    b.mkdir()
    fa, fb = write_episode(logs[0], a), write_episode(logs[0], b)
    assert (a / fa["mcap"][0]).read_bytes() == (b / fb["mcap"][0]).read_bytes()
    ca, cb = rrd_content(a / fa["rrd"][0]), rrd_content(b / fb["rrd"][0])
    assert ca == cb and len(ca) > 10
    assert not any("log_time" in cols or "log_tick" in cols for _, cols in ca)


def _reads_without_crcs(path: Path) -> bool:
    """Whether the mcap library reads and decodes every message of ``path`` when it does
    not check CRCs (what a flipped byte the CRC alone can reveal looks like)."""
    from mcap.reader import make_reader
    from mcap_protobuf.decoder import DecoderFactory

    try:
        with open(path, "rb") as f:
            reader = make_reader(f, validate_crcs=False, decoder_factories=[DecoderFactory()])
            for schema, _, _, _ in reader.iter_decoded_messages():
                if schema is None:
                    return False
    except Exception:
        return False
    return True


def test_a_flipped_byte_inside_a_chunk_is_detected(recorded, tmp_path: Path) -> None:
    # issue 20, planted bug 4 (reading without CRC validation): find a byte in the
    # chunk records whose flip every reader that skips CRCs accepts, and require the error
    from mcap.reader import make_reader

    out, logs = recorded
    src = out / f"{logs[0].episode_id}.mcap"
    data = src.read_bytes()
    with open(src, "rb") as f:
        chunks = [c for c in make_reader(f).get_summary().chunk_indexes]  # type: ignore[union-attr]
    start = chunks[len(chunks) // 2].chunk_start_offset
    bad = tmp_path / "flipped.mcap"
    for pos in range(start + 64, start + 4096, 7):
        flipped = bytearray(data)
        flipped[pos] ^= 0x01
        bad.write_bytes(bytes(flipped))
        if _reads_without_crcs(bad):
            break
    else:
        pytest.fail("no byte in the chunk flips silently: nothing here for the CRC to catch")
    with pytest.raises(RecordingError, match="unreadable MCAP"):
        read_mcap(bad)


def test_writing_episodes_leaves_no_rerun_threads_behind(recorded, tmp_path: Path) -> None:
    # rerun#2116: every RecordingStream made from Python kept two threads and ~0.4 MB
    # after disconnect(); a training run writing one .rrd per episode grew without bound
    import psutil

    from taec.recording.rerun import resave_rrd, write_blueprint, write_rrd
    from taec.recording.verify import read_blueprint

    _, logs = recorded
    me = psutil.Process()
    write_rrd(logs[0], tmp_path / "warm.rrd", embed_blueprint=False)  # Rerun's one-off threads
    write_rrd(logs[0], tmp_path / "warm_eval.rrd")  # ... and its blueprint's
    before = me.num_threads()
    for i in range(10):  # as training episodes are written: their files carry no blueprint
        write_rrd(logs[i % 2], tmp_path / f"{i}.rrd", embed_blueprint=False)
    assert me.num_threads() <= before, (before, me.num_threads())  # it was before + 20
    # nor do files that embed the blueprint, whose own stream rr.save never disconnects
    for i in range(5):
        write_rrd(logs[0], tmp_path / f"eval{i}.rrd")
    resave_rrd(tmp_path / "0.rrd", tmp_path / "resaved.rrd")
    write_blueprint(tmp_path / "taec.rbl")  # a run's blueprint file
    # it was before + 14: two threads per file
    assert me.num_threads() <= before, (before, me.num_threads())
    assert read_blueprint(tmp_path / "taec.rbl")  # whole: it opens as a blueprint
    assert len(RrdReader(str(tmp_path / "eval4.rrd")).blueprints()) == 1
    assert len(RrdReader(str(tmp_path / "resaved.rrd")).blueprints()) == 1
    # and the files are whole: each holds its episode, the resaved one all of its source
    written, resaved = read_rrd(tmp_path / "9.rrd"), read_rrd(tmp_path / "resaved.rrd")
    assert written.recording_id == logs[1].episode_id
    assert written.steps["/world/ego"] == set(range(len(logs[1].frames)))
    assert read_rrd(tmp_path / "0.rrd").rows == resaved.rows
