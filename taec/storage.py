"""Run storage that any node can reach: a training run's checkpoint and recordings at a URI.

With ``train.storage`` set (``file:///shared/taec`` on a mount every node has, or an
object store: ``s3://bucket/prefix``, ``gs://...``; any filesystem ``pyarrow.fs``
opens, as Ray Train's ``storage_path``), a run works in a scratch directory on its own
node and mirrors it to the storage at every checkpoint. A seed retried on another node
pulls its checkpoint from there, and the driver fetches the run's large recordings from
there. Nothing is read from or written to the driver's disk by a worker.

pyarrow's filesystems are used, not hand-written transfer code; what is added here is
the atomic publication of a checkpoint: its files go to a new numbered directory, and
only then does ``latest.json`` name it (a one-object write), so a worker killed while
uploading leaves the previous checkpoint in force.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pyarrow.fs as pafs

__all__ = ["is_uri", "CheckpointMirror", "DirMirror", "fetch_file", "remove_uri"]


def is_uri(location: str) -> bool:
    """True for ``scheme://...`` (storage), False for a plain local path."""
    return "://" in location


def _open(uri: str) -> tuple[pafs.FileSystem, str]:
    fs, path = pafs.FileSystem.from_uri(uri)
    return fs, path.rstrip("/")


def _files(fs: pafs.FileSystem, root: str) -> dict[str, int]:
    """Relative path -> size of every file under ``root`` (empty when it is missing)."""
    if fs.get_file_info(root).type == pafs.FileType.NotFound:
        return {}
    infos = fs.get_file_info(pafs.FileSelector(root, recursive=True))
    return {
        i.path[len(root) + 1 :]: int(i.size or 0) for i in infos if i.type == pafs.FileType.File
    }


def _download(fs: pafs.FileSystem, root: str, local: Path) -> None:
    """Copy the tree at ``root`` into the (new, empty) directory ``local``."""
    local.mkdir(parents=True, exist_ok=True)
    pafs.copy_files(root, str(local), source_filesystem=fs, destination_filesystem=_LOCAL)


_LOCAL = pafs.LocalFileSystem()


class DirMirror:
    """A local directory of write-once files (recordings) and its copy at ``uri``.

    :meth:`push` uploads the files that are new or have changed size since the remote
    copy was listed, and removes remote files that are gone locally (a resumed run drops
    what its killed segment recorded after the checkpoint).
    """

    def __init__(self, local: Path, uri: str) -> None:
        self.local, self.uri = local, uri
        self.fs, self.root = _open(uri)

    def pull(self) -> None:
        """Replace the local directory with the remote copy (nothing when there is none)."""
        shutil.rmtree(self.local, ignore_errors=True)
        if self.fs.get_file_info(self.root).type != pafs.FileType.NotFound:
            _download(self.fs, self.root, self.local)

    def push(self) -> None:
        """Make the remote copy equal the local directory (changed files only)."""
        remote = _files(self.fs, self.root)
        here = {
            str(p.relative_to(self.local)): p.stat().st_size
            for p in sorted(self.local.rglob("*"))
            if p.is_file()
        }
        for rel, size in here.items():
            if remote.get(rel) != size or rel.endswith(".parquet"):  # the index is rewritten
                dest = f"{self.root}/{rel}"
                self.fs.create_dir(dest.rsplit("/", 1)[0], recursive=True)
                pafs.copy_files(
                    str(self.local / rel),
                    dest,
                    source_filesystem=_LOCAL,
                    destination_filesystem=self.fs,
                )
        for rel in remote.keys() - here.keys():
            self.fs.delete_file(f"{self.root}/{rel}")

    def uri_of(self, path: Path) -> str:
        """The storage URI of a local file of this mirror (after :meth:`push`)."""
        return f"{self.uri.rstrip('/')}/{path.relative_to(self.local)}"


class CheckpointMirror:
    """A local checkpoint directory published at ``uri`` atomically.

    Layout at ``uri``: ``c{k}/`` (the k-th published checkpoint's files) and
    ``latest.json`` (``{"published": k}``); older ``c*/`` are deleted after a publish.
    """

    def __init__(self, local: Path, uri: str) -> None:
        self.local, self.uri = local, uri
        self.fs, self.root = _open(uri)

    def _latest(self) -> int | None:
        try:
            with self.fs.open_input_stream(f"{self.root}/latest.json") as f:
                return int(json.loads(f.read())["published"])
        except (FileNotFoundError, OSError, ValueError, KeyError, TypeError):
            return None

    def pull(self) -> bool:
        """Replace the local checkpoint with the published one; False when there is none."""
        shutil.rmtree(self.local, ignore_errors=True)
        k = self._latest()
        if k is None:
            return False
        _download(self.fs, f"{self.root}/c{k}", self.local)
        return True

    def push(self) -> None:
        """Publish the local checkpoint: upload it as ``c{k+1}``, then point at it."""
        k = (self._latest() or 0) + 1
        dest = f"{self.root}/c{k}"
        self.fs.create_dir(dest, recursive=True)
        pafs.copy_files(
            str(self.local), dest, source_filesystem=_LOCAL, destination_filesystem=self.fs
        )
        with self.fs.open_output_stream(f"{self.root}/latest.json") as f:
            f.write(json.dumps({"published": k}).encode())
        older = {rel.split("/", 1)[0] for rel in _files(self.fs, self.root)} - {f"c{k}"}
        for top in sorted(older):
            if top.startswith("c") and top[1:].isdigit():
                self.fs.delete_dir(f"{self.root}/{top}")  # recursive


def fetch_file(uri: str, dest: Path) -> None:
    """Copy the file at storage ``uri`` to the local path ``dest``."""
    fs, path = _open(uri)
    pafs.copy_files(path, str(dest), source_filesystem=fs, destination_filesystem=_LOCAL)


def remove_uri(uri: str) -> None:
    """Delete the directory at storage ``uri`` and everything in it (missing: nothing)."""
    fs, path = _open(uri)
    if fs.get_file_info(path).type != pafs.FileType.NotFound:
        fs.delete_dir(path)
