"""One sweep engine: run a list of independent, seeded tasks serially, on an embedded Dask
``LocalCluster`` or on an existing Dask cluster, with the same results.

A task is a JSON-ready dict of parameters; a task function ``fn(task, context) -> dict`` (a
module-level function, so worker processes import it by name) computes one JSON-ready record
from it and from a shared, read-only ``context`` (e.g. the dataset's images and labels). The
engine's contract, which makes a sweep's JSON byte-identical whichever executor runs it:

- **seeded from parameters**: a task function takes every seed from its task (e.g.
  ``phi_seed + split``), never from a global RNG or from the order tasks run in;
- **canonical order**: results come back in the order of the task list, however they finish;
- **same numerics everywhere**: every task runs with ``blas_threads`` BLAS threads (default 1,
  threadpoolctl), in the serial path as in each worker (one thread per worker process), so
  Gram matrices and SVM fits see the same floating point on every executor of one machine (a
  cluster of different CPUs may pick other BLAS kernels and differ in the last bits);
- **no timing in records**: seconds per task are returned beside the results
  (:attr:`SweepRun.task_seconds`), not in them.

Executors (:func:`run_sweep`): ``workers=0`` runs in this process; ``workers=N`` starts a
``LocalCluster`` of N worker processes (one thread each) whose scheduler and workers bind
127.0.0.1 with no dashboard (the scheduler's small HTTP endpoint for health and metrics listens on
the loopback interface too), and stops it afterwards; ``scheduler='tcp://host:port'`` uses a
running cluster (its workers need this package installed). The context is sent to the workers once
(``Client.scatter(..., broadcast=True)``), then every task is submitted with a key derived from
its parameters. ``workers=N, processes=False`` runs N threads of this process instead, sharing
the context (``reproduce``'s default: its context is the whole dataset).
"""

from __future__ import annotations

import hashlib
import json
import logging
import time
import warnings
from dataclasses import dataclass, field

__all__ = ['SweepRun', 'canonical_json', 'run_sweep', 'task_key']


def canonical_json(obj) -> str:
    """Compact JSON with sorted keys and no NaN: the byte form a task or result is compared in."""
    return json.dumps(obj, sort_keys=True, separators=(',', ':'), allow_nan=False)


def task_key(task: dict) -> str:
    """A short stable id of a task's parameters: the first 16 hex of SHA-256 of its canonical
    JSON."""
    return hashlib.sha256(canonical_json(task).encode('utf-8')).hexdigest()[:16]


@dataclass
class SweepRun:
    """The outcome of :func:`run_sweep`.

    Attributes:
        results: one record per task, in the order of the task list.
        task_seconds: wall seconds of each task inside its worker, same order.
        wall_seconds: wall time of the whole sweep (cluster start-up and scatter included).
        executor: ``'serial'``, ``'threads(N)'``, ``'LocalCluster(N)'`` or the scheduler
            address.
        n_workers: workers (threads or processes) that ran tasks (1 for serial).
        info: Dask runs: 'scheduler_address' and 'http_link' (the LocalCluster scheduler's HTTP
            endpoint, on 127.0.0.1).
    """
    results: list
    task_seconds: list
    wall_seconds: float
    executor: str
    n_workers: int
    info: dict = field(default_factory=dict)


def _run_one(fn, task, context, blas_threads):
    """Run one task with ``blas_threads`` BLAS threads -> (record, seconds)."""
    from threadpoolctl import threadpool_limits

    t0 = time.perf_counter()
    with threadpool_limits(limits=blas_threads, user_api='blas'):
        record = fn(task, context)
    return record, time.perf_counter() - t0


def _check_tasks(tasks) -> list:
    tasks = list(tasks)
    keys = {}
    for i, t in enumerate(tasks):
        if not isinstance(t, dict):
            raise ValueError(f'task {i} must be a dict of parameters, got {type(t).__name__}')
        try:
            k = canonical_json(t)
        except (TypeError, ValueError) as exc:
            raise ValueError(f'task {i} is not JSON-ready ({exc})') from None
        if k in keys:
            raise ValueError(f'tasks {keys[k]} and {i} have the same parameters: {k[:200]}')
        keys[k] = i
    return tasks


def run_sweep(fn, tasks, context=None, *, workers: int = 0, scheduler: str | None = None,
              processes: bool = True, blas_threads: int = 1, progress: bool = True,
              desc: str = 'sweep') -> SweepRun:
    """Run ``fn(task, context)`` for every task; see the module docstring for the contract.

    Args:
        fn: module-level function ``(task: dict, context) -> JSON-ready dict``.
        tasks: list of distinct JSON-ready dicts.
        context: read-only data every task needs (sent once to each worker).
        workers: 0 = serial in this process; N >= 1 = an embedded LocalCluster of N processes.
        scheduler: address of a running Dask scheduler (``'tcp://host:8786'``); overrides
            ``workers``.
        processes: False: ``workers`` threads of this process instead of a LocalCluster. The
            context is then shared, not copied to every worker, which a context of hundreds of
            MB (the paper's dataset) needs on a small machine.
        blas_threads: BLAS threads per task (1 keeps results identical across executors).
        progress: tqdm bar over finished tasks.
    Returns:
        SweepRun (results in task order).
    Raises:
        ValueError: bad arguments, duplicate or non-JSON tasks. A task's own exception is
            re-raised (the first in task order).
    """
    from tqdm import tqdm

    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 0:
        raise ValueError(f'workers must be an integer >= 0, got {workers!r}')
    if isinstance(blas_threads, bool) or not isinstance(blas_threads, int) or blas_threads < 1:
        raise ValueError(f'blas_threads must be an integer >= 1, got {blas_threads!r}')
    if scheduler is not None and (not isinstance(scheduler, str) or '://' not in scheduler):
        raise ValueError(f"scheduler must be an address like 'tcp://127.0.0.1:8786', got "
                         f'{scheduler!r}')
    tasks = _check_tasks(tasks)
    t_start = time.perf_counter()
    bar = tqdm(total=len(tasks), desc=desc, unit='task', disable=not progress)
    info = {}
    try:
        if scheduler is None and workers == 0:
            results, seconds = _run_serial(fn, tasks, context, blas_threads, bar)
            executor, n_workers = 'serial', 1
        elif scheduler is None and not processes:
            results, seconds = _run_threads(fn, tasks, context, workers, blas_threads, bar)
            executor, n_workers = f'threads({workers})', workers
        else:
            results, seconds, executor, n_workers, info = _run_dask(
                fn, tasks, context, workers, scheduler, blas_threads, bar, desc)
    finally:
        bar.close()
    return SweepRun(results, seconds, time.perf_counter() - t_start, executor, n_workers, info)


def _run_serial(fn, tasks, context, blas_threads, bar):
    results, seconds = [], []
    for t in tasks:
        r, s = _run_one(fn, t, context, blas_threads)
        results.append(r)
        seconds.append(s)
        bar.update(1)
    return results, seconds


def local_cluster(n_workers: int):
    """An embedded Dask LocalCluster of ``n_workers`` processes with one thread each (tasks are
    BLAS / libsvm bound and seeded); the scheduler and workers listen on the loopback interface
    only, with no dashboard. Close it (or use it as a context manager) when done."""
    from distributed import LocalCluster

    with warnings.catch_warnings():
        # the scheduler's HTTP endpoint (health, metrics; no dashboard) takes another loopback
        # port when 8787 is taken, and warns
        warnings.filterwarnings('ignore', message='Port 8787 is already in use')
        return LocalCluster(n_workers=n_workers, threads_per_worker=1, processes=True,
                            host='127.0.0.1', dashboard_address=None,
                            worker_dashboard_address=None, silence_logs=logging.ERROR)


def _run_threads(fn, tasks, context, workers, blas_threads, bar):
    from concurrent.futures import ThreadPoolExecutor

    from threadpoolctl import threadpool_limits

    # the threads share this process's BLAS setting: held for the whole sweep, so a task's own
    # limit (_run_one) never restores another value while a neighbour runs
    with threadpool_limits(limits=blas_threads, user_api='blas'), \
            ThreadPoolExecutor(max_workers=workers) as pool:
        futures = [pool.submit(_run_one, fn, t, context, blas_threads) for t in tasks]
        for f in futures:
            f.add_done_callback(lambda _: bar.update(1))
        errors = [f.exception() for f in futures]
    first = next((e for e in errors if e is not None), None)
    if first is not None:
        raise first
    out = [f.result() for f in futures]
    return [r for r, _ in out], [s for _, s in out]


def _run_dask(fn, tasks, context, workers, scheduler, blas_threads, bar, desc):
    from distributed import Client, as_completed

    cluster = None
    if scheduler is None:
        cluster = local_cluster(workers)
        client = Client(cluster)
        executor = f'LocalCluster({workers})'
    else:
        client = Client(scheduler, timeout=30)
        executor = scheduler
    info = {'scheduler_address': client.scheduler.address,
            # distributed always serves the scheduler's HTTP routes (health, metrics); with
            # dashboard_address=None no dashboard is attached, and it listens on 127.0.0.1
            'http_link': (cluster.dashboard_link or None) if cluster is not None else None}
    try:
        n_workers = len(client.scheduler_info(n_workers=-1)['workers'])
        ctx = client.scatter(context, broadcast=True) if context is not None else None
        index = {}
        futures = []
        for i, t in enumerate(tasks):
            f = client.submit(_run_one, fn, t, ctx, blas_threads,
                              key=f'{desc}-{i}-{task_key(t)}', pure=False, retries=0)
            index[f.key] = i
            futures.append(f)
        out = [None] * len(tasks)
        errors = {}
        for f in as_completed(futures):
            i = index[f.key]
            if f.status == 'error':
                errors[i] = f.exception()
            else:
                out[i] = f.result()
            bar.update(1)
        if errors:
            first = min(errors)
            raise errors[first]
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
    return [r for r, _ in out], [s for _, s in out], executor, n_workers, info
