"""One training run: a method on a scenario with a seed, evaluated every N iterations.

:func:`train_run` builds the env stack and learner (:mod:`taec.methods.agents`), learns
until the iteration budget, evaluates every ``train.eval_every`` iterations and
checkpoints every ``train.checkpoint_every`` (:mod:`taec.methods.checkpoint`), through the
callback of :mod:`taec.methods.callbacks`. Run again after a kill, it resumes from the last
checkpoint, exactly with one env and SAC. It returns its small artefacts as bytes, so a Ray
worker on another machine can hand them to the driver, and recordings over
:data:`INLINE_RECORDINGS_BYTES` as paths.

The learning curve has one row per evaluation (and one before learning), with
``iteration`` (gradient steps so far), ``wall_time_s`` (everything: interaction,
learning and evaluation, summed over resumed segments), ``cpu_time_s`` (the process's
CPU seconds, user + system over every thread, summed likewise; NaN after a resume from a
checkpoint that predates it), ``env_steps`` (simulation steps
so far), ``success_rate``, ``road_completion``, ``crash_rate``, ``off_road_rate``,
``timeout_rate`` and ``mean_return``, and what explains them (issue 15 §1):
``mean_decisions`` per episode, ``saturation`` (share of decisions at the action box's
edge), ``discounted_return`` (per decision, with the learner's γ) beside
``initial_value`` (the learner's value of the first state: Q for SAC, V for PPO) and
``ent_coef`` (SAC's α; NaN for PPO).
"""

from __future__ import annotations

import hashlib
import io
import json
import shutil
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pandas as pd
import torch
from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm
from stable_baselines3.common.vec_env import VecEnv
from tqdm import tqdm

from taec.curves import CURVE_COLUMNS
from taec.envs.scenarios import make_scenario
from taec.malloc import keep_freed_memory
from taec.methods.agents import Agent, make_agent, method_env
from taec.methods.callbacks import EvalEveryIterations
from taec.methods.checkpoint import (
    RunState,
    model_zip_bytes,
    restore_buffer,
    restore_rng,
    resumable_state,
    save_checkpoint,
)
from taec.methods.common import GradientStepCounter
from taec.methods.finished import finished_key, load_finished, load_output, save_finished
from taec.methods.registry import method_inputs, method_spec
from taec.params import Params
from taec.provenance import ActiveRun, SharingSampler, machine_provenance
from taec.recording.session import RunRecordings
from taec.storage import CheckpointMirror, DirMirror, is_uri
from taec.vae.model import SkillVAE

__all__ = [
    "RunSpec",
    "RunResult",
    "train_run",
    "run_key",
    "finished_result",
    "INLINE_RECORDINGS_BYTES",
]

INLINE_RECORDINGS_BYTES = 64 * 1024**2
"""Recordings up to this size come back with a run's result as bytes (no shared storage
needed, e.g. Ray workers on other machines); larger ones come back as paths, which the
driver links or copies (a 100k-iteration seed at the default recording rate is GBs)."""


@dataclass(frozen=True)
class RunSpec:
    """What one run trains. Paths are absolute on the machine that runs it."""

    scenario: str
    method: str
    seed: int
    iterations: int
    checkpoint_dir: str
    """Where the run's checkpoint lives: a path on the machine that runs it, or a
    storage URI that every node reaches (:mod:`taec.storage`, ``train.storage``)."""
    vae: bytes | None = field(default=None, repr=False)
    """The frozen skill decoder, the bytes of its ``model.pt``; needed by ``taec`` and
    ``flat_taec``. The bytes travel with the job (through the object store under Ray),
    so a worker on another machine needs no view of the driver's files."""
    label: str = ""
    code_digest: str = ""
    """The digest of the code that trains the run (:func:`taec.grid.code_digest`): a
    finished result saved under another digest is not reused (:mod:`taec.methods.finished`)."""
    provenance: dict[str, Any] | None = field(default=None, repr=False, compare=False)
    """The driver's code (:func:`taec.provenance.code_provenance`: ``commit``, ``dirty``),
    computed where the repository is (a worker on another node has no checkout); None:
    not recorded. Not in :func:`run_fingerprint`: checkpoints resume across commits."""

    @property
    def recordings_location(self) -> str:
        """Where the run's recordings accumulate while it trains: next to its checkpoint,
        ``<checkpoint_dir>-recordings`` (a path or a URI, as ``checkpoint_dir``)."""
        return self.checkpoint_dir.rstrip("/") + "-recordings"

    @property
    def name(self) -> str:
        """A short name for logs: the label, or scenario/method/seed."""
        return self.label or f"{self.scenario}/{self.method}/seed{self.seed}"


@dataclass
class RunResult:
    """A finished run: its curve, last and best metrics and files."""

    spec: RunSpec
    curve: list[dict[str, Any]]
    metrics: dict[str, Any]
    files: dict[str, bytes | Path | str] = field(default_factory=dict)
    """Name -> the file's bytes, or (recordings over :data:`INLINE_RECORDINGS_BYTES`)
    its path on the disk the run wrote it to, or its storage URI (``train.storage``)."""
    resumed_from_iteration: int = 0


def run_fingerprint(spec: RunSpec, params: Params) -> str:
    """Hash of everything that determines a run except its budget and where it runs: of
    ``methods`` only what the run's method reads (:func:`method_inputs`)."""
    where = {"seeds", "executor", "cpus_per_run", "workers", "max_retries", "storage", "iterations"}
    train = params.train.model_dump(exclude=where)
    blob = {
        "spec": [spec.scenario, spec.method, spec.seed],
        "params": params.model_dump(
            include={"seed", "vehicle", "scenarios", "reward", "bev"},
            exclude={"scenarios": {"sim_core"}},  # how the traffic is stepped, not what
            mode="json",
        ),
        "method": method_inputs(spec.method, params),
        "train": train,
        "vae": hashlib.sha256(spec.vae).hexdigest() if spec.vae is not None else None,
    }
    return hashlib.sha256(json.dumps(blob, sort_keys=True, default=str).encode()).hexdigest()[:16]


def run_key(spec: RunSpec, params: Params) -> str:
    """The key of ``spec``'s finished result (:func:`taec.methods.finished.finished_key`):
    its fingerprint, budget and code digest."""
    return finished_key(run_fingerprint(spec, params), spec.iterations, spec.code_digest)


def finished_result(spec: RunSpec, params: Params, output: Path | None = None) -> RunResult | None:
    """The result ``spec`` already has (:mod:`taec.methods.finished`): the cell's
    ``output`` directory for this seed when it was trained under the same key, else the
    result saved in its local checkpoint directory; None when neither (or a storage URI:
    a worker reads those)."""
    if output is not None:
        kept = load_output(output, run_key(spec, params), INLINE_RECORDINGS_BYTES)
        if kept is not None:
            curve, metrics, kept_files = kept
            return RunResult(spec, curve, metrics, dict(kept_files))
    if is_uri(spec.checkpoint_dir):
        return None
    ckpt, recordings = Path(spec.checkpoint_dir), Path(spec.recordings_location)
    done = load_finished(ckpt, recordings, run_key(spec, params))
    if done is None:
        return None
    curve, metrics, files, resumed = done
    return RunResult(spec, curve, metrics, dict(files), resumed)


def _device(params: Params) -> str:
    d = params.train.device
    return ("cuda" if torch.cuda.is_available() else "cpu") if d == "auto" else d


def _resume(agent: Agent, ckpt: Path, env: VecEnv, device: str) -> Agent:
    """The agent of a checkpoint: SB3 model, replay buffer, RNG, iteration counter."""
    learner = method_spec(agent.method).learner
    model = learner.cls.load(ckpt / "model.zip", env=env, device=device)
    model._last_obs = None  # type: ignore[assignment]  # the env restarts with an episode
    restore_buffer(ckpt, model)
    agent.iterations.remove()
    counter = GradientStepCounter(learner.counted(model))
    return Agent(agent.method, agent.env, model, counter)


def _run_metrics(curve: list[dict[str, Any]]) -> dict[str, Any]:
    """The last and the best evaluation of a curve (deterministic: no wall time).

    ``last_*``, not ``final_*``: "final" is the report's mean over the last
    ``report.final_window`` evaluations (:func:`taec.curves.final_window`), one definition.
    """
    last = curve[-1]
    best = max(curve, key=lambda r: (r["success_rate"], r["road_completion"]))
    return {
        "last_iteration": int(last["iteration"]),
        "last_success_rate": float(last["success_rate"]),
        "last_road_completion": float(last["road_completion"]),
        "last_crash_rate": float(last["crash_rate"]),
        "last_mean_return": float(last["mean_return"]),
        "best_success_rate": float(best["success_rate"]),
        "best_success_iteration": int(best["iteration"]),
        "last_env_steps": int(last["env_steps"]),
    }


@dataclass
class _Workspace:
    """Where a run keeps its checkpoint and recordings on the machine that runs it, and
    their mirrors at a storage URI (None: the checkpoint directory is local)."""

    checkpoint: Path
    recordings: Path
    checkpoint_mirror: CheckpointMirror | None = None
    recordings_mirror: DirMirror | None = None
    scratch: Path | None = None

    @staticmethod
    def scratch_for(checkpoint_uri: str) -> Path:
        """The scratch directory on this node of the run checkpointed at ``checkpoint_uri``:
        named after it, so that a retry after a ``kill -9`` (which no ``finally`` survives)
        reuses and removes the dead try's directory instead of leaving it behind."""
        digest = hashlib.sha256(checkpoint_uri.encode()).hexdigest()[:16]
        return Path(tempfile.gettempdir()) / f"taec-run-{digest}"

    @classmethod
    def of(cls, spec: RunSpec) -> _Workspace:
        """Local paths for a local ``checkpoint_dir``; for a URI, a scratch directory on
        this node with the published checkpoint and recordings pulled into it."""
        if not is_uri(spec.checkpoint_dir):
            return cls(Path(spec.checkpoint_dir), Path(spec.recordings_location))
        scratch = cls.scratch_for(spec.checkpoint_dir)
        shutil.rmtree(scratch, ignore_errors=True)  # a killed try's leftovers: storage rules
        scratch.mkdir(parents=True)
        checkpoint = CheckpointMirror(scratch / "ckpt", spec.checkpoint_dir)
        recordings = DirMirror(scratch / "ckpt-recordings", spec.recordings_location)
        if checkpoint.pull():  # a published checkpoint names its recordings: pull them too
            recordings.pull()
        return cls(scratch / "ckpt", scratch / "ckpt-recordings", checkpoint, recordings, scratch)

    def publish(self) -> None:
        """Mirror the recordings, then the checkpoint (which then names them), to storage."""
        if self.recordings_mirror is not None and self.recordings.is_dir():
            self.recordings_mirror.push()
        if self.checkpoint_mirror is not None:
            self.checkpoint_mirror.push()

    def shipped(self, files: dict[str, bytes | Path]) -> dict[str, bytes | Path | str]:
        """The run's files for the driver: large recordings left on this node become their
        storage URIs (after a last push), so the driver fetches them from there."""
        if self.recordings_mirror is None or all(isinstance(v, bytes) for v in files.values()):
            return dict(files)
        self.recordings_mirror.push()
        mirror = self.recordings_mirror
        return {k: mirror.uri_of(v) if isinstance(v, Path) else v for k, v in files.items()}

    def close(self) -> None:
        """Delete the scratch directory (the storage keeps the checkpoint)."""
        if self.scratch is not None:
            shutil.rmtree(self.scratch, ignore_errors=True)


def _recordings(
    directory: Path, spec: RunSpec, params: Params, fingerprint: str, state: RunState | None
) -> RunRecordings | None:
    """The run's recorders (None when recording is off); a resume keeps its checkpoint's."""
    if not params.recording.enabled:
        return None
    meta = {
        "scenario": spec.scenario,
        "method": spec.method,
        "seed": spec.seed,
        "params_hash": fingerprint,
    }
    resume = state.iterations if state is not None else None
    return RunRecordings(directory, params.recording, meta, resume)


def _checkpoint(
    ws: _Workspace, model: Any, state: RunState, recordings: RunRecordings | None
) -> None:
    """Index the recordings so far, note which episodes are in progress, save the
    checkpoint (and publish it to storage, when the run has one)."""
    if recordings is not None:
        recordings.writer.flush_index()
        last = recordings.last_train_episode
        state.train_episode = None if last is None else list(last)
    # each env's EpisodeSeeds has already reset into the episode now in progress
    state.episodes = [int(n) - 1 for n in model.get_env().get_attr("next_episode")]
    save_checkpoint(ws.checkpoint, model, state)
    ws.publish()


def _set_next_episodes(venv: VecEnv, episodes: list[int]) -> None:
    """Make env ``i`` of ``venv`` start training episode ``episodes[i]`` at its next reset
    (taec.methods.episodes.EpisodeSeeds)."""
    for i, k in enumerate(episodes):  # set_attr would set it on the outer wrapper
        venv.env_method("set_wrapper_attr", "next_episode", k, indices=[i])


def _continue_after(agent: Agent, state: RunState, recordings: RunRecordings | None) -> None:
    """Resume a run whose checkpoint was taken mid-episode (several envs, or PPO): each env
    starts the episode after the one it was in, and the recorder numbers training episodes
    on from there, so no name repeats. Resumable, not exact."""
    _set_next_episodes(agent.env, [k + 1 for k in state.episodes])
    if recordings is not None and state.train_episode is not None:
        recordings.resume_train_episode(state.train_episode[0] + 1)


def _replay_from(agent: Agent, state: RunState, recordings: RunRecordings | None) -> None:
    """Put a resumed run where its checkpoint was, as a training episode began: the same
    episode index per env (hence the same seeds), the recorder's episode name, and the
    env reset into that episode, before the RNG states are restored."""
    venv = agent.model.get_env()  # SB3's view of the env (it may wrap agent.env)
    assert venv is not None
    _set_next_episodes(venv, state.episodes)
    if recordings is not None and state.train_episode is not None:
        recordings.resume_train_episode(*state.train_episode)
    agent.model._last_obs = venv.reset()  # type: ignore[assignment]
    agent.model._last_episode_starts = np.ones((venv.num_envs,), dtype=bool)


def train_run(spec: RunSpec, params: Params, progress: bool = True) -> RunResult:
    """Train ``spec`` to its iteration budget, resuming a matching checkpoint.

    Returns the curve, ``metrics`` (last and best success and completion, and
    ``provenance``: :data:`METRICS_PROVENANCE`; no wall time, so equal seeds of one
    commit give equal metrics on CPU) and ``files``: ``curve.csv``, ``metrics.json``
    (``metrics``),
    ``timing.json`` (wall and CPU time [s], iterations/s, env steps/s, resume point, the
    whole provenance, and who shared the machine: ``other_runs_max``,
    ``other_runs_mean``, ``loadavg_1m_mean`` over the evaluations) and ``model.zip``.
    """
    ws = _Workspace.of(spec)
    try:
        key = run_key(spec, params)
        done = load_finished(ws.checkpoint, ws.recordings, key)
        if done is not None:  # trained already (the grid stage): the very same result
            curve, metrics, files, resumed = done
            return RunResult(spec, curve, metrics, ws.shipped(files), resumed)
        result, files = _train(spec, params, ws, progress)
        saved = (result.curve, result.metrics, files, result.resumed_from_iteration)
        save_finished(ws.checkpoint, ws.recordings, key, *saved)
        ws.publish()
        return result
    finally:
        ws.close()


def _train(
    spec: RunSpec, params: Params, ws: _Workspace, progress: bool
) -> tuple[RunResult, dict[str, bytes | Path]]:
    """Train ``spec``; returns its result and its files as this node holds them."""
    started = time.time()
    torch.set_num_threads(params.train.cpus_per_run)
    keep_freed_memory()  # no page faults for each step's tensors (taec.malloc); same results
    device = _device(params)
    ckpt = ws.checkpoint
    fingerprint = run_fingerprint(spec, params)
    vae = SkillVAE.load(spec.vae) if spec.vae is not None else None
    state = resumable_state(ckpt, fingerprint)
    recordings = _recordings(ws.recordings, spec, params, fingerprint, state)
    scenarios = [make_scenario(spec.scenario, params) for _ in range(params.train.n_envs)]
    eval_scenario = make_scenario(spec.scenario, params)
    # Training episodes are recorded from the first env (of train.n_envs) only.
    train_envs: list[gym.Env] = list(scenarios)
    if recordings is not None:
        train_envs[0] = recordings.wrap_train(scenarios[0])
    eval_base: gym.Env = (
        eval_scenario if recordings is None else recordings.wrap_eval(eval_scenario)
    )
    active = ActiveRun(spec.name)  # the other runs on this machine count this one till the end
    try:
        agent = make_agent(spec.method, train_envs, vae, params, seed=spec.seed, device=device)
        eval_env = method_env(spec.method, eval_base, vae, params)
        resumed = 0
        if state is not None:
            agent = _resume(agent, ckpt, agent.env, device)
            agent.iterations.count = resumed = state.iterations
            if state.at_episode_start:  # exact: replay the episode the checkpoint began
                _replay_from(agent, state, recordings)
            else:  # a fresh episode (several envs, or PPO): resumable, not exact
                _continue_after(agent, state, recordings)
            restore_rng(ckpt, agent.model)
        else:
            state = RunState(fingerprint=fingerprint)
        sharing = SharingSampler(active, state.sharing)
        sharing.sample()  # at the start, then at every evaluation
        if recordings is not None:
            recordings.bind(lambda: agent.iterations.count)
        bar = tqdm(
            total=spec.iterations,
            initial=resumed,
            desc=spec.name,
            unit="it",
            mininterval=5.0,
            disable=not progress,
        )
        model = agent.model
        cb = EvalEveryIterations(
            agent,
            eval_env,
            spec.iterations,
            params.train.eval_every,
            params.train.eval_episodes,
            state=state,
            checkpoint_every=params.train.checkpoint_every,
            checkpoint=lambda s: _checkpoint(ws, model, s, recordings),
            progress=bar,
            at_episode_start=params.train.n_envs == 1 and isinstance(model, OffPolicyAlgorithm),
            on_evaluate=sharing.sample,
        )
        if agent.iterations.count < spec.iterations:
            model.learn(total_timesteps=10**12, callback=cb, reset_num_timesteps=resumed == 0)
        if cb.curve[-1]["iteration"] < agent.iterations.count:
            cb.evaluate_now()
        cb._sync()
        bar.close()
    finally:
        active.close()
        for env in (*scenarios, eval_scenario):
            env.close()
    metrics = _run_metrics(cb.curve)
    metrics.update({"scenario": spec.scenario, "method": spec.method, "seed": spec.seed})
    wall = cb.state.wall_time_s
    timing = {
        "wall_time_s": round(wall, 2),
        "env_steps": cb.state.env_steps,
        "iterations": agent.iterations.count,
        "iterations_per_s": round(agent.iterations.count / wall, 3) if wall > 0 else 0.0,
        "env_steps_per_s": round(cb.state.env_steps / wall, 2) if wall > 0 else 0.0,
        "resumed_from_iteration": resumed,
        "device": device,
    }
    cpu = cb.state.cpu_time_s
    timing["cpu_time_s"] = None if cpu is None else round(cpu, 2)
    provenance = _provenance(spec)
    timing["provenance"] = provenance
    timing.update(sharing.summary())
    timing["run_key"] = run_key(spec, params)  # what the grid and cells reuse it by
    timing["started_unix_s"] = round(started, 3)  # this segment's (resumes start anew)
    timing["finished_unix_s"] = round(time.time(), 3)
    metrics["provenance"] = {k: provenance[k] for k in METRICS_PROVENANCE}
    files: dict[str, bytes | Path] = dict(_files(agent, cb.curve, metrics))
    if recordings is not None:
        files.update(recordings.files(INLINE_RECORDINGS_BYTES))
    files["timing.json"] = (json.dumps(timing, indent=2, sort_keys=True) + "\n").encode()
    return RunResult(spec, cb.curve, metrics, ws.shipped(files), resumed), files


METRICS_PROVENANCE = ("commit", "dirty", "torch", "stable_baselines3", "highway_env", "cpu_model")
"""What ``metrics.json`` records of a run's provenance: what is the same whether the runs
of a commit run one at a time or many at once on the machine, so that a parallel fan-out
writes the same bytes as a sequential one. Who shared the machine (``other_runs_*``,
``loadavg_1m_mean``) and the Python version are in ``timing.json`` only, with the rest."""


def _provenance(spec: RunSpec) -> dict[str, Any]:
    """The driver's code (``spec.provenance``; commit and dirty None when not recorded)
    and this node's machine (:func:`taec.provenance.machine_provenance`)."""
    code = spec.provenance or {}
    return {"commit": code.get("commit"), "dirty": code.get("dirty"), **machine_provenance()}


def _files(agent: Agent, curve: list[dict[str, Any]], metrics: dict[str, Any]) -> dict[str, bytes]:
    """The run's artefacts as bytes: curve.csv, metrics.json, model.zip."""
    buf = io.StringIO()
    pd.DataFrame(curve, columns=list(CURVE_COLUMNS)).to_csv(buf, index=False)
    return {
        "curve.csv": buf.getvalue().encode(),
        "metrics.json": (json.dumps(metrics, indent=2, sort_keys=True) + "\n").encode(),
        "model.zip": model_zip_bytes(agent.model),
    }
