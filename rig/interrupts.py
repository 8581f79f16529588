"""Ctrl-C (SIGINT) and SIGTERM, held where an interruption would do harm.

A Python program interrupted at an arbitrary bytecode is in an arbitrary state: a module
half imported (later imports then fail with unrelated errors), a thread half started, a lamp
committed while its neighbour is not. So the places that must not be cut hold these signals
and look at them when they are safe again:

- the start-up of a command (imports, reading the config, binding servers): a signal there
  becomes a one-line error, exit status 2, with nothing done;
- the commit phase of `rig apply`: every commit is sent, then the apply stops and reports
  what each lamp really holds.

Outside those blocks, :func:`interrupt_on_term` makes SIGTERM (what a service manager
sends) raise :class:`Interrupted` like Ctrl-C does, so every phase handles both alike.
"""

from __future__ import annotations

import signal
import threading
from collections.abc import Iterator
from contextlib import contextmanager

HELD = (signal.SIGINT, signal.SIGTERM)


class Interrupted(KeyboardInterrupt):
    """Ctrl-C or SIGTERM; ``signum`` says which (exit status 128 + signum by convention).
    ``result``: what the interrupted work leaves behind, when it says (e.g. an ApplyResult)."""

    def __init__(self, message: str = "", signum: int = signal.SIGINT) -> None:
        super().__init__(message)
        self.signum = signum
        self.result: object = None

    @property
    def exit_status(self) -> int:
        return 128 + int(self.signum)


def _main_thread() -> bool:
    return threading.current_thread() is threading.main_thread()


@contextmanager
def held(signums: tuple[int, ...] = HELD) -> Iterator[list[int]]:
    """Hold ``signums`` until the block ends; yields the list of those that arrived (in
    order). Signal handlers exist only in the main thread: elsewhere nothing is held."""
    hits: list[int] = []
    if not _main_thread():
        yield hits
        return
    old = {s: signal.signal(s, lambda n, _f: hits.append(n)) for s in signums}
    try:
        yield hits
    finally:
        for s, h in old.items():
            signal.signal(s, h)


def _raise(signum: int, _frame: object) -> None:
    raise Interrupted("", signum)


@contextmanager
def interrupt_on_term() -> Iterator[None]:
    """Inside the block, SIGINT and SIGTERM raise :class:`Interrupted` (main thread only)."""
    if not _main_thread():
        yield
        return
    old = {s: signal.signal(s, _raise) for s in HELD}
    try:
        yield
    finally:
        for s, h in old.items():
            signal.signal(s, h)
