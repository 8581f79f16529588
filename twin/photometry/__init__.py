"""Measured photometry (IES LM-63 and EULUMDAT files) as a lamp's intensity distribution.

:func:`read_photometry` reads a file into a :class:`PhotometricTable` (the full table in the
lamp frame, docs/photometry.md); :mod:`twin.photometry.surrogate` fits the Warn lamp closest
to it; :mod:`twin.photometry.models` picks, per lamp, the table or its surrogate for a scene.
"""

from __future__ import annotations

from pathlib import Path

from twin.photometry.errors import PhotometryError
from twin.photometry.eulumdat import read_ldt
from twin.photometry.lm63 import read_ies
from twin.photometry.measured import Measured
from twin.photometry.table import PhotometricTable, relative_intensity, table_from

__all__ = ["Measured", "PhotometricTable", "PhotometryError", "read_measured",
           "read_photometry", "relative_intensity"]


def read_measured(path: str | Path, lamp_set: int = 1) -> Measured:
    """The file's data (IES by its ``IES``/``TILT=`` start, else EULUMDAT by a ``.ldt``
    name); PhotometryError naming the file and what is wrong."""
    p = Path(path)
    if p.suffix.lower() == ".ldt":
        return read_ldt(p, lamp_set)
    if p.suffix.lower() == ".ies":
        return read_ies(p)
    raise PhotometryError(str(path), "unknown photometric file type: expected .ies "
                          "(IES LM-63) or .ldt (EULUMDAT)")


def read_photometry(path: str | Path, lamp_set: int = 1) -> PhotometricTable:
    """The full table of the file at ``path`` (:func:`read_measured`, then
    :func:`twin.photometry.table.table_from`)."""
    return table_from(read_measured(path, lamp_set))
