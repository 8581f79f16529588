"""The firmware simulator for the `lampnode_firmware` fixture, built on first use.

:func:`firmware_simulator` finds lampnode-sim: ``$LAMPRIG_FIRMWARE_SIM`` when set (a
prebuilt binary), else a build of the firmware sources next to the installed package
(``firmware/``) made with cmake into a cache directory (``$LAMPRIG_CACHE``, else
``$XDG_CACHE_HOME/lamprig``, else ``~/.cache/lamprig``) under a name that hashes the
sources, so an edit rebuilds and an unchanged tree is built once per machine (a file lock
keeps parallel test runs from building it twice). The build is a Release one without
sanitizers: the fixture is for testing controllers, not the firmware.
"""

from __future__ import annotations

import fcntl
import hashlib
import os
import shutil
import subprocess
from pathlib import Path
from typing import NamedTuple

SOURCES = Path(__file__).resolve().parents[2] / "firmware"
TARGET = "lampnode-sim"


class Found(NamedTuple):
    """``path`` of the simulator, or None and ``why`` not (``skip``: nothing to build it
    with here, as opposed to a build that failed)."""

    path: Path | None
    why: str = ""
    skip: bool = False


def cache_dir() -> Path:
    """Where builds are kept (see the module docstring)."""
    if os.environ.get("LAMPRIG_CACHE"):
        return Path(os.environ["LAMPRIG_CACHE"])
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "lamprig"


def source_hash(root: Path = SOURCES) -> str:
    """A short hash of the sources the simulator is built from."""
    h = hashlib.sha256()
    for sub in ("CMakeLists.txt", "src", "include", "port/host"):
        for f in sorted((root / sub).rglob("*")) if (root / sub).is_dir() else [root / sub]:
            if f.is_file():
                h.update(str(f.relative_to(root)).encode() + b"\0" + f.read_bytes())
    return h.hexdigest()[:16]


def _missing_tools() -> str:
    need = [t for t in ("cmake",) if shutil.which(t) is None]
    if not any(shutil.which(c) for c in (os.environ.get("CC") or "cc", "gcc", "clang")):
        need.append("a C compiler (cc)")
    return " and ".join(need)


def firmware_simulator() -> Found:
    """The lampnode-sim to run (see the module docstring)."""
    given = os.environ.get("LAMPRIG_FIRMWARE_SIM")
    if given:
        ok = os.access(given, os.X_OK)
        return Found(Path(given) if ok else None,
                     "" if ok else f"LAMPRIG_FIRMWARE_SIM={given} is not an executable")
    if not (SOURCES / "CMakeLists.txt").is_file():
        return Found(None, f"the firmware sources are not installed ({SOURCES} missing)", True)
    if missing := _missing_tools():
        return Found(None, f"building the firmware simulator needs {missing}", True)
    build = cache_dir() / f"lampnode-sim-{source_hash()}"
    binary = build / TARGET
    build.parent.mkdir(parents=True, exist_ok=True)
    with open(build.parent / "build.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if not binary.is_file():
            why = _build(build)
            if why:
                return Found(None, why)
    return Found(binary)


def _build(build: Path) -> str:
    """Configure and build lampnode-sim into ``build``; '' or the failure's last lines."""
    steps = [["cmake", "-S", str(SOURCES), "-B", str(build), "-DCMAKE_BUILD_TYPE=Release",
              "-DLN_SANITIZE=OFF"],
             ["cmake", "--build", str(build), "--target", TARGET, "-j", "2"]]
    for step in steps:
        run = subprocess.run(step, capture_output=True, text=True)
        if run.returncode != 0:
            tail = " | ".join((run.stdout + run.stderr).strip().splitlines()[-5:])
            return f"building the firmware simulator failed ({' '.join(step[:2])}): {tail}"
    return ""
