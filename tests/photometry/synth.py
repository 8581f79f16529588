"""Synthetic photometric files with closed-form distributions, written the way the standards
lay them out (independently of the readers under test)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

KIND = {"C": 1, "B": 2, "A": 3}


def _wrap(vals, per=10) -> str:
    vals = [f"{v:.10g}" for v in vals]
    return "\n".join(" ".join(vals[i:i + per]) for i in range(0, len(vals), per))


def write_ies(path: Path, h: np.ndarray, v: np.ndarray, cd: np.ndarray, kind: str = "C",
              version: str = "IESNA:LM-63-2002", tilt: str = "TILT=NONE",
              multiplier: float = 1.0, ballast: float = 1.0, lumens: float = -1.0,
              units: int = 2, size=(0.0, 0.0, 0.0), keywords=("[MANUFAC] synthetic",),
              blp: float = 1.0) -> Path:
    """cd (len h, len v) are the values written (the reader multiplies by ``multiplier`` ×
    ``ballast``)."""
    lines = [version, *keywords, tilt,
             f"1 {lumens:g} {multiplier:g} {len(v)} {len(h)} {KIND[kind]} {units} "
             f"{size[0]:g} {size[1]:g} {size[2]:g}",
             f"{ballast:g} {blp:g} 100", _wrap(v), _wrap(h)]
    lines += [_wrap(row) for row in cd]
    path.write_text("\n".join(lines) + "\n")
    return path


def write_ldt(path: Path, isym: int, mc: int, ng: int, cd_klm_full, sets=((1, 1000.0),),
              lorl: float = 100.0, conv: float = 1.0, width_mm: float = 0.0,
              length_mm: float = 0.0) -> Path:
    """An EULUMDAT file: ``cd_klm_full(c_deg, g_deg)`` gives cd/klm; the C planes the
    symmetry keeps are written in the format's order (Isym 3: the 1-based planes
    3·Mc/4 + 1 … 3·Mc/4 + 1 + Mc/2, wrapping: C270, C270 + Dc, …, C0, …, C90).
    ``sets`` (number of lamps, flux)."""
    dc, dg = 360.0 / mc, 180.0 / (ng - 1)
    c_ang = np.arange(mc) * dc
    g_ang = np.arange(ng) * dg
    keep = {0: c_ang, 1: c_ang[:1], 2: c_ang[c_ang <= 180 + 1e-9],
            3: np.mod(270.0 + np.arange(mc // 2 + 1) * dc, 360.0),
            4: c_ang[c_ang <= 90 + 1e-9]}[isym]
    lines = ["synthetic", "1", str(isym), str(mc), f"{dc:g}", str(ng), f"{dg:g}", "report",
             "synthetic luminaire", "SYN-1", path.name, "2026-12-21", "100", "100", "50",
             f"{length_mm:g}", f"{width_mm:g}", "0", "0", "0", "0", "100", f"{lorl:g}",
             f"{conv:g}", "0", str(len(sets))]
    for n, f in sets:  # each set's six lines together (26a-26f)
        lines += [str(n), "LED", f"{f:g}", "3000K", "80", "10"]
    lines += ["0.5"] * 10
    lines += [f"{c:g}" for c in c_ang] + [f"{g:g}" for g in g_ang]
    for c in keep:
        lines += [f"{cd_klm_full(c, g):.10g}" for g in g_ang]
    path.write_text("\n".join(lines) + "\n")
    return path


def cos_power(i0: float, c: float, v_deg: np.ndarray) -> np.ndarray:
    """I0 cos^c γ, 0 past 90°."""
    g = np.radians(v_deg)
    return np.where(g <= np.pi / 2, i0 * np.maximum(np.cos(g), 0.0) ** c, 0.0)
