"""``--scheduler`` for the commands: where `rig map` and `rig predict` compute — in this
process (None), on a local Dask cluster started and stopped here (``local``, ``local:N``)
or on the user's (``tcp://HOST:8786``); see docs/scale.md and :mod:`twin.cluster`."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from contextlib import contextmanager
from functools import partial

from rig.errors import ConfigError, RigError

#: what ``--scheduler`` takes
SCHEDULER_HELP = ("where to compute: local (a Dask cluster of one worker per core, started "
                  "and stopped here), local:N (N workers) or tcp://HOST:8786 (a running "
                  "Dask scheduler); default: in this process")


def check_chunk(chunk: int | None) -> int | None:
    """``chunk`` (points per task) if it is >= 1, else ConfigError naming --chunk."""
    if chunk is not None and chunk < 1:
        raise ConfigError(f"must be >= 1 points, got {chunk}", key="--chunk")
    return chunk


def _spec(scheduler: str):
    try:
        from twin.cluster import parse_scheduler
    except ImportError as exc:
        raise RigError(f"--scheduler needs dask.distributed ({exc}); pip install "
                       f"'lamprig[scale]'") from None
    try:
        return parse_scheduler(scheduler)
    except ValueError as exc:
        raise ConfigError(str(exc), key="--scheduler") from None


@contextmanager
def connected(scheduler: str) -> Iterator[tuple[object, object]]:
    """(client, parsed scheduler) for ``scheduler``; a local cluster lives for the block.
    A scheduler that cannot be reached is a RigError (one line)."""
    from twin.cluster import ClusterError, client_for

    spec = _spec(scheduler)
    try:
        with client_for(spec) as client:
            yield client, spec
    except ClusterError as exc:
        raise RigError(str(exc)) from None


@contextmanager
def map_runner(scheduler: str | None) -> Iterator[Callable | None]:
    """A runner for :func:`twin.maps.grid_illuminance` (None: in this process)."""
    if scheduler is None:
        yield None
        return
    from twin.cluster import dask_runner, worker_threads

    with connected(scheduler) as (client, spec):
        yield dask_runner(client, worker_threads(client, spec))


def call_on_cluster(scheduler: str, job: object, fn: Callable, *args, **kwargs):
    """``fn(job, *args, **kwargs)`` as one task on a worker of ``scheduler`` (``job`` sent
    once, by a worker plugin; ``fn`` a module-level function, pure)."""
    from twin.cluster import placed, run_call, worker_threads

    with connected(scheduler) as (client, spec):
        with placed(client, job, worker_threads(client, spec)) as token:
            fut = client.submit(run_call, token, partial(apply_to_job, fn, args, kwargs),
                                pure=False)
            try:
                return fut.result()
            finally:
                fut.cancel()


def apply_to_job(fn: Callable, args: tuple, kwargs: dict, job: object):
    """``fn(job, *args, **kwargs)`` (what :func:`call_on_cluster` runs on the worker)."""
    return fn(job, *args, **kwargs)
