"""Maps and predictions on a Dask cluster (``dask.distributed``): a local one started and
stopped here, or the user's, by address.

Notes
-----
A scheduler is named as ``local`` (a :class:`distributed.LocalCluster` of one worker per
core), ``local:N`` (N workers) or an address ``tcp://HOST:PORT``. Local workers are
processes bound to 127.0.0.1, one task at a time each, with no dashboard port to clash
over; the lamprig threads of each (:mod:`twin.executor`) share the cores among them.

What a map sends: its :class:`twin.maps.MapJob` (lamps, set geometry, level and sampling
choices) once per worker, in a :class:`distributed.diagnostics.plugin.WorkerPlugin` that
the scheduler also hands to workers that join later (a restarted one); the worker keeps
the job, so its Embree scenes are built once, on the first task, and kept for the next
(:func:`twin.setcache.for_set`: Embree scenes cannot be pickled). Each task is one chunk:
the points and their indices, a pure function (:func:`twin.maps.predict_chunk`: each
point's random numbers from the seed and its index), so a chunk the scheduler re-runs
after a worker died gives the same numbers, and the map its in-process bits.

Failures: an address that cannot be reached raises :class:`ClusterError` (one line);
Ctrl-C (KeyboardInterrupt) cancels the map's tasks, and a local cluster is closed on the
way out, its worker processes with it.
"""

from __future__ import annotations

import logging
import os
import uuid
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass

import numpy as np
from distributed.diagnostics.plugin import WorkerPlugin

#: seconds to wait for a scheduler to answer before giving up on it
CONNECT_TIMEOUT_S = 5.0
#: the jobs this worker process holds, by token (set by :class:`JobPlugin`)
_JOBS: dict[str, object] = {}


class ClusterError(Exception):
    """A scheduler that cannot be reached or started (a one-line message)."""


@dataclass(frozen=True)
class Scheduler:
    """A parsed ``--scheduler``: ``workers`` of a local cluster (``address`` None), or the
    ``address`` of the user's scheduler."""

    workers: int | None = None
    address: str | None = None

    @property
    def local(self) -> bool:
        return self.address is None


def parse_scheduler(text: str) -> Scheduler:
    """``local``, ``local:N`` (N >= 1) or ``tcp://HOST:PORT``; ValueError otherwise."""
    t = text.strip()
    if t == "local":
        return Scheduler(workers=_cores())
    if t.startswith("local:"):
        try:
            n = int(t[6:])
        except ValueError:
            n = 0
        if n < 1:
            raise ValueError(f"'{text}': local:N needs a worker count N >= 1")
        return Scheduler(workers=n)
    if "://" in t and t.split("://", 1)[1]:
        return Scheduler(address=t)
    raise ValueError(f"'{text}': expected local, local:N or an address like "
                     f"tcp://HOST:8786")


def _cores() -> int:
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):
        return max(1, os.cpu_count() or 1)


@contextmanager
def client_for(spec: Scheduler) -> Iterator[object]:
    """A :class:`distributed.Client` of ``spec``; a local cluster is started here and
    closed on the way out (also on Ctrl-C and errors)."""
    from distributed import Client, LocalCluster

    cluster = client = None
    try:
        if spec.local:
            cluster = LocalCluster(n_workers=spec.workers, threads_per_worker=1,
                                   processes=True, host="127.0.0.1", dashboard_address=":0",
                                   silence_logs=logging.ERROR)
            client = Client(cluster)
        else:
            client = _connect(spec.address)
        yield client
    finally:
        if client is not None:
            client.close()
        if cluster is not None:
            cluster.close()


def _connect(address: str):
    from distributed import Client

    try:
        return Client(address, timeout=CONNECT_TIMEOUT_S)
    except (OSError, TimeoutError, ValueError) as exc:
        why = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise ClusterError(f"cannot reach the Dask scheduler at {address} ({why})") from None


class JobPlugin(WorkerPlugin):
    """Puts a job on every worker (and every worker that joins later), under a token."""

    def __init__(self, token: str, job: object, threads: int | None) -> None:
        self.name = f"lamprig-{token}"
        self.token, self.job, self.threads = token, job, threads

    def setup(self, worker=None) -> None:
        from twin import executor

        if self.threads is not None:
            executor.set_thread_count(self.threads)
        _JOBS[self.token] = self.job

    def teardown(self, worker=None) -> None:
        _JOBS.pop(self.token, None)


def held_job(token: str):
    """The job this worker holds under ``token`` (KeyError: the plugin did not run)."""
    return _JOBS[token]


def run_chunk(token: str, points: np.ndarray, keys: np.ndarray):
    """One map chunk on a worker: :func:`twin.maps.predict_chunk` of the held job."""
    from twin.maps import predict_chunk

    return predict_chunk(held_job(token), points, keys)


def run_call(token: str, fn: Callable):
    """``fn(job)`` of the held job on a worker (a prediction)."""
    return fn(held_job(token))


@contextmanager
def placed(client, job: object, threads: int | None) -> Iterator[str]:
    """``job`` on every worker of ``client`` for the duration, by a worker plugin; yields
    its token."""
    plugin = JobPlugin(uuid.uuid4().hex, job, threads)
    client.register_plugin(plugin)
    try:
        yield plugin.token
    finally:
        try:
            client.unregister_worker_plugin(plugin.name)
        except Exception:  # noqa: BLE001 - best effort: the cluster may be gone
            pass


def worker_threads(client, spec: Scheduler) -> int | None:
    """lamprig threads per worker: the cores shared among a local cluster's workers (None:
    the user's workers decide, LAMPRIG_THREADS or their cores)."""
    if not spec.local:
        return None
    return max(1, _cores() // max(1, spec.workers or 1))


def finished(client, futures: list) -> Iterator[tuple[object, object]]:
    """``(future, result)`` of ``futures`` as they finish (an error raises).

    Not ``distributed.as_completed(with_results=True)``: with distributed 2026.11 it lost
    a finished future now and then and waited for it for ever (48 of 49 chunks yielded, all
    49 in memory on the scheduler; dask/distributed#7331 is the same loop), and calling
    ``result()`` inside a plain ``as_completed`` loop raced its queue ("deque mutated during
    iteration"). ``wait(FIRST_COMPLETED)`` and one ``gather`` per batch have neither.
    """
    from distributed import wait

    pending = set(futures)
    while pending:
        ready, pending = wait(pending, return_when="FIRST_COMPLETED")
        batch = list(ready)
        yield from zip(batch, client.gather(batch), strict=True)


def dask_runner(client, threads: int | None = None):
    """A runner for :func:`twin.maps.grid_illuminance` that sends each chunk to ``client``'s
    workers as a task; results come back as they finish, progress counted in points."""
    def run(job, points: np.ndarray, parts: list[np.ndarray], progress=None):
        total, done = sum(len(p) for p in parts), 0
        with placed(client, job, threads) as token:
            futures = [client.submit(run_chunk, token, points[p], p, pure=False,
                                     key=f"lamprig-chunk-{token}-{i}")
                       for i, p in enumerate(parts)]
            which = {f.key: p for f, p in zip(futures, parts, strict=True)}
            try:
                for fut, res in finished(client, futures):
                    part = which[fut.key]
                    done += len(part)
                    if progress is not None:
                        progress(done, total)
                    yield part, res
            finally:
                client.cancel(futures)

    return run
