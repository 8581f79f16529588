"""Which kernels run: the compiled ones of twin/_native (C, built by ``pip install``) or the
numpy ones they replace.

``LAMPRIG_NATIVE`` (environment): ``auto`` (default) uses a compiled kernel when it was built
and numpy otherwise; ``off`` always numpy (the reference path, for comparison); ``require``
fails at import when a compiled kernel is missing (scripts/test sets it, so CI notices a
build that stopped working). Both paths run the same tests (tests/twin/test_native.py).

A kernel that reads the lamps' packed rows (``warn``, ``shade``) exports its row width
``K`` (``TWIN_WARN_K`` of warn_kernel.h); :func:`load` compares it with the Python side's
(``twin.direct.PACKED_K``) at import, so a build left from before a column was added is
named as stale with the remedy (an ImportError under ``require``; numpy and a warning under
``auto``) instead of failing later on its first call with a confusing row error.
"""

from __future__ import annotations

import importlib
import os
import warnings
from types import ModuleType

MODES = ("auto", "off", "require")
#: the compiled modules of twin/_native (setup.py builds them)
MODULES = ("warn", "rays", "shade", "plan", "bounce")
#: how to bring a stale build up to date (setup.py)
REBUILD = "run `python setup.py build_ext --inplace` (or reinstall the package)"


class StaleBuild(ImportError):
    """A compiled module built from older C sources than the Python beside it."""


class StaleBuildWarning(RuntimeWarning):
    """Under ``auto``: a stale compiled module was left for the numpy kernel."""


#: module name → why it is stale, for every stale build left for numpy under ``auto``
STALE: dict[str, str] = {}


def mode() -> str:
    """The LAMPRIG_NATIVE setting; ValueError naming the variable for any other value."""
    m = os.environ.get("LAMPRIG_NATIVE", "auto").strip().lower() or "auto"
    if m not in MODES:
        raise ValueError(f"environment LAMPRIG_NATIVE={m!r}: expected one of {', '.join(MODES)}")
    return m


def load(name: str, packed_k: int | None = None) -> ModuleType | None:
    """The compiled module ``twin._native.<name>``, or None when it is off or not built.

    With ``packed_k`` (twin.direct.PACKED_K) the module's ``K`` must equal it: a stale build
    raises :class:`StaleBuild` under ``require`` and is left for numpy, with a
    :class:`StaleBuildWarning` saying so (and an entry in :data:`STALE`), under ``auto``."""
    m = mode()
    if m == "off":
        return None
    try:
        mod = importlib.import_module(f"twin._native.{name}")
    except ImportError:
        if m == "require":
            raise
        return None
    why = stale(mod, packed_k)
    if why is None:
        return mod
    if m == "require":
        raise StaleBuild(why)
    STALE[mod.__name__] = why
    warnings.warn(why + "; using the numpy kernel meanwhile", StaleBuildWarning, stacklevel=2)
    return None


def stale(mod: ModuleType, packed_k: int | None) -> str | None:
    """The one-line reason ``mod`` is a stale build (its packed lamp row width ``K`` is not
    ``packed_k``), or None when it is current or reads no packed rows."""
    if packed_k is None or getattr(mod, "K", None) == packed_k:
        return None
    return (f"stale build: {mod.__name__} reads packed lamp rows of "
            f"{getattr(mod, 'K', 'unknown')} values, twin.direct.PACKED_K is {packed_k}: "
            f"{REBUILD}")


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
