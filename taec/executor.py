"""Run independent jobs (the seeds of one experiment cell) locally or on a Ray cluster.

* ``sequential``: one after another in this process (debugging, profiling).
* ``local``: in parallel, one fresh spawned process per job (``concurrent.futures``),
  at most one per core. It opens no listening socket: jobs and results travel through
  pipes. The default.
* ``ray``: one Ray task per job. With ``address="local"`` Ray starts a private
  single-machine cluster on this machine's cores, bound to 127.0.0.1, and stops it
  afterwards; any other address (e.g. from ``RAY_ADDRESS``, read by the stage, not here)
  joins that cluster. Jobs return small artefacts by value, so those need no shared
  filesystem; a training run's large recordings come back as paths
  (:class:`taec.methods.run.RunResult`), never as GBs through the object store. On a
  cluster the ``taec`` package must be installed on the workers (or shipped with
  ``runtime_env``). A named address where nothing answers fails at once
  (:class:`ClusterUnreachable`), where Ray itself would retry forever.
"""

from __future__ import annotations

import logging
import multiprocessing
import os
import socket
from collections.abc import Callable, Sequence
from concurrent.futures import Future, ProcessPoolExecutor, as_completed
from typing import Any, Literal, TypeVar

__all__ = ["run_jobs", "check_reachable", "ClusterUnreachable"]

J = TypeVar("J")
R = TypeVar("R")


RAY_DEFAULT_PORT = 6379
"""The GCS port of an address given without one."""


class ClusterUnreachable(RuntimeError):
    """Nothing accepts a connection at the Ray address that was named."""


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
) -> list[R]:
    """``[fn(job, *args) for job in jobs]``, run by ``executor``; results in job order.

    ``on_result`` is called with each result as soon as it is back (in completion order
    under Ray), e.g. to log progress. Raises the first job's exception, if any, and
    :class:`ClusterUnreachable` for a named ``address`` where nothing answers.
    """
    if executor == "sequential":
        out = []
        for job in jobs:
            out.append(fn(job, *args))
            if on_result is not None:
                on_result(out[-1])
        return out
    if executor == "local":
        return _run_local(fn, jobs, args, cpus_per_job, on_result)
    return _run_ray(fn, jobs, args, cpus_per_job, address, on_result)


def _run_local(
    fn: Callable[..., R],
    jobs: Sequence[J],
    args: tuple[Any, ...],
    cpus_per_job: int,
    on_result: Callable[[R], None] | None,
) -> list[R]:
    """The jobs in parallel on this machine: spawned processes, one per job
    (``max_tasks_per_child=1``, as Ray's ``max_calls=1``: highway-env keeps process-wide
    state per scenario), as many at once as the cores hold ``cpus_per_job`` each."""
    workers = max(1, min(len(jobs), (os.cpu_count() or 1) // cpus_per_job))
    ctx = multiprocessing.get_context("spawn")  # no fork of a process holding torch threads
    results: list[Any] = [None] * len(jobs)
    with ProcessPoolExecutor(workers, mp_context=ctx, max_tasks_per_child=1) as pool:
        futures: dict[Future[R], int] = {
            pool.submit(fn, job, *args): i for i, job in enumerate(jobs)
        }
        for future in as_completed(futures):
            result = results[futures[future]] = future.result()
            if on_result is not None:
                on_result(result)
    return results


def _run_ray(
    fn: Callable[..., R],
    jobs: Sequence[J],
    args: tuple[Any, ...],
    cpus_per_job: int,
    address: str,
    on_result: Callable[[R], None] | None,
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
        # state per scenario, and a finished run frees its replay buffer).
        task = ray.remote(num_cpus=cpus_per_job, max_retries=0, max_calls=1)(fn)
        shared = [ray.put(a) for a in args]
        refs = [task.remote(job, *shared) for job in jobs]
        index = {ref: i for i, ref in enumerate(refs)}
        results: list[Any] = [None] * len(refs)
        pending = list(refs)
        while pending:
            done, pending = ray.wait(pending, num_returns=1)
            result = ray.get(done[0])
            results[index[done[0]]] = result
            if on_result is not None:
                on_result(result)
        return results
    finally:
        if started:
            ray.shutdown()
