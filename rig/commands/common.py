"""What the commands share: loading a config with its warnings printed (and Ctrl-C held
meanwhile), JSON output."""

from __future__ import annotations

import json
import sys
import warnings
from typing import Any

from rig import api
from rig.config import Config
from rig.errors import ConfigError, ConfigWarning
from rig.interrupts import held


def load(path: str, calibration: str | None = None) -> Config:
    """:func:`rig.api.load`, each warning about the config (e.g. a mesh's dropped faces)
    printed as one ``rig: warning:`` line on stderr. Ctrl-C and SIGTERM are held while it
    reads (an import or a mesh read cut short breaks later ones, as in `rig apply`): a
    signal there is a ConfigError naming the file, with nothing done."""
    with held() as hits, warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", ConfigWarning)
        cfg = api.load(path, calibration=calibration)
    for w in caught:
        print(f"rig: warning: {w.message}", file=sys.stderr)
    if hits:
        raise ConfigError("interrupted while reading the config; nothing was done", file=path)
    return cfg


def print_json(obj: Any) -> None:
    print(json.dumps(obj, indent=2))
