"""Which kernels run: the compiled ones of twin/_native (C, built by ``pip install``) or the
numpy ones they replace.

``LAMPRIG_NATIVE`` (environment): ``auto`` (default) uses a compiled kernel when it was built
and numpy otherwise; ``off`` always numpy (the reference path, for comparison); ``require``
fails at import when a compiled kernel is missing (scripts/test sets it, so CI notices a
build that stopped working). Both paths run the same tests (tests/twin/test_native.py).
"""

from __future__ import annotations

import importlib
import os
from types import ModuleType

MODES = ("auto", "off", "require")


def mode() -> str:
    m = os.environ.get("LAMPRIG_NATIVE", "auto").strip().lower() or "auto"
    if m not in MODES:
        raise ValueError(f"LAMPRIG_NATIVE={m!r}: expected one of {', '.join(MODES)}")
    return m


def load(name: str) -> ModuleType | None:
    """The compiled module ``twin._native.<name>``, or None when it is off or not built."""
    m = mode()
    if m == "off":
        return None
    try:
        return importlib.import_module(f"twin._native.{name}")
    except ImportError:
        if m == "require":
            raise
        return None
