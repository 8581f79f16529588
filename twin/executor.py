"""The twin's one pool of worker threads, shared by every parallel loop (the Warn kernel's
chunks, the renderer's work items, the planner's lamp columns, the Embree caster's queries).

Notes
-----
numpy, the compiled kernels of twin/_native and embreex release the GIL, so threads use
every core. The thread count is one number for the process:

- ``--threads N`` on the command line (:func:`set_thread_count`), else
- the environment variable ``LAMPRIG_THREADS`` (an integer >= 1), else
- the CPU cores this process may run on.

Work submitted from one of the pool's own threads runs inline on that thread: a work item
never waits on the pool, so nested parallel loops (a render chunk calling the Warn kernel)
cannot deadlock and do not oversubscribe the cores. Results come back in the order of the
items, so a parallel loop gives the same numbers as the serial one.
"""

from __future__ import annotations

import os
import threading
from collections import deque
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import Future, ThreadPoolExecutor
from typing import TypeVar

T = TypeVar("T")
R = TypeVar("R")

#: the environment variable of the thread count
ENV = "LAMPRIG_THREADS"

_lock = threading.Lock()
_pool: ThreadPoolExecutor | None = None
_pool_size = 0
_override: int | None = None
_local = threading.local()


def _cores() -> int:
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):
        return max(1, os.cpu_count() or 1)


def parse_threads(text: str, where: str) -> int:
    """A thread count from text; ValueError naming ``where`` unless it is an integer >= 1."""
    try:
        n = int(text.strip())
    except ValueError:
        n = 0
    if n < 1:
        raise ValueError(f"{where}={text!r}: expected an integer >= 1 (worker threads)")
    return n


def thread_count() -> int:
    """The worker threads of the process [1] (see the module Notes)."""
    if _override is not None:
        return _override
    env = os.environ.get(ENV, "").strip()
    return parse_threads(env, f"environment {ENV}") if env else _cores()


def set_thread_count(n: int | None) -> None:
    """Use ``n`` worker threads from now on (None: back to LAMPRIG_THREADS or the cores)."""
    global _override
    if n is not None and n < 1:
        raise ValueError(f"threads must be >= 1, got {n}")
    _override = n


def in_worker() -> bool:
    """Whether the calling thread is one of the pool's (its work then runs inline)."""
    return getattr(_local, "worker", False)


def _mark_worker() -> None:
    _local.worker = True


def _shared_pool() -> ThreadPoolExecutor:
    """The pool, made on first use and made again when the thread count changed."""
    global _pool, _pool_size
    n = thread_count()
    with _lock:
        if _pool is None or _pool_size != n:
            old, _pool, _pool_size = _pool, ThreadPoolExecutor(
                n, thread_name_prefix="lamprig", initializer=_mark_worker), n
            if old is not None:
                old.shutdown(wait=False)
        return _pool


def lanes(threads: int | None = None) -> int:
    """How many threads a parallel loop asked for ``threads`` (None: all) really gets: 1 on
    a worker thread, else at most :func:`thread_count`."""
    if in_worker():
        return 1
    n = thread_count()
    return n if threads is None else max(1, min(threads, n))


def map_ordered(fn: Callable[[T], R], items: Iterable[T], threads: int | None = None,
                ) -> Iterator[R]:
    """``fn`` over ``items`` on up to ``threads`` worker threads (None: all of them),
    yielding the results in the order of the items; inline on one thread or a worker."""
    items = list(items)
    k = min(lanes(threads), len(items))
    if k <= 1:
        return map(fn, items)
    return _windowed(_shared_pool(), fn, items, k)


def _windowed(pool: ThreadPoolExecutor, fn: Callable[[T], R], items: list[T],
              k: int) -> Iterator[R]:
    """At most k items in flight (all of them when k is the pool's size), in order."""
    if k >= _pool_size:
        futures = [pool.submit(fn, x) for x in items]
        for f in futures:
            yield f.result()
        return
    window: deque[Future] = deque()
    rest = iter(items)
    for x in rest:
        window.append(pool.submit(fn, x))
        if len(window) == k:
            break
    while window:
        res = window.popleft().result()
        nxt = next(rest, _END)
        if nxt is not _END:
            window.append(pool.submit(fn, nxt))
        yield res


_END = object()


def run_lanes(worker: Callable[[], None], threads: int | None = None) -> None:
    """Run ``worker()`` on :func:`lanes` threads at once and wait for all of them: for
    workers that take their items from a shared position themselves (guided chunks)."""
    k = lanes(threads)
    if k <= 1:
        worker()
        return
    for _ in map_ordered(lambda _: worker(), range(k), k):
        pass
