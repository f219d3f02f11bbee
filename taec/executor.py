"""Run independent jobs (the seeds of one experiment cell) locally or on a Ray cluster.

* ``sequential``: one after another in this process (debugging, profiling).
* ``local``: in parallel, one fresh spawned process per job (``concurrent.futures``),
  at most one per core. It opens no listening socket: jobs and results travel through
  pipes. The default.

A job whose process dies (killed, out of memory) is started again, up to
``max_retries`` times, under ``local`` and ``ray``; a training run then resumes from its
last checkpoint. The other jobs carry on; a job that fails for good, or raises, fails
the call once every other job has finished. An exception raised by the job itself is
not retried: the same inputs would raise it again.
* ``ray``: one Ray task per job. With ``address="local"`` Ray starts a private
  single-machine cluster on this machine's cores and stops it afterwards (asked for
  127.0.0.1, Ray 2.61 still listens on the host's interfaces, so it is not the
  default); any other address (e.g. from ``RAY_ADDRESS``, read by the stage, not here)
  joins that cluster. Jobs and their results travel by value: a training run gets the
  VAE's bytes and returns its small files as bytes, and keeps its checkpoint and large
  recordings at ``train.storage`` (:mod:`taec.storage`), never as GBs through the object
  store. On a cluster the ``taec`` package must be installed on the workers. A named
  address where nothing answers fails at once (:class:`ClusterUnreachable`), where Ray
  itself would retry forever.
"""

from __future__ import annotations

import logging
import multiprocessing
import os
import socket
from collections.abc import Callable, Sequence
from concurrent.futures import Future, ProcessPoolExecutor, ThreadPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from typing import Any, Literal, TypeVar

__all__ = ["run_jobs", "check_reachable", "ClusterUnreachable", "JobCrashed"]

J = TypeVar("J")
R = TypeVar("R")


RAY_DEFAULT_PORT = 6379
"""The GCS port of an address given without one."""


class ClusterUnreachable(RuntimeError):
    """Nothing accepts a connection at the Ray address that was named."""


class JobCrashed(RuntimeError):
    """A job's process died more often than ``max_retries`` allows."""

    @classmethod
    def after_retries(cls, job: object, max_retries: int, what: str) -> JobCrashed:
        """The error for ``job`` whose ``what`` (process, worker) died every try."""
        return cls(
            f"job {job!r}: its {what} died {max_retries + 1} time(s) (max_retries = {max_retries})"
        )


def check_reachable(address: str, timeout_s: float = 10.0) -> None:
    """Raise :class:`ClusterUnreachable` unless something accepts a TCP connection at
    ``address`` (``host:port``, ``ray://host:port`` or ``host``) within ``timeout_s`` [s].

    ``"local"`` and ``"auto"`` are not checked (Ray resolves them on this machine). A
    connection proves only that something listens: it is a guard against a mistyped or
    stale address, for which ``ray.init`` would print a warning every 40 s and never
    return, so that ``dvc repro`` stalls.
    """
    if address in ("local", "auto"):
        return
    hostport = address.split("://", 1)[-1].rstrip("/")
    host, sep, port = hostport.rpartition(":")
    if not sep or not port.isdigit():
        host, port = hostport, str(RAY_DEFAULT_PORT)
    try:
        socket.create_connection((host, int(port)), timeout=timeout_s).close()
    except OSError as e:
        raise ClusterUnreachable(
            f"RAY_ADDRESS={address!r}: no Ray cluster answers at {host}:{port} ({e});"
            " unset RAY_ADDRESS to run on this machine"
        ) from e


def run_jobs(
    fn: Callable[..., R],
    jobs: Sequence[J],
    *args: Any,
    executor: Literal["local", "ray", "sequential"] = "local",
    cpus_per_job: int = 1,
    address: str = "local",
    on_result: Callable[[R], None] | None = None,
    max_retries: int = 0,
    workers: int | None = None,
    on_start: Callable[[J], None] | None = None,
) -> list[R]:
    """``[fn(job, *args) for job in jobs]``, run by ``executor``; results in job order.

    ``on_result`` is called with each result as soon as it is back (in completion
    order), e.g. to log progress; ``on_start`` with each job as its process starts
    (``local`` and ``sequential``; Ray schedules tasks out of sight). ``workers``: jobs
    at once under ``local`` (None: the cores divided by ``cpus_per_job``); under Ray the
    cluster's CPUs set it. A job whose process dies is run again up to
    ``max_retries`` times (module docstring). Raises, once the other jobs are done, the
    first failed job's exception (:class:`JobCrashed` when its retries ran out), and
    :class:`ClusterUnreachable` at once for a named ``address`` where nothing answers.
    """
    if executor == "sequential":
        out = []
        for job in jobs:
            if on_start is not None:
                on_start(job)
            out.append(fn(job, *args))
            if on_result is not None:
                on_result(out[-1])
        return out
    if executor == "local":
        return _run_local(fn, jobs, args, cpus_per_job, on_result, max_retries, workers, on_start)
    return _run_ray(fn, jobs, args, cpus_per_job, address, on_result, max_retries)


def _in_own_process(
    fn: Callable[..., R],
    job: J,
    args: tuple[Any, ...],
    max_retries: int,
    on_start: Callable[[J], None] | None = None,
) -> R:
    """``fn(job, *args)`` in a fresh spawned process, started again if the process dies
    (a pool of one per attempt: a dead worker breaks only its own pool)."""
    if on_start is not None:
        on_start(job)
    ctx = multiprocessing.get_context("spawn")  # no fork of a process holding torch threads
    died: BrokenProcessPool | None = None
    for attempt in range(max_retries + 1):
        if attempt:
            print(f"job {job!r}: its process died; retry {attempt}", flush=True)
        with ProcessPoolExecutor(1, mp_context=ctx) as pool:
            try:
                return pool.submit(fn, job, *args).result()
            except BrokenProcessPool as e:
                died = e
    raise JobCrashed.after_retries(job, max_retries, "process") from died


def _run_local(
    fn: Callable[..., R],
    jobs: Sequence[J],
    args: tuple[Any, ...],
    cpus_per_job: int,
    on_result: Callable[[R], None] | None,
    max_retries: int,
    workers: int | None = None,
    on_start: Callable[[J], None] | None = None,
) -> list[R]:
    """The jobs in parallel on this machine: one fresh spawned process per job (as Ray's
    ``max_calls=1``: highway-env keeps process-wide state per scenario), ``workers`` at
    once, by default as many as the cores hold ``cpus_per_job`` each. Threads here only
    wait on those processes."""
    capacity = workers if workers is not None else (os.cpu_count() or 1) // cpus_per_job
    workers = max(1, min(len(jobs), capacity))
    results: list[Any] = [None] * len(jobs)
    errors: list[BaseException] = []
    with ThreadPoolExecutor(workers) as pool:
        futures: dict[Future[R], int] = {
            pool.submit(_in_own_process, fn, job, args, max_retries, on_start): i
            for i, job in enumerate(jobs)
        }
        for future in as_completed(futures):
            try:
                result = results[futures[future]] = future.result()
            except Exception as e:  # the other jobs carry on; raised at the end
                errors.append(e)
                continue
            if on_result is not None:
                on_result(result)
    if errors:
        raise errors[0]
    return results


def _run_ray(
    fn: Callable[..., R],
    jobs: Sequence[J],
    args: tuple[Any, ...],
    cpus_per_job: int,
    address: str,
    on_result: Callable[[R], None] | None,
    max_retries: int,
) -> list[R]:
    import ray  # imported here: a sequential run should not pay Ray's import time

    started = not ray.is_initialized()
    if started:
        if address == "local":
            ray.init(
                address="local",
                num_cpus=max(os.cpu_count() or 1, cpus_per_job),
                include_dashboard=False,
                object_store_memory=256 * 1024**2,
                _node_ip_address="127.0.0.1",
                logging_level=logging.WARNING,
            )
        else:
            check_reachable(address)
            ray.init(address=address, logging_level=logging.WARNING)
    try:
        # max_calls=1: a fresh worker process per job (highway-env keeps process-wide
        # state per scenario, and a finished run frees its replay buffer). max_retries:
        # Ray reruns a task whose worker died (not one that raised), on any node.
        task = ray.remote(num_cpus=cpus_per_job, max_retries=max_retries, max_calls=1)(fn)
        shared = [ray.put(a) for a in args]
        refs = [task.remote(job, *shared) for job in jobs]
        index = {ref: i for i, ref in enumerate(refs)}
        results: list[Any] = [None] * len(refs)
        errors: list[BaseException] = []
        pending = list(refs)
        while pending:
            done, pending = ray.wait(pending, num_returns=1)
            try:
                result = ray.get(done[0])
            except ray.exceptions.WorkerCrashedError as e:  # retries ran out
                crashed = JobCrashed.after_retries(jobs[index[done[0]]], max_retries, "worker")
                crashed.__cause__ = e
                errors.append(crashed)
                continue
            except Exception as e:  # the other jobs carry on; raised at the end
                errors.append(e)
                continue
            results[index[done[0]]] = result
            if on_result is not None:
                on_result(result)
        if errors:
            raise errors[0]
        return results
    finally:
        if started:
            ray.shutdown()
