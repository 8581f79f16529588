"""The journal of a cue not yet confirmed on every lamp: what `rig apply --recover` brings
the rig to.

Just before its commit phase an apply records, per lamp of the cue, the device values it
commands (merged with the lamps an earlier unfinished cue left behind: this cue's values
win). After the apply, every lamp whose read-back shows the new cue leaves the journal; the
file is removed when no lamp is left. So the journal always holds exactly the lamps whose
cue is not confirmed — those a failed or interrupted commit phase left on the old cue or in
an unknown state — and ``--recover`` rolls them forward.

One journal per rig, named by the identities of the rig's buses (every patched lamp's
effective bus, as :func:`rig.buslock.bus_identity` names them), in ``$LAMPRIG_STATE_DIR``
(default ``$XDG_STATE_HOME/lamprig``, i.e. ``~/.local/state/lamprig``). Written through a
temporary file that is fsynced before the rename, and the directory fsynced after it (and
after a removal), so a crashed process or a power cut leaves the old journal or the new one,
never a torn or empty file, and a journal written before the commit phase is on disk when
the commits go out. The in-process ``sim`` rig keeps none.
"""

from __future__ import annotations

import datetime as dt
import hashlib
import json
import os
from pathlib import Path
from typing import Any

from rig.buslock import bus_identity

VERSION = 1


def state_dir() -> Path:
    """``$LAMPRIG_STATE_DIR``, else ``$XDG_STATE_HOME/lamprig`` (``~/.local/state``)."""
    if d := os.environ.get("LAMPRIG_STATE_DIR"):
        return Path(d)
    base = os.environ.get("XDG_STATE_HOME") or Path.home() / ".local" / "state"
    return Path(base) / "lamprig"


def journal_path(urls: list[str]) -> Path | None:
    """The journal of the rig whose buses are ``urls``; None for the in-process sim."""
    names = sorted({n for n in map(bus_identity, urls) if n is not None})
    if not names:
        return None
    key = hashlib.sha1("\n".join(names).encode()).hexdigest()[:16]
    return state_dir() / f"journal-{key}.json"


def read_journal(path: Path) -> dict[str, dict[str, Any]]:
    """Lamp → {"address", "commanded"} of the unconfirmed lamps ({} when none). A journal
    that cannot be read raises ValueError with the reason."""
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        return {}
    except (OSError, UnicodeError, json.JSONDecodeError) as exc:
        raise ValueError(f"cannot read the journal: {exc}") from None
    if not isinstance(data, dict) or data.get("version") != VERSION or not isinstance(
            data.get("lamps"), dict):
        raise ValueError(f"not a version-{VERSION} lamprig journal")
    return data["lamps"]


def write_journal(path: Path, lamps: dict[str, dict[str, Any]], config: str) -> None:
    """Record ``lamps`` (removing the file when there are none)."""
    if not lamps:
        if path.exists():
            path.unlink(missing_ok=True)
            _sync_dir(path.parent)
        return
    path.parent.mkdir(parents=True, exist_ok=True)
    when = dt.datetime.now(dt.UTC).strftime("%Y-%m-%d %H:%M:%S UTC")
    tmp = path.with_suffix(f".{os.getpid()}.tmp")
    text = json.dumps({"version": VERSION, "written": when, "config": config,
                       "lamps": lamps}, indent=1)
    with open(tmp, "w", encoding="utf-8") as f:
        f.write(text)
        f.flush()
        os.fsync(f.fileno())  # the data on disk before the rename makes it the journal
    os.replace(tmp, path)
    _sync_dir(path.parent)


def _sync_dir(directory: Path) -> None:
    """fsync ``directory`` so a rename or removal in it survives a power cut (where the
    platform allows opening a directory)."""
    try:
        fd = os.open(directory, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:  # some filesystems refuse fsync on a directory: nothing more to do
        pass
    finally:
        os.close(fd)
