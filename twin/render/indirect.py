"""The bounce level of a preview: indirect illuminance [lx] (RGB) at the surfaces the
camera's rays met, gathered on a lattice of pixels and interpolated on each surface (see the
Notes of :mod:`twin.render`)."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from twin.bounce import indirect
from twin.render.camera import Camera
from twin.render.context import Context
from twin.render.trace import Layer
from twin.shadows import prepare

#: bounce interpolation: neighbours on the same surface within these limits
SAME_NORMAL_COS = math.cos(math.radians(25.0))
SAME_DEPTH_REL = 0.05


def gathered_pixels(n_pix: int, stride: int) -> int:
    """About how many pixels of ``n_pix`` a gather lattice of ``stride`` [px] takes (the
    progress total)."""
    return n_pix // max(1, stride) ** 2


def indirect_light(ctx: Context, cam: Camera, layers: list[Layer], depth: np.ndarray,
                   tick: Callable[[int], None]) -> tuple[list[np.ndarray], str, int]:
    """Indirect illuminance [lx] (RGB) at every layer's points: first layers through the
    gather lattice and interpolation, deeper layers gathered point by point. ``tick(k)`` is
    called with the lattice pixels gathered. Returns the illuminance per layer, the
    explanation and the number of points gathered."""
    opt = ctx.opt
    gather = _gatherer(ctx)
    lay_x, lay_n = _first_surfaces(layers, cam.width * cam.height)
    rows, cols, node = _lattice(cam.width, cam.height, opt.bounce_stride)
    node_ok = np.isfinite(depth[node])
    node_e = np.zeros((len(node), 3))
    idx = np.flatnonzero(node_ok)
    node_e[idx] = gather(lay_x[node[idx]], lay_n[node[idx]], opt.seed + 101)
    tick(len(idx))
    e_first, lonely = _interpolated(cam.width, rows, cols, node, node_ok, node_e, lay_n, depth)
    e_first[lonely] = gather(lay_x[lonely], lay_n[lonely], opt.seed + 202)
    out, n_deep = [], 0
    for i, lay in enumerate(layers):
        e = e_first[lay.ray].copy()
        deep = ~lay.first
        if deep.any():
            e[deep] = gather(lay.x[deep], lay.n[deep], opt.seed + 303 + i)
            n_deep += int(deep.sum())
        out.append(e)
    text = (f"bounce: indirect light gathered at {len(idx)} lattice pixels (every "
            f"{opt.bounce_stride} px) and {len(lonely) + n_deep} edge/transparent pixels, "
            f"{opt.bounce_samples} paths each, "
            f"{opt.bounces if opt.bounces is not None else 'auto'} bounces; interpolated on "
            f"each surface")
    return out, text, len(idx) + len(lonely) + n_deep


def _gatherer(ctx: Context) -> Callable[[np.ndarray, np.ndarray, int], np.ndarray]:
    """gather(points, normals, seed): the indirect illuminance [lx] (P, 3) at points."""
    opt = ctx.opt
    occ = ctx.occ if ctx.occ is not None else prepare(ctx.mesh, opt.caster)

    def gather(pts: np.ndarray, nrm: np.ndarray, seed: int) -> np.ndarray:
        if len(pts) == 0:
            return np.zeros((0, 3))
        res = indirect(pts, nrm, ctx.pack, ctx.mesh, ctx.caster, occ, ctx.eps,
                       opt.bounce_samples, opt.bounces, 0.01, seed)
        return res.rgb

    return gather


def _first_surfaces(layers: list[Layer], n_pix: int) -> tuple[np.ndarray, np.ndarray]:
    """Each pixel's first surface point [m] (NaN: none) and viewer-side normal (n_pix, 3)."""
    lay_x = np.full((n_pix, 3), np.nan)
    lay_n = np.zeros((n_pix, 3))
    for lay in layers:
        f = lay.first
        lay_x[lay.ray[f]] = lay.x[f]
        lay_n[lay.ray[f]] = lay.n[f]
    return lay_x, lay_n


def _lattice(w: int, h: int, k: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The gather lattice: its rows and columns [px] (every k-th, centred, with the last row
    and column), and its pixels (row-major) as indices into the image."""
    rows = np.arange(min(k // 2, h - 1), h, k)
    cols = np.arange(min(k // 2, w - 1), w, k)
    if rows[-1] != h - 1:
        rows = np.append(rows, h - 1)
    if cols[-1] != w - 1:
        cols = np.append(cols, w - 1)
    return rows, cols, (rows[:, None] * w + cols[None, :]).ravel()


def _interpolated(w: int, rows: np.ndarray, cols: np.ndarray, node: np.ndarray,
                  node_ok: np.ndarray, node_e: np.ndarray, lay_n: np.ndarray,
                  depth: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The indirect illuminance (n_pix, 3) [lx] at every first-surface pixel, bilinear from
    the 4 lattice nodes around it that lie on the same surface, and the pixels without such
    a node (to be gathered themselves)."""
    pix = np.flatnonzero(np.isfinite(depth))
    pr, pc = pix // w, pix % w
    ri = np.clip(np.searchsorted(rows, pr, side="right") - 1, 0, len(rows) - 1)
    ci = np.clip(np.searchsorted(cols, pc, side="right") - 1, 0, len(cols) - 1)
    span_r = np.maximum(rows[np.minimum(ri + 1, len(rows) - 1)] - rows[ri], 1)
    span_c = np.maximum(cols[np.minimum(ci + 1, len(cols) - 1)] - cols[ci], 1)
    fr = np.clip((pr - rows[ri]) / span_r, 0.0, 1.0)
    fc = np.clip((pc - cols[ci]) / span_c, 0.0, 1.0)
    acc = np.zeros((len(pix), 3))
    wsum = np.zeros(len(pix))
    for dr in (0, 1):
        for dc in (0, 1):
            j = np.minimum(ri + dr, len(rows) - 1) * len(cols) + np.minimum(ci + dc,
                                                                            len(cols) - 1)
            nd = node[j]
            same = node_ok[j] & (np.einsum("ij,ij->i", lay_n[nd], lay_n[pix])
                                 >= SAME_NORMAL_COS)
            same &= np.abs(depth[nd] - depth[pix]) <= SAME_DEPTH_REL * depth[pix]
            wb = (fr if dr else 1.0 - fr) * (fc if dc else 1.0 - fc)
            wgt = np.where(same, wb + 1e-9, 0.0)
            acc += wgt[:, None] * node_e[j]
            wsum += wgt
    e_first = np.zeros((len(depth), 3))
    good = wsum > 0
    e_first[pix[good]] = acc[good] / wsum[good, None]
    return e_first, pix[~good]
