"""Child processes that do not outlive the process that started them.

:func:`die_with_parent` is a ``preexec_fn`` for :class:`subprocess.Popen`: on Linux it asks
the kernel (``prctl(PR_SET_PDEATHSIG, SIGTERM)``) to send the child SIGTERM when its parent
dies, so a simulator started by a test (or the firmware started by `rig sim`) stops even
when its parent is killed without cleaning up. Elsewhere it does nothing.
"""

from __future__ import annotations

import ctypes
import signal
import sys

PR_SET_PDEATHSIG = 1


def die_with_parent() -> None:
    """Run in the child between fork and exec: SIGTERM it when the parent dies (Linux)."""
    if not sys.platform.startswith("linux"):
        return
    try:
        ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, int(signal.SIGTERM))
    except (OSError, AttributeError):
        pass
