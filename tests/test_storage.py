"""Run storage at a URI (taec.storage): checkpoints published atomically, recordings
mirrored file by file, on pyarrow's local filesystem (``file://``)."""

from __future__ import annotations

from pathlib import Path

import pytest

from taec.storage import CheckpointMirror, DirMirror, fetch_file, is_uri, remove_uri


def _tree(root: Path) -> dict[str, bytes]:
    return {str(p.relative_to(root)): p.read_bytes() for p in root.rglob("*") if p.is_file()}


def _write(root: Path, files: dict[str, bytes]) -> None:
    for rel, data in files.items():
        (root / rel).parent.mkdir(parents=True, exist_ok=True)
        (root / rel).write_bytes(data)


def test_a_checkpoint_round_trips_and_only_the_latest_is_kept(tmp_path: Path) -> None:
    uri = f"file://{tmp_path}/store/train/highway/taec/seed0"
    a = CheckpointMirror(tmp_path / "node_a/ckpt", uri)
    assert not a.pull()  # nothing published yet
    first = {"model.zip": b"m1", "buffer/actions.npy": b"a1", "state.json": b"{1}"}
    _write(a.local, first)
    a.push()
    second = {"model.zip": b"m2", "buffer/actions.npy": b"a2", "state.json": b"{2}"}
    _write(a.local, second)
    a.push()
    b = CheckpointMirror(tmp_path / "node_b/ckpt", uri)  # another node, another disk
    assert b.pull() and _tree(b.local) == second
    store = tmp_path / "store/train/highway/taec/seed0"
    assert sorted(p.name for p in store.iterdir()) == ["c2", "latest.json"]


def test_a_publication_cut_short_leaves_the_previous_checkpoint_in_force(tmp_path: Path) -> None:
    uri = f"file://{tmp_path}/store/ck"
    a = CheckpointMirror(tmp_path / "a", uri)
    _write(a.local, {"model.zip": b"old", "state.json": b"old"})
    a.push()
    # a worker killed while uploading c2: some files there, latest.json not yet moved on
    _write(tmp_path / "store/ck/c2", {"model.zip": b"new, half"})
    b = CheckpointMirror(tmp_path / "b", uri)
    assert b.pull() and _tree(b.local) == {"model.zip": b"old", "state.json": b"old"}


def test_recordings_mirror_uploads_changes_and_drops_what_is_gone(tmp_path: Path) -> None:
    uri = f"file://{tmp_path}/store/rec"
    m = DirMirror(tmp_path / "local", uri)
    _write(m.local, {"a.mcap": b"aaaa", "b.rrd": b"bb", "index.parquet": b"i1"})
    m.push()
    (m.local / "b.rrd").unlink()  # dropped by a resume: recorded after the checkpoint
    _write(m.local, {"c.mcap": b"ccc", "index.parquet": b"i2"})  # same size, new content
    m.push()
    assert _tree(tmp_path / "store/rec") == {
        "a.mcap": b"aaaa",
        "c.mcap": b"ccc",
        "index.parquet": b"i2",
    }
    other = DirMirror(tmp_path / "other", uri)
    other.pull()
    assert _tree(other.local) == _tree(m.local)
    fetch_file(m.uri_of(m.local / "c.mcap"), tmp_path / "fetched.mcap")
    assert (tmp_path / "fetched.mcap").read_bytes() == b"ccc"
    remove_uri(uri)
    assert not (tmp_path / "store/rec").exists()
    remove_uri(uri)  # twice: nothing to do


@pytest.mark.parametrize(
    ("where", "uri"),
    [("file:///shared/taec", True), ("s3://bucket/p", True), ("/work/data", False)],
)
def test_uris_are_told_from_paths(where: str, uri: bool) -> None:
    assert is_uri(where) is uri
