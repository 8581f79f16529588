"""The [[lamps]] keys of a lamp described by a photometric file (docs/photometry.md).

    photometry = "fixtures/fresnel.ies"   # or .ldt; relative to the config file
    photometry_model = "auto"             # "table" | "warn" | "auto" (default "table")
    photometry_lamp_set = 1               # EULUMDAT: which lamp set scales cd/klm (default 1)
    intensity_scale = 1.0                 # a factor on the file's intensities (default 1)

The file gives the intensity, so ``intensity_cd``, ``concentration`` and ``beam_deg`` are
refused with it. A file that cannot be read is a one-line ConfigError naming the config, the
lamp, the key and what is wrong with the file.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

from rig.section import Section
from twin.photometry import PhotometryError, read_photometry
from twin.photometry.tilt import as_tilt_factors
from twin.scene import Lamp

MODELS = ("table", "warn", "auto")


def resolve_path(s: Section, raw: str) -> Path:
    """``raw`` relative to the config file's folder (absolute paths as they are)."""
    p = Path(raw).expanduser()
    if not p.is_absolute() and s.file and not s.file.startswith("<"):
        p = Path(s.file).resolve().parent / p
    return p


def photometric_lamp(s: Section, name: str, position: tuple, aim: tuple, up: tuple,
                     shaping: Callable[[Section], dict[str, Any]], extra: set[str]) -> Lamp:
    """The :class:`Lamp` of a [[lamps]] table with a ``photometry`` key; ``shaping`` reads
    the keys every lamp takes (cone, doors, flaps, ...), ``extra`` the keys later stages read."""
    for key in ("intensity_cd", "concentration", "beam_deg"):
        if s.has(key):
            raise s.error(key, "the photometry file gives the intensity: remove this key "
                          "(intensity_scale scales the file)")
    raw = s.string("photometry")
    model = s.string("photometry_model", "table", choices=MODELS)
    lamp_set = int(s.number("photometry_lamp_set", 1, lo=1))
    scale = s.number("intensity_scale", 1.0, lo=0.0, lo_open=True)
    try:
        table = read_photometry(resolve_path(s, raw), lamp_set)
    except PhotometryError as exc:
        raise s.error("photometry", f"{raw}: {exc.reason}") from None
    color = s.vector("color", (1.0, 1.0, 1.0), lo=0.0)
    if sum(color) == 0.0:
        raise s.error("color", "must not be black (0, 0, 0)")
    radius = s.number("radius_m", table.measured.opening_radius_m(), lo=0.0)
    # IES tilt data travel with the lamp: the factor follows its aim (twin.photometry.tilt)
    lamp = Lamp(name=name, position=position, aim=aim, up=up,
                intensity_cd=table.peak_cd * scale, concentration=0.0, color=color,
                radius_m=radius, photometry=table, photometry_model=model,
                tilt_factors=as_tilt_factors(table.measured.tilt), **shaping(s))
    s.finish(extra_allowed=extra)
    return lamp
