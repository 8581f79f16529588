"""What a photometric file says, in one form for both formats (IES LM-63 and EULUMDAT).

Angles in degrees as the file gives them, intensities in candela [cd] with every factor of
the file applied (IES: multiplier × ballast factor (× ballast-lamp factor before LM-63-2002);
EULUMDAT: cd/klm × the chosen lamp set's flux / 1000 × the conversion factor). The tilt
factors of an IES ``TILT=INCLUDE`` or tilt file are kept apart: they depend on how the lamp
is aimed (:mod:`twin.photometry.tilt`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import numpy as np

Kind = Literal["C", "B", "A"]


@dataclass(frozen=True, eq=False)
class Measured:
    """One file's photometry.

    ``kind`` the photometric type: "C" (``horizontal`` = C [°] about the aim, ``vertical`` =
    γ [°] from the aim), "B" (``horizontal`` = H [°] lateral, ``vertical`` = V [°] about the
    lamp's +x axis), "A" (``horizontal`` = H [°] about the lamp's +y axis, ``vertical`` =
    V [°] elevation); ``candela`` (n_horizontal, n_vertical) [cd]; ``flux_lm`` the
    luminaire flux the file states [lm] (None when it states none); ``lamp_flux_lm`` the bare
    lamps' flux [lm] (None for absolute photometry); ``opening_m`` width, length, height of
    the luminous opening [m] (negative width/length: round, as LM-63 defines);
    ``tilt`` (angles [°], factors [1]) or None; ``keywords`` the header's keywords.
    """

    file: str
    format: str
    kind: Kind
    horizontal: np.ndarray
    vertical: np.ndarray
    candela: np.ndarray
    flux_lm: float | None = None
    lamp_flux_lm: float | None = None
    opening_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    tilt: tuple[np.ndarray, np.ndarray] | None = None
    tilt_geometry: int = 1
    keywords: dict[str, str] = field(default_factory=dict)

    @property
    def name(self) -> str:
        """A label for the fixture: the catalogue number, the luminaire, or the file name."""
        for k in ("LUMCAT", "LUMINAIRE"):
            if self.keywords.get(k):
                return self.keywords[k]
        return self.file.rsplit("/", 1)[-1]

    def opening_radius_m(self) -> float:
        """Radius [m] of the disc of the same area as the luminous opening (0: a point).
        LM-63: a negative width and length is a round opening (circle or ellipse)."""
        w, ln, _ = self.opening_m
        if w == 0.0 or ln == 0.0:
            w = ln = w or ln  # one dimension given: a circle or square of it
        if w == 0.0:
            return 0.0
        area = np.pi * abs(w) * abs(ln) / 4 if (w < 0 or ln < 0) else abs(w) * abs(ln)
        return float(np.sqrt(area / np.pi))


def check_angles(file: str, what: str, ang: np.ndarray) -> None:
    """PhotometryError unless ``ang`` increases strictly (the one thing both formats need)."""
    from twin.photometry.errors import PhotometryError

    bad = np.flatnonzero(np.diff(ang) <= 0)
    if len(bad):
        i = int(bad[0])
        raise PhotometryError(file, f"{what} angles do not increase: {ang[i]:g} then "
                              f"{ang[i + 1]:g} (entries {i + 1} and {i + 2})")


def check_candela(file: str, cd: np.ndarray, horizontal: np.ndarray,
                  vertical: np.ndarray) -> None:
    """PhotometryError for a negative or non-finite intensity, naming where it is."""
    from twin.photometry.errors import PhotometryError

    bad = np.argwhere(~(cd >= 0) | ~np.isfinite(cd))
    if len(bad):
        i, j = (int(v) for v in bad[0])
        raise PhotometryError(file, f"negative or invalid candela value {cd[i, j]:g} at "
                              f"horizontal {horizontal[i]:g}°, vertical {vertical[j]:g}°")
