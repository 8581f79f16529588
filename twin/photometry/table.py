"""A measured intensity distribution as a lamp's: the full table in the lamp frame, I(C, γ).

:func:`table_from` expands a file's symmetric part into a table over every direction it
covers, relative to its peak; :func:`relative_intensity` evaluates it (numpy: the reference
path of the C kernel's ``twin_table_eval`` in twin/_native/table_kernel.h); :func:`flux`
integrates it.

Notes
-----
Frame (docs/photometry.md has the drawing). For a lamp-frame direction (x, y, z), +z the aim:

* Type C: γ = atan2(√(x² + y²), z) ∈ [0, 180°] from the aim; C = atan2(y, x) ∈ [0, 360°):
  C = 0 along +x, C = 90° along +y. A downlight aimed down has γ = 0 at its nadir.
* Type B (floodlights; polar axis the lamp's x): V = atan2(y, z) the tilt of the plane through
  the x axis, positive toward +y; H = atan2(x, √(y² + z²)) ∈ [−90°, 90°] in that plane,
  positive toward +x. Direction (sin H, cos H sin V, cos H cos V).
* Type A (polar axis the lamp's y): H = atan2(x, z) positive toward +x; V = atan2(y, √(x² + z²))
  ∈ [−90°, 90°] positive toward +y. Direction (cos V sin H, sin V, cos V cos H).

Symmetries are unfolded by mirroring the stored planes (C: 0 only, 0–90, 0–180, 90–270,
0–360 with C = 360 = C = 0; B and A: H 0–90 and V 0–90 mirrored to negative angles). The
mirror images of the stored angles, and the fold lines, are grid angles of the full table, so
bilinear interpolation on it equals bilinear interpolation in the file's own planes at the
folded angle: continuous across every seam. At a pole (Type C γ = 0 and 180°, B H = ±90°,
A V = ±90°), where every plane meets, the planes' values are replaced by their mean, so the
interpolated intensity is continuous there too (:attr:`PhotometricTable.pole_spread` keeps how
far the file's planes disagreed). Outside the file's angles the intensity is 0.

Flux: Φ = ∫∫ I dΩ with dΩ = sin γ dγ dC (C), cos H dH dV (B), cos V dV dH (A), integrated
exactly for the bilinear interpolant (per cell: trapezoid in the unweighted angle, and
∫ (linear) · sin or cos in closed form in the weighted one).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from twin.photometry.errors import PhotometryError
from twin.photometry.measured import Measured

KIND_CODE = {"C": 1, "B": 2, "A": 3}
#: header doubles of a packed table (twin/_native/table_kernel.h)
HEADER = 12
#: lookup cells per smallest angle step (the C kernel's search takes ≤ 1 step after it)
LUT_PER_STEP = 2
LUT_MAX = 8192
ANGLE_EPS = 1e-9  # [°] angles this close are the same angle


@dataclass(frozen=True, eq=False)
class PhotometricTable:
    """The full intensity table of a lamp, relative to its peak.

    ``kind`` "C", "B" or "A"; ``u`` the first angles [rad] (C: C in [0, 2π]; B, A: H);
    ``v`` the second [rad] (C: γ; B, A: V); ``rel`` (len u, len v) intensity / peak [1];
    ``peak_cd`` [cd]; ``symmetry`` as read; ``pole_spread`` the largest relative difference
    between the file's planes at a pole [1]; ``measured`` the file's data. Equality is
    identity (the arrays are not compared)."""

    kind: str
    u: np.ndarray
    v: np.ndarray
    rel: np.ndarray
    peak_cd: float
    symmetry: str
    pole_spread: float
    measured: Measured

    def intensity_cd(self, u: np.ndarray, v: np.ndarray) -> np.ndarray:
        """I [cd] at the table's own angles ``u``, ``v`` [rad] (bilinear; 0 outside)."""
        return self.peak_cd * bilinear(self.u, self.v, self.rel, np.asarray(u, float),
                                       np.asarray(v, float))

    def flux_lm(self) -> float:
        """Φ [lm] of the table (exact integral of its bilinear interpolant)."""
        return self.peak_cd * flux_rel(self)

    def forward_only(self) -> bool:
        """True when nothing is emitted behind the lamp (z ≤ 0 in its frame): a kernel may
        cull those pairs first."""
        if self.kind == "C":
            return bool(self.v[-1] <= 0.5 * np.pi + 1e-12 or not np.any(
                self.rel[:, self.v > 0.5 * np.pi + 1e-12] > 0))
        return True  # B and A tables span V or H in [−90°, 90°]: the front hemisphere


def table_from(m: Measured) -> PhotometricTable:
    """The full table of ``m`` (see the module Notes); PhotometryError for angle ranges no
    symmetry of the standard describes, or a file without light."""
    if m.kind == "C":
        u, v, cd, sym = _unfold_c(m)
        cd, spread = _poles(cd, True, v, u, (0.0, 180.0))
    elif m.kind == "B":  # the polar axis is the lamp's x: H = ±90°
        u, v, cd, sym = _unfold_ba(m)
        cd, spread = _poles(cd, False, u, v, (-90.0, 90.0))
    else:  # A: the polar axis is the lamp's y: V = ±90°
        u, v, cd, sym = _unfold_ba(m)
        cd, spread = _poles(cd, True, v, u, (-90.0, 90.0))
    if len(u) < 2 or len(v) < 2:
        raise PhotometryError(m.file, f"needs at least 2 vertical angles (and 2 horizontal "
                              f"ones unless rotational): got {len(m.vertical)} x "
                              f"{len(m.horizontal)}")
    peak = float(cd.max())
    if not peak > 0:
        raise PhotometryError(m.file, "every candela value is 0: the fixture emits no light")
    return PhotometricTable(kind=m.kind, u=np.radians(u), v=np.radians(v), rel=cd / peak,
                            peak_cd=peak, symmetry=sym, pole_spread=spread, measured=m)


def _fold_c(c: np.ndarray, sym: str) -> np.ndarray:
    c = np.mod(c, 360.0)
    if sym == "0-180":
        return np.where(c <= 180.0, c, 360.0 - c)
    if sym == "0-90":
        half = np.where(c <= 180.0, c, 360.0 - c)
        return np.where(half <= 90.0, half, 180.0 - half)
    if sym == "90-270":
        return np.where((c >= 90.0) & (c <= 270.0), c, np.mod(180.0 - c, 360.0))
    return c


def _unfold_c(m: Measured) -> tuple[np.ndarray, np.ndarray, np.ndarray, str]:
    h, v, cd = m.horizontal, m.vertical, m.candela
    if v[0] < -ANGLE_EPS or v[-1] > 180.0 + ANGLE_EPS:
        raise PhotometryError(m.file, f"Type C vertical angles must lie in 0–180°, got "
                              f"{v[0]:g}–{v[-1]:g}")
    first, last = h[0], h[-1]
    if len(h) == 1:
        if abs(first) > ANGLE_EPS:
            raise PhotometryError(m.file, f"one horizontal angle must be 0, got {first:g}")
        return np.array([0.0, 360.0]), v, np.vstack([cd, cd]), "rotational"
    if abs(first - 90.0) < ANGLE_EPS and abs(last - 270.0) < ANGLE_EPS:
        sym = "90-270"
    elif abs(first) > ANGLE_EPS:
        raise PhotometryError(m.file, f"horizontal angles {first:g}–{last:g}: not a symmetry "
                              "LM-63 defines (0, 0–90, 0–180, 90–270, 0–360)")
    elif abs(last - 90.0) < ANGLE_EPS:
        sym = "0-90"
    elif abs(last - 180.0) < ANGLE_EPS:
        sym = "0-180"
    elif 180.0 < last <= 360.0 + ANGLE_EPS:
        sym = "0-360"
    else:
        raise PhotometryError(m.file, f"horizontal angles {first:g}–{last:g}: not a symmetry "
                              "LM-63 defines (0, 0–90, 0–180, 90–270, 0–360)")
    if sym == "0-360":
        if last < 360.0 - ANGLE_EPS:  # C = 360 is C = 0
            h, cd = np.append(h, 360.0), np.vstack([cd, cd[:1]])
        else:
            h = np.append(h[:-1], 360.0)
        return h, v, cd, "none"
    images = {"0-90": [h, 180.0 - h, 180.0 + h, 360.0 - h], "0-180": [h, 360.0 - h],
              "90-270": [h, np.mod(180.0 - h, 360.0)]}[sym]
    full = _unique(np.concatenate([*images, [0.0, 360.0]]))
    full = full[(full >= 0.0) & (full <= 360.0)]
    folded = _fold_c(full, sym)
    folded[-1] = _fold_c(np.array([0.0]), sym)[0]  # 360 folds like 0
    rows = np.stack([np.interp(folded, h, cd[:, j]) for j in range(len(v))], axis=1)
    return full, v, rows, {"0-90": "quadrant (C0-C180 and C90-C270 planes)",
                           "0-180": "bilateral (C0-C180 plane)",
                           "90-270": "bilateral (C90-C270 plane)"}[sym]


def _unique(a: np.ndarray) -> np.ndarray:
    a = np.sort(a)
    return a[np.concatenate([[True], np.diff(a) > ANGLE_EPS])]


def _mirror(ang: np.ndarray, vals: np.ndarray, axis: int) -> tuple[np.ndarray, np.ndarray]:
    """Angles 0…a mirrored to −a…a, values likewise along ``axis``."""
    neg = -ang[:0:-1]
    flipped = np.flip(np.take(vals, np.arange(1, len(ang)), axis=axis), axis=axis)
    return np.concatenate([neg, ang]), np.concatenate([flipped, vals], axis=axis)


def _unfold_ba(m: Measured) -> tuple[np.ndarray, np.ndarray, np.ndarray, str]:
    h, v, cd = m.horizontal, m.vertical, m.candela
    for what, a in (("horizontal", h), ("vertical", v)):
        if a[0] < -90.0 - ANGLE_EPS or a[-1] > 90.0 + ANGLE_EPS:
            raise PhotometryError(m.file, f"Type {m.kind} {what} angles must lie in −90–90°, "
                                  f"got {a[0]:g}–{a[-1]:g}")
    sym = []
    if len(h) == 1:
        h, cd = np.array([-90.0, 90.0]), np.vstack([cd, cd])
        sym.append("the same in every horizontal plane")
    elif abs(h[0]) < ANGLE_EPS:
        h, cd = _mirror(h, cd, 0)
        sym.append("left-right")
    if len(v) > 1 and abs(v[0]) < ANGLE_EPS:
        v, cd = _mirror(v, cd, 1)
        sym.append("up-down")
    return h, v, cd, " and ".join(sym) + " symmetric" if sym else "none"


def _poles(cd: np.ndarray, pole_on_v: bool, pole_ang: np.ndarray, other: np.ndarray,
           at: tuple[float, float]) -> tuple[np.ndarray, float]:
    """The values at a pole (``pole_ang`` [°] equal to one of ``at``, on the v axis when
    ``pole_on_v``, else the u axis) replaced by their mean over the ``other`` axis [°]
    (trapezoid weights); the largest relative spread found there."""
    cd = cd.copy()
    spread = 0.0
    w = np.zeros(len(other))
    d = np.diff(other)
    w[:-1] += 0.5 * d
    w[1:] += 0.5 * d
    if not w.sum() > 0:
        return cd, 0.0
    for pole in at:
        idx = np.flatnonzero(np.abs(pole_ang - pole) < ANGLE_EPS)
        if not len(idx):
            continue
        line = cd[:, idx[0]] if pole_on_v else cd[idx[0], :]
        mean = float(np.sum(line * w) / np.sum(w))
        if mean > 0:
            spread = max(spread, float((line.max() - line.min()) / mean))
        if pole_on_v:
            cd[:, idx[0]] = mean
        else:
            cd[idx[0], :] = mean
    return cd, spread


def bilinear(u_grid: np.ndarray, v_grid: np.ndarray, vals: np.ndarray, u: np.ndarray,
             v: np.ndarray) -> np.ndarray:
    """Bilinear interpolation of ``vals`` (len u_grid, len v_grid) at (u, v); 0 outside the
    grid (the edges themselves are inside)."""
    u, v = np.broadcast_arrays(np.asarray(u, float), np.asarray(v, float))
    inside = (u >= u_grid[0]) & (u <= u_grid[-1]) & (v >= v_grid[0]) & (v <= v_grid[-1])
    out = np.zeros(u.shape)
    if not inside.any():
        return out
    uu, vv = u[inside], v[inside]
    i, s = _cell(u_grid, uu)
    j, t = _cell(v_grid, vv)
    f = vals
    out[inside] = ((1 - s) * ((1 - t) * f[i, j] + t * f[i, j + 1])
                   + s * ((1 - t) * f[i + 1, j] + t * f[i + 1, j + 1]))
    return out


def _cell(grid: np.ndarray, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Cell index i (grid[i] ≤ x ≤ grid[i+1]) and the fraction in it; a one-point grid is
    one cell of width 0."""
    if len(grid) == 1:
        return np.zeros(len(x), int), np.zeros(len(x))
    i = np.clip(np.searchsorted(grid, x, side="right") - 1, 0, len(grid) - 2)
    return i, np.clip((x - grid[i]) / (grid[i + 1] - grid[i]), 0.0, 1.0)


def table_angles(kind: str, x: np.ndarray, y: np.ndarray, z: np.ndarray,
                 ) -> tuple[np.ndarray, np.ndarray]:
    """The table's angles (u, v) [rad] of lamp-frame directions (x, y, z) (any length)."""
    if kind == "C":
        c = np.arctan2(y, x)
        return np.where(c < 0.0, c + 2.0 * np.pi, c), np.arctan2(np.hypot(x, y), z)
    if kind == "B":
        return np.arctan2(x, np.hypot(y, z)), np.arctan2(y, z)
    return np.arctan2(x, z), np.arctan2(y, np.hypot(x, z))


def relative_intensity(table: PhotometricTable, x: np.ndarray, y: np.ndarray,
                       z: np.ndarray) -> np.ndarray:
    """I / I_peak [1] toward lamp-frame directions (x, y, z) (any length, not all 0)."""
    u, v = table_angles(table.kind, np.asarray(x, float), np.asarray(y, float),
                        np.asarray(z, float))
    return bilinear(table.u, table.v, table.rel, u, v)


def _weighted(a: np.ndarray, b: np.ndarray, fn: str) -> tuple[np.ndarray, np.ndarray]:
    """∫_a^b L(x) w(x) dx for L linear from 1 at a to 0 at b (first) and 0 to 1 (second),
    w = sin or cos, in closed form."""
    d = b - a
    if fn == "sin":
        lo = (np.sin(a) - np.sin(b) + d * np.cos(a)) / d
        hi = (np.sin(b) - np.sin(a) - d * np.cos(b)) / d
    else:
        lo = (np.cos(a) - np.cos(b) - d * np.sin(a)) / d
        hi = (np.cos(b) - np.cos(a) + d * np.sin(b)) / d
    return lo, hi


def flux_rel(t: PhotometricTable) -> float:
    """∫ rel dΩ [sr] (see the module Notes)."""
    f = t.rel
    if t.kind == "B":  # weight cos H on u: swap the roles
        plain, weighted, f, fn = t.v, t.u, f.T, "cos"
    else:
        plain, weighted, fn = t.u, t.v, ("sin" if t.kind == "C" else "cos")
    if len(weighted) < 2 or len(plain) < 2:
        return 0.0
    lo, hi = _weighted(weighted[:-1], weighted[1:], fn)
    along = f[:, :-1] * lo + f[:, 1:] * hi  # (n_plain, cells) ∫ over each weighted cell
    dp = np.diff(plain)
    return float(np.sum(0.5 * dp[:, None] * (along[:-1] + along[1:])))


def pack_table(t: PhotometricTable) -> np.ndarray:
    """The flat float64 layout of twin/_native/table_kernel.h: a header of HEADER values
    (kind, nu, nv, nlu, nlv, u_lo, u_hi, v_lo, v_hi, lut scale u, lut scale v, 1 when every
    row of u is the same: a rotational table, whose kernel skips C), the
    angles u, v [rad], the lookup tables (nlu + 1, nlv + 1 cell indices), rel (v fastest) and
    the inverse cell widths of u and v [1/rad]."""
    parts, head = [], [KIND_CODE[t.kind], len(t.u), len(t.v)]
    luts, scales = [], []
    for g in (t.u, t.v):
        lut, scale = _lut(g)
        luts.append(lut)
        scales.append(scale)
    same = float(bool(np.all(t.rel == t.rel[:1])))  # rotational: C need not be computed
    head += [len(luts[0]) - 1, len(luts[1]) - 1, t.u[0], t.u[-1], t.v[0], t.v[-1], *scales, same]
    inv = [1.0 / np.diff(g) for g in (t.u, t.v)]  # grids increase strictly: widths > 0
    parts = [np.array(head, float), t.u, t.v, *luts, t.rel.ravel(), *inv]
    return np.concatenate(parts).astype(np.float64)


def _lut(grid: np.ndarray) -> tuple[np.ndarray, float]:
    """Cell index of the start of each of n equal lookup cells over the grid, and n / span:
    for x in lookup cell k the grid cell is lut[k] or a few after it."""
    if len(grid) < 2 or grid[-1] <= grid[0]:
        return np.zeros(2), 0.0
    span = grid[-1] - grid[0]
    n = int(min(LUT_MAX, max(1, np.ceil(LUT_PER_STEP * span / np.min(np.diff(grid))))))
    starts = grid[0] + span * np.arange(n + 1) / n
    idx = np.clip(np.searchsorted(grid, starts, side="right") - 1, 0, len(grid) - 2)
    return idx.astype(float), n / span
