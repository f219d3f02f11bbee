"""Training checkpoints: model, replay buffer, RNG states and the curve so far.

A checkpoint is a directory swapped in whole (:func:`taec.io.staged_dir`), so a kill
while writing leaves the previous checkpoint intact:

* ``model.zip``: SB3's own save (weights, optimisers, entropy coefficient, counters);
* ``buffer/*.npy``: the filled part of the replay buffer, one array per field (SAC);
* ``rng.pkl``: Python, NumPy, torch and action-space RNG states;
* ``state.json``: the fingerprint of what is being trained, iterations, env steps,
  wall and CPU time so far, who shared the machine so far, the learning curve so far, and
  which training episode each env is in (``at_episode_start``: the checkpoint was taken
  as one began, so a resume replays it exactly; see
  :class:`taec.methods.callbacks.EvalEveryIterations`).

A checkpoint whose fingerprint differs from the run asking for it (other params, other
decoder) is never resumed. One whose files are damaged (a model zip failing its CRC, a
truncated buffer array, an unreadable RNG file: a disk fault, since writes are atomic) is
not resumed either: :func:`resumable_state` sets it aside as ``<dir>.damaged`` (nothing
is deleted), says so on stderr, and the run starts over.
"""

from __future__ import annotations

import io
import json
import pickle
import random
import re
import shutil
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm

from taec.inputs import zip_damage
from taec.io import staged_dir, zip_with_fixed_times

__all__ = [
    "RunState",
    "save_checkpoint",
    "load_state",
    "checkpoint_damage",
    "resumable_state",
    "restore_buffer",
    "restore_rng",
    "remove_checkpoint",
]

_BUFFER_FIELDS = ("actions", "rewards", "dones", "timeouts")


@dataclass
class RunState:
    """Where a run stands: what it is, how far it got, and its curve so far."""

    fingerprint: str
    iterations: int = 0
    env_steps: int = 0
    wall_time_s: float = 0.0
    cpu_time_s: float | None = 0.0
    """The process CPU seconds so far (user + system, every thread), summed over resumed
    segments as ``wall_time_s`` is; None when the run resumed from a checkpoint written
    before CPU time was recorded (its CPU time so far is unknown)."""
    sharing: dict[str, float] = field(default_factory=dict)
    """Running sums of who shared the machine (:class:`taec.provenance.SharingSampler`)."""
    curve: list[dict[str, Any]] = field(default_factory=list)
    at_episode_start: bool = False
    """True when the checkpoint was taken as a training episode began (one env, an
    off-policy learner): a resume then replays exactly what the run would have done."""
    episodes: list[int] = field(default_factory=list)
    """Per training env, the index of the episode in progress (taec.methods.episodes)."""
    train_episode: list[int] | None = None
    """``[episode index, iteration]`` of the recorder's training episode in progress."""


def _buffer_arrays(model: BaseAlgorithm) -> dict[str, np.ndarray]:
    """The filled part of an off-policy model's replay buffer, flattened to named arrays."""
    if not isinstance(model, OffPolicyAlgorithm) or model.replay_buffer is None:
        return {}
    buf = model.replay_buffer
    n = buf.buffer_size if buf.full else buf.pos
    out: dict[str, np.ndarray] = {}
    for name in ("observations", "next_observations"):
        arrays = getattr(buf, name)
        for key, arr in arrays.items() if isinstance(arrays, dict) else [("", arrays)]:
            out[f"{name}.{key}" if key else name] = arr[:n]
    for name in _BUFFER_FIELDS:
        out[name] = getattr(buf, name)[:n]
    out["_meta"] = np.array([buf.pos, int(buf.full)], dtype=np.int64)
    return out


WALL_CLOCK_ATTRIBUTES = ("start_time", "ep_info_buffer")
"""What SB3 would save of the wall clock: the time ``learn`` began, and the recent
episodes' logging stats, with their times. Neither is needed to resume (``learn`` sets
both anew); both would make equal models save to different bytes."""


_MEMORY_ADDRESS = re.compile(rb" at 0x[0-9a-f]+")
"""What SB3's ``data`` entry writes of this process's memory: its readable description
of each saved class lists the class's functions as ``<function f at 0x7f...>``. SB3
loads the class from the entry's ``:serialized:`` pickle, never from that text."""


def model_zip_bytes(model: BaseAlgorithm) -> bytes:
    """SB3's ``model.save`` archive of ``model``, as bytes that depend on the model alone:
    without :data:`WALL_CLOCK_ATTRIBUTES`, its entries' dates fixed
    (:func:`taec.io.zip_with_fixed_times`), and no memory addresses in ``data``
    (:data:`_MEMORY_ADDRESS`), so that any process, on any node, writes the same bytes."""
    buf = io.BytesIO()
    model.save(buf, exclude=list(WALL_CLOCK_ATTRIBUTES))
    return zip_with_fixed_times(
        buf.getvalue(), rewrite={"data": lambda b: _MEMORY_ADDRESS.sub(b"", b)}
    )


def save_checkpoint(directory: Path, model: BaseAlgorithm, state: RunState) -> None:
    """Write a checkpoint of ``model`` and ``state`` to ``directory``, atomically."""
    with staged_dir(directory) as tmp:
        (tmp / "model.zip").write_bytes(model_zip_bytes(model))
        arrays = _buffer_arrays(model)
        if arrays:
            (tmp / "buffer").mkdir()
            for name, arr in arrays.items():
                np.save(tmp / "buffer" / f"{name}.npy", arr)
        rng = {
            "python": random.getstate(),
            "numpy": np.random.get_state(),  # noqa: NPY002  (SB3 samples the buffer with it)
            "torch": torch.get_rng_state(),
            "action_space": model.action_space.np_random.bit_generator.state,
        }
        (tmp / "rng.pkl").write_bytes(pickle.dumps(rng))
        (tmp / "state.json").write_text(json.dumps(state.__dict__, indent=1) + "\n")


def load_state(directory: Path, fingerprint: str) -> RunState | None:
    """The saved :class:`RunState`, or None when there is none or it is for another run."""
    path = directory / "state.json"
    if not path.exists():
        return None
    try:
        saved = json.loads(path.read_text())
        state = RunState(**saved)
    except (ValueError, TypeError):
        return None
    if "cpu_time_s" not in saved and state.curve:  # written before CPU time was recorded
        state.cpu_time_s = None
    return state if state.fingerprint == fingerprint else None


def checkpoint_damage(directory: Path) -> str | None:
    """What makes the checkpoint in ``directory`` unusable, naming the file, or None.

    Checks ``model.zip``'s CRCs, that every ``buffer/*.npy`` holds as many bytes as its
    header says (memory-mapped, not read) and that ``rng.pkl`` unpickles.
    """
    model = directory / "model.zip"
    if not model.is_file():
        return f"{model}: missing"
    damage = zip_damage(model)
    if damage is not None:
        return f"{model}: {damage}"
    bdir = directory / "buffer"
    for f in sorted(bdir.glob("*.npy")) if bdir.is_dir() else []:
        try:
            np.load(f, mmap_mode="r")
        except (ValueError, OSError, EOFError) as e:
            return f"{f}: {e}"
    try:
        pickle.loads((directory / "rng.pkl").read_bytes())
    except Exception as e:  # noqa: BLE001  (any unpickling failure means the same)
        return f"{directory / 'rng.pkl'}: {type(e).__name__}: {e}"
    return None


def resumable_state(directory: Path, fingerprint: str) -> RunState | None:
    """:func:`load_state`, unless the checkpoint is damaged (:func:`checkpoint_damage`):
    then it is moved to ``<directory>.damaged`` (replacing an older one), a warning goes
    to stderr, and None is returned, so the run starts over."""
    state = load_state(directory, fingerprint)
    if state is None:
        return None
    damage = checkpoint_damage(directory)
    if damage is None:
        return state
    aside = directory.with_name(directory.name + ".damaged")
    remove_checkpoint(aside)
    directory.rename(aside)
    print(
        f"warning: checkpoint damaged ({damage}); kept as {aside}, this run starts over",
        file=sys.stderr,
        flush=True,
    )
    return None


def restore_buffer(directory: Path, model: BaseAlgorithm) -> int:
    """Refill ``model``'s replay buffer from a checkpoint; return the transitions restored."""
    bdir = directory / "buffer"
    if (
        not isinstance(model, OffPolicyAlgorithm)
        or model.replay_buffer is None
        or not bdir.exists()
    ):
        return 0
    buf = model.replay_buffer
    pos, full = (int(v) for v in np.load(bdir / "_meta.npy"))
    n = 0
    for f in sorted(bdir.glob("*.npy")):
        if f.stem == "_meta":
            continue
        arr = np.load(f)
        name, _, key = f.stem.partition(".")
        target = getattr(buf, name)
        target = target[key] if key else target
        target[: len(arr)] = arr
        n = len(arr)
    buf.pos, buf.full = pos, bool(full)
    return n


def restore_rng(directory: Path, model: BaseAlgorithm) -> None:
    """Restore the Python, NumPy, torch and action-space RNG states of a checkpoint."""
    rng = pickle.loads((directory / "rng.pkl").read_bytes())  # our own file, never foreign
    random.setstate(rng["python"])
    np.random.set_state(rng["numpy"])  # noqa: NPY002
    torch.set_rng_state(rng["torch"])
    model.action_space.np_random.bit_generator.state = rng["action_space"]


def remove_checkpoint(directory: Path) -> None:
    """Delete a checkpoint directory (after the run's outputs are final)."""
    shutil.rmtree(directory, ignore_errors=True)
