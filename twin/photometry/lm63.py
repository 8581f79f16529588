"""Reading IES LM-63 photometric files (.ies): LM-63-1995, -2002 and -2019.

Parsed here rather than through a library: the registry's readers each miss part of the
standard that users' files have (photompy 0.3 refuses the 90–270° symmetry and expands a
0–90° file with uneven angles wrongly; the ``eulumdat`` package needs a Rust build and is
AGPL-licensed), and our one-line errors must name the file and what is wrong. photompy is the
independent reader the tests compare against (tests/photometry).

Notes
-----
Layout (IES LM-63-2019 §5; -2002 and -1995 the same but for the version line and line 11):
a version line (``IESNA:LM-63-1995``, ``IESNA:LM-63-2002``, ``IES:LM-63-2019``; older
``IESNA91``), ``[KEYWORD] text`` lines (``[MORE]`` continues the previous one), the line
``TILT=NONE``, ``TILT=INCLUDE`` (tilt data follow) or ``TILT=<file>`` (tilt data in that file,
relative to this one), then numbers separated by blanks or line ends:

    lamps  lumens/lamp (−1: absolute)  multiplier  nV  nH  type (1 C, 2 B, 3 A)
    units (1 feet, 2 metres)  width  length  height
    ballast factor  (≤1995: ballast-lamp factor; 2002: future use; 2019: file generation
    type)  input watts
    nV vertical angles, nH horizontal angles, nH × nV candela (vertical fastest)

Tilt data: lamp-to-luminaire geometry (1, 2, 3), n, n angles, n multiplying factors.
Candela [cd] = value × multiplier × ballast factor (× the ballast-lamp factor up to 1995).
The file's luminaire flux is only known when a keyword states it
(``[_TOTALLUMINAIRELUMENS]``, ``[_LUMINAIRELUMENS]``); lumens per lamp × lamps is the bare
lamps' flux.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from twin.photometry.errors import PhotometryError
from twin.photometry.measured import Measured, check_angles, check_candela

VERSIONS = {"IESNA:LM-63-1995": 1995, "IESNA:LM-63-2002": 2002, "IES:LM-63-2019": 2019,
            "IESNA91": 1991, "IESNA:LM-63-1991": 1991}
FLUX_KEYWORDS = ("_TOTALLUMINAIRELUMENS", "_LUMINAIRELUMENS", "_TOTAL_LUMINAIRE_LUMENS")
KINDS = {1: "C", 2: "B", 3: "A"}
FOOT_M = 0.3048


def read_ies(path: str | Path, text: str | None = None) -> Measured:
    """The photometry of the LM-63 file at ``path`` (``text`` its content, if already read);
    :class:`PhotometryError` naming the file and what is wrong."""
    file = str(path)
    if text is None:
        text = read_text(file)
    lines = text.splitlines()
    version, start = _version(file, lines)
    keywords, tilt_at = _keywords(file, lines, start)
    tilt_line = lines[tilt_at].strip()
    rest = lines[tilt_at + 1:]
    tilt_spec = tilt_line.split("=", 1)[1].strip()
    nums = _numbers(file, rest)
    pos = 0
    tilt, geometry = None, 1
    if tilt_spec.upper() == "INCLUDE":
        tilt, geometry, pos = _tilt(file, nums, 0, "TILT=INCLUDE data")
    elif tilt_spec.upper() != "NONE":
        tilt, geometry = _tilt_file(file, tilt_spec)
    return _photometry(file, version, keywords, nums, pos, tilt, geometry)


def read_text(file: str) -> str:
    """The text of ``file`` (UTF-8, bad bytes replaced); PhotometryError when it cannot be
    read."""
    try:
        raw = Path(file).read_bytes()
    except FileNotFoundError:
        raise PhotometryError(file, "no such file") from None
    except OSError as exc:
        raise PhotometryError(file, f"cannot be read: {exc.strerror or exc}") from None
    return raw.decode("utf-8", errors="replace").replace("\x1a", "")


def _version(file: str, lines: list[str]) -> tuple[int, int]:
    if not lines or not any(ln.strip() for ln in lines):
        raise PhotometryError(file, "is empty")
    first = lines[0].strip().lstrip("\ufeff")
    if first.upper() in VERSIONS:
        return VERSIONS[first.upper()], 1
    if first.startswith("[") or first.upper().startswith("TILT="):
        return 1986, 0  # LM-63-1986 has no version line
    raise PhotometryError(file, f"unknown format line {first[:40]!r} (expected IESNA:LM-63-1995, "
                          "IESNA:LM-63-2002 or IES:LM-63-2019)")


def _keywords(file: str, lines: list[str], start: int) -> tuple[dict[str, str], int]:
    keywords: dict[str, str] = {}
    last = None
    for i in range(start, len(lines)):
        s = lines[i].strip()
        if s.upper().startswith("TILT="):
            return keywords, i
        m = re.match(r"\[([^\]]+)\]\s*(.*)", s)
        if m:
            key, val = m.group(1).strip().upper(), m.group(2).strip()
            if key == "MORE" and last is not None:
                keywords[last] = f"{keywords[last]} {val}".strip()
            else:
                keywords[key] = f"{keywords[key]} {val}".strip() if key in keywords else val
                last = key
    raise PhotometryError(file, "truncated: no TILT= line")


def _numbers(file: str, lines: list[str]) -> list[str]:
    return " ".join(lines).replace(",", " ").split()


def _floats(file: str, toks: list[str], pos: int, n: int, what: str) -> np.ndarray:
    if pos + n > len(toks):
        raise PhotometryError(file, f"truncated: {what}: {n} numbers needed, "
                              f"{len(toks) - pos} found")
    try:
        return np.array([float(t) for t in toks[pos:pos + n]])
    except ValueError:
        bad = next(t for t in toks[pos:pos + n] if not _is_float(t))
        raise PhotometryError(file, f"{what}: {bad[:20]!r} is not a number") from None


def _is_float(t: str) -> bool:
    try:
        float(t)
    except ValueError:
        return False
    return True


def _count(file: str, value: float, what: str) -> int:
    if value != int(value) or value < 1:
        raise PhotometryError(file, f"{what} must be a whole number >= 1, got {value:g}")
    return int(value)


def _tilt(file: str, toks: list[str], pos: int, what: str) -> tuple[tuple, int, int]:
    geometry, n = _floats(file, toks, pos, 2, what)
    n = _count(file, n, f"{what}: the number of tilt angles")
    ang = _floats(file, toks, pos + 2, n, f"{what} angles")
    fac = _floats(file, toks, pos + 2 + n, n, f"{what} factors")
    check_angles(file, "tilt", ang)
    if np.any(fac < 0):
        raise PhotometryError(file, f"{what}: negative tilt factor {fac[fac < 0][0]:g}")
    return (ang, fac), int(geometry), pos + 2 + 2 * n


def _tilt_file(file: str, name: str) -> tuple[tuple, int]:
    path = Path(file).parent / name
    if not path.is_file():
        raise PhotometryError(file, f"tilt file {name!r} not found (looked for {path})")
    toks = _numbers(str(path), path.read_text(errors="replace").splitlines())
    tilt, geometry, _ = _tilt(str(path), toks, 0, "tilt data")
    return tilt, geometry


def _photometry(file: str, version: int, keywords: dict[str, str], toks: list[str], pos: int,
                tilt, geometry: int) -> Measured:
    head = _floats(file, toks, pos, 13, "the header numbers (lamps ... input watts)")
    lamps, lumens, mult, n_v, n_h, kind, units, w, ln, h, ballast, blp, _watts = head
    n_v = _count(file, n_v, "the number of vertical angles")
    n_h = _count(file, n_h, "the number of horizontal angles")
    if kind not in KINDS:
        raise PhotometryError(file, f"photometric type must be 1 (C), 2 (B) or 3 (A), got {kind:g}")
    if units not in (1, 2):
        raise PhotometryError(file, f"units must be 1 (feet) or 2 (metres), got {units:g}")
    pos += 13
    vert = _floats(file, toks, pos, n_v, "the vertical angles")
    horiz = _floats(file, toks, pos + n_v, n_h, "the horizontal angles")
    pos += n_v + n_h
    need = n_v * n_h
    have = len(toks) - pos
    if have < need:
        raise PhotometryError(file, f"truncated: {n_h} x {n_v} = {need} candela values "
                              f"expected, found {have}")
    if have > need:
        raise PhotometryError(file, f"count mismatch: {n_h} x {n_v} = {need} candela values "
                              f"expected, found {have} numbers")
    check_angles(file, "vertical", vert)
    check_angles(file, "horizontal", horiz)
    raw = _floats(file, toks, pos, need, "the candela values").reshape(n_h, n_v)
    check_candela(file, raw, horiz, vert)
    if not (mult > 0 and ballast > 0):
        raise PhotometryError(file, f"candela multiplier ({mult:g}) and ballast factor "
                              f"({ballast:g}) must be > 0")
    factor = mult * ballast * (blp if version <= 1995 and blp > 0 else 1.0)
    scale = FOOT_M if units == 1 else 1.0
    return Measured(file=file, format=f"IES LM-63-{version}", kind=KINDS[int(kind)],  # type: ignore[arg-type]
                    horizontal=horiz, vertical=vert, candela=raw * factor,
                    flux_lm=_stated_flux(keywords), lamp_flux_lm=(
                        None if lumens < 0 else float(lumens * lamps)),
                    opening_m=(w * scale, ln * scale, h * scale), tilt=tilt,
                    tilt_geometry=geometry, keywords=keywords)


def _stated_flux(keywords: dict[str, str]) -> float | None:
    for k in FLUX_KEYWORDS:
        m = re.match(r"\s*([-+0-9.eE]+)", keywords.get(k, ""))
        if m and _is_float(m.group(1)) and float(m.group(1)) > 0:
            return float(m.group(1))
    return None
