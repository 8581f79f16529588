"""Child processes that do not outlive the process that started them.

:func:`die_with_parent` is a ``preexec_fn`` for :class:`subprocess.Popen`: on Linux it asks
the kernel (``prctl(PR_SET_PDEATHSIG, SIGTERM)``) to send the child SIGTERM when its parent
dies, so a simulator started by a test (or the firmware started by `rig sim`) stops even
when its parent is killed without cleaning up. Elsewhere it does nothing.
:func:`stop_process` ends one (a signal, then a kill); :class:`LineReader` reads its stdout
line by line with a timeout.
"""

from __future__ import annotations

import ctypes
import os
import select
import signal
import subprocess
import sys
import time

PR_SET_PDEATHSIG = 1


def die_with_parent() -> None:
    """Run in the child between fork and exec: SIGTERM it when the parent dies (Linux)."""
    if not sys.platform.startswith("linux"):
        return
    try:
        ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, int(signal.SIGTERM))
    except (OSError, AttributeError):
        pass


def stop_process(proc: subprocess.Popen, sig: int = signal.SIGTERM, timeout: float = 5.0
                 ) -> int:
    """Signal ``proc`` (unless it has exited), kill it if it has not ended within
    ``timeout`` [s], close its stdin and stdout pipes; its exit status."""
    if proc.poll() is None:
        proc.send_signal(sig)
        try:
            proc.wait(timeout)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
    for f in (proc.stdin, proc.stdout):
        if f is not None:
            f.close()
    return proc.returncode


class LineReader:
    """Lines of a child's stdout read with a timeout: os.read on the pipe, never a
    buffered reader (whose buffer select cannot see)."""

    def __init__(self, proc: subprocess.Popen) -> None:
        self.fd, self.buf = proc.stdout.fileno(), b""

    def next(self, timeout: float) -> str | None:
        """The next line, stripped, within ``timeout`` [s]; '' at the end of the output,
        None when nothing came in time."""
        deadline = time.monotonic() + timeout
        while b"\n" not in self.buf:
            left = deadline - time.monotonic()
            if left <= 0 or not select.select([self.fd], [], [], left)[0]:
                return None
            chunk = os.read(self.fd, 65536)
            if not chunk:
                return ""
            self.buf += chunk
        line, _, self.buf = self.buf.partition(b"\n")
        return line.decode("utf-8", "replace").strip()
