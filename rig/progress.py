"""A progress bar on a terminal for work that runs longer than a second or two.

Quiet when the stream is not a terminal or when the caller says so (``--json``), and silent
for work that finishes within ``delay_s``: the bar appears only once that much time has
passed. rig.apply has its own motion display; this is the general one.

    with Progress("render", enabled=not args.json) as bar:
        twin_function(..., progress=bar.update)     # update(done, total)
"""

from __future__ import annotations

import sys
import time
from typing import TextIO

WIDTH = 30


class Progress:
    def __init__(self, label: str, *, enabled: bool = True, stream: TextIO | None = None,
                 delay_s: float = 1.0, min_interval_s: float = 0.1,
                 unit: str | None = None) -> None:
        """``unit``: the work units' name ("points"): the bar then shows done/total and the
        rate per second too."""
        self.label = label
        self.unit = unit
        self.stream = stream if stream is not None else sys.stderr
        self.enabled = enabled and _isatty(self.stream)
        self.delay_s, self.min_interval_s = delay_s, min_interval_s
        self.t0 = time.monotonic()
        self._last = 0.0
        self._shown = False

    def update(self, done: int, total: int) -> None:
        """Show ``done`` of ``total`` work units (called from any thread)."""
        if not self.enabled or total <= 0:
            return
        now = time.monotonic()
        el = now - self.t0
        if el < self.delay_s or (now - self._last < self.min_interval_s and done < total):
            return
        self._last = now
        frac = min(1.0, max(0.0, done / total))
        fill = int(round(WIDTH * frac))
        eta = el * (1 - frac) / frac if frac > 0 else float("nan")
        tail = f" {el:5.1f} s" + (f", ~{eta:.0f} s left" if 0 < frac < 1 else "")
        if self.unit:
            tail = f" {done}/{total} {self.unit}, {done / el:.3g}/s," + tail
        self.stream.write(f"\r\033[K{self.label} [{'#' * fill}{'.' * (WIDTH - fill)}] "
                          f"{100 * frac:3.0f}%{tail}")
        self.stream.flush()
        self._shown = True

    def close(self) -> None:
        if self._shown:
            self.stream.write("\r\033[K")
            self.stream.flush()
            self._shown = False

    def __enter__(self) -> Progress:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _isatty(stream: TextIO) -> bool:
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError):
        return False
