"""Reading EULUMDAT photometric files (.ldt).

Parsed here for the reasons given in :mod:`twin.photometry.lm63` (one-line errors, every
symmetry, several lamp sets); eulumdat-py (``pyldt``) is the independent reader of the
tests.

Notes
-----
EULUMDAT has a fixed line order (one value a line): 1 company, 2 type indicator Ityp,
3 symmetry indicator Isym (0 none, 1 about the vertical axis, 2 about the C0–C180 plane,
3 about the C90–C270 plane, 4 about both), 4 Mc (C planes in 0–360°), 5 Dc, 6 Ng (γ angles),
7 Dg, 8–12 report, luminaire, number, file name, date, 13–15 luminaire length, width,
height [mm], 16–17 luminous area length (diameter), width [mm], 18–21 luminous area heights,
22 downward flux fraction [%], 23 LORL light output ratio [%], 24 conversion factor for the
intensities, 25 tilt during measurement [°], 26 n lamp sets, then each set's six lines
together (26a–26f: number of lamps, type, total flux [lm], colour, colour rendering, watts;
set 1's six, then set 2's: as published files (a Tulux file with two sets) and the
eulumdat-py and eulumdat readers lay them out), 10 direct ratios,
Mc C angles, Ng γ angles, and the intensities [cd/klm], γ fastest, for the C planes the
symmetry keeps. The format's index table gives them as 1-based plane indices Mc1…Mc2 of
the list C_i = (i − 1)·Dc: Isym 0 1…Mc; 1 1…1; 2 1…Mc/2 + 1 (C0…C180); 4 1…Mc/4 + 1
(C0…C90); 3 Mc1 = 3·Mc/4 + 1 … Mc2 = Mc1 + Mc/2, wrapping past Mc, i.e. C270, C270 + Dc,
…, C360 = C0, …, C90 (Mc/2 + 1 planes, in that order in the file).

Isym 3 is kept as the planes C90…C270 (the horizontal range LM-63 uses for the same
symmetry). With Dc = 360°/Mc, stored plane k = 0…Mc/2 is at C = 270° + k·Dc; the symmetry
about the C90–C270 plane is I(C) = I(180° − C), so
I(270° + k·Dc) = I(180° − 270° − k·Dc) = I(−90° − k·Dc) = I(270° − k·Dc):
stored plane k is also the plane at 270° − k·Dc. The table's plane j = 0…Mc/2 is at
90° + j·Dc = 270° − (Mc/2 − j)·Dc, i.e. stored plane k = Mc/2 − j: the stored planes in
reverse order (C270 and C90, k = 0 and Mc/2, are their own mirrors and land at j = Mc/2
and 0). eulumdat-py 1.0 reads it the same way (stored plane k at C = 270° − k·Dc).

Candela [cd] = value × (the lamp set's total flux / 1000) × the conversion factor.
The luminaire flux the file states is the lamp set's flux × LORL / 100.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from twin.photometry.errors import PhotometryError
from twin.photometry.lm63 import read_text
from twin.photometry.measured import Measured, check_angles, check_candela

HEADER_LINES = 26
SYMMETRIES = {0: "none", 1: "rotational", 2: "C0-C180 plane", 3: "C90-C270 plane",
              4: "C0-C180 and C90-C270 planes"}


def read_ldt(path: str | Path, lamp_set: int = 1, text: str | None = None) -> Measured:
    """The photometry of the EULUMDAT file at ``path`` scaled by lamp set ``lamp_set``
    (1-based; the first is the one measured); :class:`PhotometryError` naming the file."""
    file = str(path)
    if text is None:
        text = read_text(file)
    lines = [ln.strip() for ln in text.splitlines()]
    while lines and not lines[-1]:
        lines.pop()
    if len(lines) < HEADER_LINES:
        raise PhotometryError(file, f"truncated: {len(lines)} lines, the EULUMDAT header "
                              f"alone has {HEADER_LINES}")
    num = _Lines(file, lines)
    isym = num.int(3, "symmetry indicator Isym", 0, 4)
    mc = num.int(4, "number of C planes Mc", 1 if isym == 1 else 1, 10000)
    ng = num.int(6, "number of gamma angles Ng", 1, 10000)
    n_sets = num.int(26, "number of lamp sets", 1, 100)
    if not 1 <= lamp_set <= n_sets:
        raise PhotometryError(file, f"lamp set {lamp_set} asked for, the file has {n_sets}")
    sets_at = HEADER_LINES  # 0-based index of the first set's first line
    flux = num.float(sets_at + 6 * (lamp_set - 1) + 3, f"lamp set {lamp_set} flux")
    if not flux > 0:
        raise PhotometryError(file, f"lamp set {lamp_set} flux must be > 0, got {flux:g}")
    at = sets_at + 6 * n_sets + 10  # after the sets and the 10 direct ratios
    c_ang = num.floats(at, mc, "C angles")
    g_ang = num.floats(at + mc, ng, "gamma angles")
    n_c = _stored_planes(file, isym, mc)
    values = num.floats(at + mc + ng, n_c * ng, "intensities", exact=True)
    check_angles(file, "C", c_ang)
    check_angles(file, "gamma", g_ang)
    conv = num.float(24, "conversion factor")
    cd = values.reshape(n_c, ng) * flux / 1000.0 * (conv if conv > 0 else 1.0)
    horiz = _stored_c(file, isym, c_ang, n_c)
    if isym == 3:  # stored C270 … C0 … C90: reversed, they are the planes C90 … C270
        cd = cd[::-1]
    check_candela(file, cd, horiz, g_ang)
    lorl = num.float(23, "light output ratio LORL")
    mm = 1e-3
    length, width = num.float(16, "luminous length"), num.float(17, "luminous width")
    # a width of 0 is a round luminous area of diameter `length` (LM-63's negative sizes)
    opening = (-length * mm, -length * mm, 0.0) if width == 0 else (width * mm, length * mm, 0.0)
    return Measured(file=file, format="EULUMDAT", kind="C", horizontal=horiz, vertical=g_ang,
                    candela=cd, flux_lm=flux * lorl / 100.0 if lorl > 0 else None,
                    lamp_flux_lm=flux, opening_m=opening,
                    keywords={"MANUFAC": lines[0], "LUMINAIRE": lines[8], "LUMCAT": lines[9],
                              "SYMMETRY": SYMMETRIES[isym]})


def _stored_planes(file: str, isym: int, mc: int) -> int:
    if isym == 1:
        return 1
    if isym == 0:
        return mc
    q = 2 if isym in (2, 3) else 4
    if mc % q:
        raise PhotometryError(file, f"Isym {isym} needs Mc divisible by {q}, got Mc = {mc}")
    return mc // q + 1


def _stored_c(file: str, isym: int, c_ang: np.ndarray, n_c: int) -> np.ndarray:
    """The C angles [°] of the table's planes: C0 only (Isym 1), all (0), C0–C180 (2),
    C90–C270 (3: the file stores C270 … C0 … C90, which by the symmetry are the planes
    C270 … C90, i.e. C90 … C270 reversed; read_ldt reverses them, see the Notes),
    C0–C90 (4)."""
    if isym == 1:
        return np.array([0.0])
    if isym == 0:
        return c_ang
    if isym == 3:
        mc = len(c_ang)
        return c_ang[mc // 4: mc // 4 + n_c]
    return c_ang[:n_c]


class _Lines:
    """Numbered (1-based) lines of the file, converted with errors naming the line."""

    def __init__(self, file: str, lines: list[str]) -> None:
        self.file, self.lines = file, lines

    def _get(self, k: int, what: str) -> str:
        if k > len(self.lines):
            raise PhotometryError(self.file, f"truncated: line {k} ({what}) missing")
        return self.lines[k - 1]

    def float(self, k: int, what: str) -> float:
        s = self._get(k, what).replace(",", ".")
        try:
            return float(s) if s else 0.0
        except ValueError:
            raise PhotometryError(self.file, f"line {k} ({what}): {s[:20]!r} is not a number"
                                  ) from None

    def int(self, k: int, what: str, lo: int, hi: int) -> int:
        v = self.float(k, what)
        if v != int(v) or not lo <= v <= hi:
            raise PhotometryError(self.file, f"line {k} ({what}) must be a whole number in "
                                  f"{lo}..{hi}, got {v:g}")
        return int(v)

    def floats(self, at: int, n: int, what: str, exact: bool = False) -> np.ndarray:
        """``n`` values, one a line, after 0-based line index ``at``."""
        have = len(self.lines) - at
        if have < n:
            raise PhotometryError(self.file, f"truncated: {n} {what} expected from line "
                                  f"{at + 1}, found {max(have, 0)}")
        if exact and have > n:
            raise PhotometryError(self.file, f"count mismatch: {n} {what} expected, found "
                                  f"{have} lines")
        return np.array([self.float(at + 1 + i, what) for i in range(n)])
