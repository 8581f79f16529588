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
#: the compiled modules of twin/_native (setup.py builds them)
MODULES = ("warn", "rays", "shade", "plan", "bounce")


def mode() -> str:
    """The LAMPRIG_NATIVE setting; ValueError naming the variable for any other value."""
    m = os.environ.get("LAMPRIG_NATIVE", "auto").strip().lower() or "auto"
    if m not in MODES:
        raise ValueError(f"environment LAMPRIG_NATIVE={m!r}: expected one of {', '.join(MODES)}")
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


def missing() -> list[str]:
    """The compiled modules that the ``auto`` mode falls back from (not built, or built for
    another Python): what runs slower than it could. Empty under ``off`` and ``require``."""
    if mode() != "auto":
        return []
    out = []
    for name in MODULES:
        try:
            importlib.import_module(f"twin._native.{name}")
        except ImportError:
            out.append(f"twin._native.{name}")
    return out
