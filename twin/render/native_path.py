"""The renderer's compiled path: the per-pixel passes of :mod:`twin.render` in C
(twin/_native/shade.c) around embreex's own ``run``, on the chunk's thread with the GIL
released. It gives the same image as the numpy path of :mod:`twin.render.numpy_path` (the
reference; see the Notes of :mod:`twin.render` for the model and the pass list).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from twin import native
from twin.direct import PACKED_K
from twin.raycast.base import FAR
from twin.render.camera import Camera
from twin.render.context import Context
from twin.render.trace import (
    F_CLEAR,
    F_SHINY,
    F_SMOOTH,
    F_TWO,
    H_FRONT,
    H_OK,
    MAX_DEPTH,
    Layer,
    Onward,
    Traced,
    Tracer,
    continued,
    split_grey,
)
from twin.sampling import REPLICATES, soft_transmission
from twin.setcache import for_set
from twin.shadows import occluder_boxes
from twin.tolerances import MAX_TRANSMISSIVE_HITS

#: the renderer's fused C passes (twin/_native/shade.c), or None: the numpy path
_C = native.load("shade", packed_k=PACKED_K)
_F32_EMPTY = np.zeros(0, np.float32)
_F64_EMPTY = np.zeros(0)
_I64_EMPTY = np.zeros(0, np.int64)
_I32_EMPTY = np.zeros(0, np.int32)
#: camera rays per work item (its per-hit arrays stay near the cache)
CHUNK = 16384


def tracer(ctx: Context, cam: Camera) -> NativeTracer | None:
    """The compiled path for this render, or None when it does not apply (no C module, a
    caster other than Embree, no faces): then the numpy path renders."""
    tables = _native_tables(ctx)
    return None if tables is None else NativeTracer(ctx, cam, tables)


class NativeTracer(Tracer):
    """The compiled path: a chunk makes its camera rays in C and follows them through glass
    and gels itself (on its thread, its pixels only); rays still going after MAX_DEPTH
    surfaces stop, as on the numpy path."""

    name = "c"
    chunk = CHUNK
    guided = True

    def __init__(self, ctx: Context, cam: Camera, tables: _Native) -> None:
        self.ctx, self.nat = ctx, tables
        self.rays = _CameraRays(cam, tables.center)

    def new_depth(self, n: int) -> np.ndarray:
        return np.empty(n)  # the camera pass writes every ray's depth (inf for a miss)

    def camera(self, a: int, b: int, out: np.ndarray, depth: np.ndarray) -> Traced:
        res = _trace_native(self.ctx, self.nat, self.rays(a, b), a, None, range(MAX_DEPTH),
                            out, depth)
        res.onward = None  # followed here already, through MAX_DEPTH surfaces
        return res

    def onward(self, rays: Onward, out: np.ndarray, depth: np.ndarray) -> Traced:
        return _trace_native(self.ctx, self.nat, _rays32(self.nat, rays.o, rays.d), rays.rows,
                             rays.weight, range(1, MAX_DEPTH), out, depth)


@dataclass(frozen=True)
class _Native:
    """What the compiled path needs: Embree's own ``run`` of the whole set (float32 rays,
    re-centred on ``center``), contiguous per-face tables, and the lamps ordered with the
    hard-shadowed ones first (their pairs get float32 shadow rays in the same pass)."""

    run: Callable
    center: np.ndarray
    fn: np.ndarray
    corners: np.ndarray
    kind: np.ndarray
    rho: np.ndarray
    ks: np.ndarray
    ns: np.ndarray
    order: np.ndarray
    n_hard: int
    packed: np.ndarray
    gel_boxes: np.ndarray
    lamp_pos: np.ndarray
    shadows: bool


def _embree_run(caster) -> Callable | None:
    """embreex's ``EmbreeScene.run`` behind an Embree caster (None: not Embree, or empty).
    The renderer's chunks already run on the threads, so the float32 rays built in C go to
    Embree directly instead of through the caster's own pool."""
    return getattr(caster, "raw_run", None)


def _gel_boxes(ctx: Context) -> np.ndarray:
    """(B, 2, 3) boxes [m] around the transmissive faces, padded by the ray offset (far more
    than float32 rounding): a shadow ray that meets none of them is blocked by opaque faces
    only. Empty without shadows or gels."""
    occ = ctx.occ
    if occ is None or occ.clear is None:
        return np.zeros((0, 2, 3))
    b = for_set(ctx.mesh, ("gel boxes", ctx.opt.caster),
                 lambda: occluder_boxes(occ.clear.mesh)).copy()
    b[:, 0] -= ctx.eps
    b[:, 1] += ctx.eps
    return np.ascontiguousarray(b, np.float64)


def _native_tables(ctx: Context) -> _Native | None:
    """The compiled path's tables, or None when it does not apply (no C module, no Embree,
    no faces): then the numpy path renders."""
    if _C is None:
        return None
    run = _embree_run(ctx.caster)
    if run is None or ctx.mesh.n_faces == 0:
        return None
    shadows, soft = ctx.shadows, ctx.soft
    hard = np.array([shadows and not (soft and r > 0) for r in ctx.radius], bool)
    order = np.concatenate([np.flatnonzero(hard), np.flatnonzero(~hard)]).astype(np.int32)
    kind = (ctx.smooth.astype(np.uint8) * F_SMOOTH | ctx.two.astype(np.uint8) * F_TWO
            | ctx.clear_face.astype(np.uint8) * F_CLEAR | (ctx.ks > 0).astype(np.uint8) * F_SHINY)
    f64 = np.float64
    return _Native(run=run,
                   center=np.ascontiguousarray(ctx.caster.center, f64),
                   fn=np.ascontiguousarray(ctx.fn, f64),
                   corners=np.ascontiguousarray(ctx.corners, f64),
                   kind=np.ascontiguousarray(kind, np.uint8),
                   rho=np.ascontiguousarray(ctx.rho, f64), ks=np.ascontiguousarray(ctx.ks, f64),
                   ns=np.ascontiguousarray(ctx.ns, f64), order=order,
                   packed=np.ascontiguousarray(ctx.pack.packed, f64),
                   gel_boxes=_gel_boxes(ctx), lamp_pos=np.ascontiguousarray(ctx.pack.pos, f64),
                   n_hard=int(hard.sum()), shadows=shadows)


class _CameraRays:
    """The camera's rays of pixels a..b, made by the compiled pass: float64 directions (the
    origin is the camera's) and the float32 copies, re-centred on the set, that Embree takes."""

    def __init__(self, cam: Camera, center: np.ndarray) -> None:
        self.cam = cam
        self.axes = np.ascontiguousarray(cam.axes(), np.float64)
        self.pos = np.ascontiguousarray(cam.position, np.float64)
        self.o64 = self.pos.reshape(1, 3)
        self.center = center

    def __call__(self, a: int, b: int) -> tuple:
        n = b - a
        o32 = np.empty((n, 3), np.float32)
        d32 = np.empty((n, 3), np.float32)
        d64 = np.empty((n, 3), np.float64)
        _C.camera_rays(a, b, self.cam.width, self.cam.height, self.cam.tan_half, self.axes,
                       self.pos, self.center, o32, d32, d64)
        return self.o64, 0, d64, o32, d32


def _rays32(nat: _Native, o: np.ndarray, d: np.ndarray) -> tuple:
    """Rays (float64 origins and directions (n, 3)) with the float32 copies Embree takes."""
    o = np.ascontiguousarray(o, np.float64)
    d = np.ascontiguousarray(d, np.float64)
    return (o, 3, d, np.ascontiguousarray(o - nat.center, np.float32),
            np.ascontiguousarray(d, np.float32))


def _trace_native(ctx: Context, nat: _Native, rays: tuple, rows: int | np.ndarray,
                  weight: np.ndarray | None, depths: range, out: np.ndarray, depth: np.ndarray,
                  ) -> Traced:
    """The numpy path's tracing on the compiled passes (twin/_native/shade.c): ``rays`` as
    :class:`_CameraRays` or :func:`_rays32` give them; the same results, layers and
    continued rays."""
    res = Traced()
    counts, layers = res.counts, res.layers
    for k in depths:
        o64, ostride, d64, o32, d32 = rays
        n = len(d64)
        if n == 0:
            return res
        h = nat.run(o32, d32, dists=np.full(n, FAR, np.float32), query="INTERSECT", output=1)
        counts["camera" if k == 0 else "transmitted"] += n
        idx = np.empty((n,), np.int64)
        face = np.empty((n,), np.int32)
        x, nv, ngv, da = (np.empty((n, 3)) for _ in range(4))
        t = np.empty((n,), np.float64)
        fl = np.empty((n,), np.uint8)
        row0 = rows if isinstance(rows, int) else 0
        m = _C.hits(n, row0, o64, ostride, d64, _c(h["primID"], np.int32), _c(h["u"]),
                    _c(h["v"]), _c(h["tfar"]), nat.fn, nat.corners, nat.kind,
                    depth if k == 0 else _F64_EMPTY, idx, face, x, nv, ngv, da, t, fl)
        if m == 0:
            return res
        idx, face, fl, t = idx[:m], face[:m], fl[:m], t[:m]
        x, nv, ngv, da = x[:m], nv[:m], ngv[:m], da[:m]
        r = idx + rows if isinstance(rows, int) else np.take(rows, idx)
        wa = None if weight is None else np.ascontiguousarray(np.take(weight, idx, axis=0))
        counts["shadow"] += _shade_native(ctx, nat, x, nv, ngv, da, face, fl, r, wa, out)
        if ctx.opt.level == "bounce":  # kept for the indirect pass only
            rho = np.take(ctx.rho, face, axis=0)
            rho[(fl & H_OK) == 0] = 0.0
            layers.append(Layer(r, x, nv, rho if wa is None else wa * rho, t,
                                 np.full(len(r), k == 0)))
        go = np.flatnonzero(fl & F_CLEAR)
        if len(go) == 0:
            return res
        front = (fl & H_FRONT) != 0
        rows, o, d, weight = continued(ctx, go, r, face.astype(np.int64), x, da, ngv, front, wa)
        if len(o) == 0:
            return res
        rays = _rays32(nat, o, d)
    res.onward = Onward(rows, rays[0], rays[2], weight)
    return res


def _c(a: np.ndarray, dtype: type = np.float32) -> np.ndarray:
    return np.ascontiguousarray(a, dtype)


def _shade_native(ctx: Context, nat: _Native, x: np.ndarray, nv: np.ndarray, ngv: np.ndarray,
                  da: np.ndarray, face: np.ndarray, fl: np.ndarray, rows: np.ndarray,
                  wa: np.ndarray | None, out: np.ndarray) -> int:
    """The numpy path's shading on the compiled passes, adding the weighted luminance into
    ``out`` at ``rows``; returns the number of shadow rays cast. One pass makes every lit
    pair's E = E⊥ max(N·L, 0), specular term and float32 shadow ray (:func:`_pairs`); Embree
    answers the hard pairs in one OCCLUDED query (:func:`_hard_pairs`); disc lamps at the soft
    level are sampled (:func:`_soft_pairs`); one pass accumulates the luminance."""
    pk = ctx.pack
    rows = np.ascontiguousarray(rows, np.int64)
    wbuf = _F64_EMPTY if wa is None else wa
    if pk.n == 0:
        _C.accumulate(len(x), rows, face, fl, wbuf, nat.rho, ctx.amb, np.zeros((0, 3)), 0,
                      _I32_EMPTY, _I32_EMPTY, _F64_EMPTY, _F64_EMPTY, 0, _I32_EMPTY,
                      _F32_EMPTY, _F64_EMPTY, _I64_EMPTY, _F64_EMPTY, out)
        return 0
    pr = _pairs(ctx, nat, x, nv, ngv, da, face, fl)
    res, tints = _hard_pairs(ctx, nat, pr, x, ngv)
    grey, n_soft = _soft_pairs(ctx, nat, pr, x, ngv, tints)
    if tints:
        tp = np.concatenate([t[0] for t in tints]).astype(np.int64)
        tv = np.ascontiguousarray(np.concatenate([t[1] for t in tints]), np.float64)
    else:
        tp, tv = _I64_EMPTY, _F64_EMPTY
    _C.accumulate(len(x), rows, face, fl, wbuf, nat.rho, ctx.amb, pk.rgb, pr.n, pr.hit,
                  pr.lamp, pr.e, pr.spec, pr.n_hard, res, pr.t32, grey, tp, tv, out)
    return pr.n_hard + n_soft


@dataclass
class _Pairs:
    """The lit pixel–lamp pairs of a batch (shade.c ``pairs``), the hard-shadowed lamps'
    first: hit and lamp per pair, E [lx] and specular term [lx], the float32 shadow rays of
    the hard pairs, each ordered lamp's end, the pair count ``n`` and the hard ones'."""

    hit: np.ndarray
    lamp: np.ndarray
    e: np.ndarray
    spec: np.ndarray
    o32: np.ndarray
    d32: np.ndarray
    t32: np.ndarray
    lamp_end: np.ndarray
    n: int
    n_hard: int


def _pairs(ctx: Context, nat: _Native, x: np.ndarray, nv: np.ndarray, ngv: np.ndarray,
           da: np.ndarray, face: np.ndarray, fl: np.ndarray) -> _Pairs:
    """Every lit pair of the batch, in one compiled pass."""
    pk = ctx.pack
    cap = len(x) * pk.n
    ph, pl = np.empty((cap,), np.int32), np.empty((cap,), np.int32)
    pe, pg = np.empty((cap,), np.float64), np.empty((cap,), np.float64)
    nh_l = nat.n_hard
    if nh_l:
        o32, d32 = np.empty((cap, 3), np.float32), np.empty((cap, 3), np.float32)
        t32 = np.empty((cap,), np.float32)
    else:
        o32 = d32 = t32 = _F32_EMPTY
    lend = np.empty(pk.n, np.int64)
    n = _C.pairs(len(x), x, nv, ngv, da, face, fl, nat.packed, nat.order, nh_l, pk.output,
                 nat.ks, nat.ns, int(ctx.opt.specular == "phong"), ctx.eps, nat.center,
                 ph, pl, pe, pg, o32, d32, t32, lend)
    nh = int(lend[nh_l - 1]) if nh_l and n else 0
    return _Pairs(ph, pl, pe, pg, o32, d32, t32, lend, n, nh)


def _hard_pairs(ctx: Context, nat: _Native, pr: _Pairs, x: np.ndarray, ngv: np.ndarray,
                ) -> tuple[np.ndarray, list[tuple]]:
    """Embree's OCCLUDED answer for every hard pair (0: blocked), and the RGB visibility of
    the blocked pairs whose segment meets a gel's box (:func:`_through_gels`)."""
    nh = pr.n_hard
    if not nh:
        return _I32_EMPTY, []
    res = _c(nat.run(pr.o32[:nh], pr.d32[:nh], dists=pr.t32[:nh], query="OCCLUDED"), np.int32)
    if not len(nat.gel_boxes):
        return res, []
    b = np.empty(nh, np.int64)
    k = _C.gel_blocked(nh, res, pr.t32, pr.hit, pr.lamp, x, ngv, nat.lamp_pos, ctx.eps,
                       nat.gel_boxes, b)
    return res, (_through_gels(ctx, nat.run, pr.o32, pr.d32, pr.t32, b[:k]) if k else [])


def _soft_pairs(ctx: Context, nat: _Native, pr: _Pairs, x: np.ndarray, ngv: np.ndarray,
                tints: list[tuple]) -> tuple[np.ndarray, int]:
    """The visibility [1] of the pairs after the hard ones (empty: 1): disc lamps at the soft
    level sampled by :func:`twin.sampling.soft_transmission` (pairs through a gel appended to
    ``tints``), and the shadow rays cast."""
    if not (pr.n > pr.n_hard and nat.shadows):
        return _F64_EMPTY, 0
    pk, opt = ctx.pack, ctx.opt
    grey = np.ones(pr.n)
    n_rays = 0
    for oi in range(nat.n_hard, pk.n):
        a = int(pr.lamp_end[oi - 1]) if oi else 0
        b = int(pr.lamp_end[oi])
        if b == a:
            continue
        li = int(nat.order[oi])
        j = pr.hit[a:b]
        q = np.broadcast_to(pk.pos[li], (b - a, 3))
        vis, _ = soft_transmission(ctx.occ, np.take(x, j, axis=0), np.take(ngv, j, axis=0), q,
                                   np.broadcast_to(pk.frame[li], (b - a, 3, 3)),
                                   np.full(b - a, ctx.radius[li]), opt.samples, ctx.eps,
                                   "sobol", opt.seed + li)
        reps = max(2, min(REPLICATES, opt.samples))  # as soft_transmission splits
        n_rays += (b - a) * reps * max(1, opt.samples // reps)
        g, tint = split_grey(vis, np.arange(a, b))
        grey[a:b] = g
        if tint is not None:
            tints.append(tint)
    return grey, n_rays


def _through_gels(ctx: Context, run: Callable, o32: np.ndarray, d32: np.ndarray, t32: np.ndarray,
                  b: np.ndarray) -> list[tuple]:
    """Pairs ``b`` that the query against every face found blocked and whose segment meets a
    gel's box (``shade.gel_blocked``): their float32 rays step from hit to hit through the
    whole set (the first opaque face met blocks; each transmissive face multiplies by its
    k_t, and the ray goes on ε past it, as :func:`twin.shadows.transmission` does, in float64
    from the float32 rays; more than MAX_TRANSMISSIVE_HITS crossings count as blocked).
    Returns [(pair indices, RGB visibility (k, 3))] for the accumulation; blocked rays that
    meet no gel box stay 0."""
    acc = np.ones((len(b), 3))
    o = np.take(o32, b, axis=0).astype(np.float64)
    d32b = np.take(d32, b, axis=0)
    d = d32b.astype(np.float64)
    tf = np.take(t32, b).astype(np.float64)
    live = np.arange(len(b))
    for _ in range(MAX_TRANSMISSIVE_HITS):
        h = run(np.ascontiguousarray(o[live], np.float32), np.ascontiguousarray(d32b[live]),
                dists=np.ascontiguousarray(tf[live], np.float32), query="INTERSECT", output=1)
        f = h["primID"]
        hit = f >= 0
        if not hit.any():
            break
        a = live[hit]
        acc[a] *= np.take(ctx.kt, f[hit], axis=0)  # an opaque face: k_t = 0
        step = h["tfar"][hit].astype(np.float64) + ctx.eps
        o[a] += step[:, None] * d[a]
        tf[a] -= step
        live = a[(tf[a] > 0) & np.any(acc[a] > 0, axis=1)]
        if len(live) == 0:
            break
    else:
        acc[live] = 0.0  # more crossings than we follow: treat as blocked
    return [(b, acc)]
