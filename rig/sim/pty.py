"""The device end of a pseudo-terminal, served by a thread: what every simulated serial
device (the DMX widget, the RTU line) shares.

Subclasses implement :meth:`_run`, which reads :attr:`master` until :attr:`_stop` is set;
clients open :attr:`path` (e.g. with pyserial). Both ends are raw with echo off, so a client
sees only the device's replies.
"""

from __future__ import annotations

import os
import threading
import tty
from typing import Self


class PtyDevice:
    """Start/stop (or ``with``) a simulated device on a fresh pty."""

    #: the serving thread's name (the pty path is appended)
    thread_name = "pty-sim"

    def __init__(self) -> None:
        self.master, self.slave = os.openpty()
        tty.setraw(self.master)
        tty.setraw(self.slave)
        self.path = os.ttyname(self.slave)
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    def start(self) -> Self:
        self._thread = threading.Thread(target=self._run, name=f"{self.thread_name} {self.path}",
                                        daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        if self._thread:
            self._thread.join(2.0)
        for fd in (self.master, self.slave):
            try:
                os.close(fd)
            except OSError:
                pass

    def __enter__(self) -> Self:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def _run(self) -> None:
        raise NotImplementedError
