"""What the commands share: loading a config with its warnings printed, JSON output."""

from __future__ import annotations

import json
import sys
import warnings
from typing import Any

from rig import api
from rig.config import Config
from rig.errors import ConfigWarning


def load(path: str, calibration: str | None = None) -> Config:
    """:func:`rig.api.load`, each warning about the config (e.g. a mesh's dropped faces)
    printed as one ``rig: warning:`` line on stderr."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", ConfigWarning)
        cfg = api.load(path, calibration=calibration)
    for w in caught:
        print(f"rig: warning: {w.message}", file=sys.stderr)
    return cfg


def print_json(obj: Any) -> None:
    print(json.dumps(obj, indent=2))
