"""Small dense linear algebra on one BLAS thread.

The planner's linear algebra is small (tens of unknowns, a few thousand rows) and called
thousands of times per plan. OpenBLAS splits even such calls over its threads, and on a busy
machine each hand-off between them costs more than the arithmetic: measured on the
project's 2-core host, one L-BFGS-B step (``scipy.optimize`` setulb, 72 unknowns) took
0.5–3.6 ms with two BLAS threads and 8 µs with one. :func:`one_blas_thread` holds every
loaded BLAS to one thread for the duration of a ``with`` block (threadpoolctl), and restores
the previous counts after it. It is process-wide: other threads' BLAS calls run on one
thread too meanwhile. Seen with OpenBLAS 0.3.30: a count set from another thread after one
set from the main thread is ignored, so the limit takes effect reliably when the block is
entered on the main thread (where the CLI and a notebook call the planner).
"""

from __future__ import annotations

import contextlib
import threading
from collections.abc import Iterator

_CONTROLLER = None
_LOCK = threading.Lock()
_DEPTH = 0
_LIMITER = None


def _controller():
    """The threadpoolctl controller, made once (it inspects the loaded libraries, ~7 ms)."""
    global _CONTROLLER
    if _CONTROLLER is None:
        from threadpoolctl import ThreadpoolController

        _CONTROLLER = ThreadpoolController()
    return _CONTROLLER


@contextlib.contextmanager
def one_blas_thread() -> Iterator[None]:
    """Every BLAS on one thread inside the block; blocks nest and may overlap across threads
    (the limit is set by the first to enter and lifted by the last to leave)."""
    global _DEPTH, _LIMITER
    with _LOCK:
        if _DEPTH == 0:
            _LIMITER = _controller().limit(limits=1, user_api="blas")
        _DEPTH += 1
    try:
        yield
    finally:
        with _LOCK:
            _DEPTH -= 1
            if _DEPTH == 0 and _LIMITER is not None:
                _LIMITER.restore_original_limits()
                _LIMITER = None
