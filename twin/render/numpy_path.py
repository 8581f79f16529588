"""The renderer's numpy path: the reference for the compiled one (:mod:`twin.render.native_path`)
and what runs without it or on the numpy ray caster. See the Notes of :mod:`twin.render`.
"""

from __future__ import annotations

import math

import numpy as np

from twin.direct import unit_contributions
from twin.raycast.base import FAR, segment_rays
from twin.reflect import blinn_specular, phong_specular
from twin.render.camera import Camera, pixel_rays
from twin.render.context import Context
from twin.render.trace import (
    MAX_DEPTH,
    Layer,
    Onward,
    Traced,
    Tracer,
    continued,
    scatter_add,
    scatter_set,
    split_grey,
)
from twin.sampling import REPLICATES, soft_transmission
from twin.shadows import segments, transmission

#: camera rays per work item
CHUNK = 65536


class NumpyTracer(Tracer):
    """The numpy path: camera rays made at once (:func:`twin.render.camera.pixel_rays`), a
    chunk traces its first surfaces; the rays that go on are traced together afterwards."""

    name = "numpy"
    chunk = CHUNK
    guided = False

    def __init__(self, ctx: Context, cam: Camera) -> None:
        self.ctx = ctx
        self.o, self.d = pixel_rays(cam)

    def new_depth(self, n: int) -> np.ndarray:
        return np.full(n, np.inf)

    def camera(self, a: int, b: int, out: np.ndarray, depth: np.ndarray) -> Traced:
        return _trace(self.ctx, self.o[a:b], self.d[a:b], a, None, range(1), out, depth)

    def onward(self, rays: Onward, out: np.ndarray, depth: np.ndarray) -> Traced:
        return _trace(self.ctx, rays.o, rays.d, rays.rows, rays.weight, range(1, MAX_DEPTH),
                      out, depth)


def _trace(ctx: Context, o: np.ndarray, d: np.ndarray, rows: int | np.ndarray,
           weight: np.ndarray | None, depths: range, out: np.ndarray, depth: np.ndarray,
           ) -> Traced:
    """Follow rays (origins ``o``, directions ``d`` (n, 3)) through the layers ``depths``
    (0: the camera's), shading every surface met into ``out`` at the rays' pixel ``rows``
    (n,) — or ``rows + ray index`` for a chunk of camera rays — with RGB ``weight`` (n, 3)
    (None: 1). Returns ray counts, the layers kept for the bounce pass, and the rays that go
    on through glass and gels. The camera layer works on the
    chunk's arrays as they are; only rays that pass a transmissive surface are copied."""
    res = Traced()
    counts, layers = res.counts, res.layers
    for k in depths:
        if len(o) == 0:
            return res
        h = ctx.caster.intersect(o, d)
        counts["camera" if k == 0 else "transmitted"] += len(o)
        hit = np.flatnonzero(h.hit)
        if len(hit) == 0:
            return res
        r = rows + hit if isinstance(rows, int) else rows[hit]
        face, t = h.face[hit], h.t[hit]
        da = np.take(d, hit, axis=0)
        x = np.take(o, hit, axis=0)
        x += t[:, None] * da
        if k == 0:
            depth[r] = t
        nv, ngv, front = _normals(ctx, face, np.take(h.bary, hit, axis=0), da)
        ok = front | ctx.two[face]
        rho = np.take(ctx.rho, face, axis=0)
        if not ok.all():
            rho[~ok] = 0.0
        lum, n_shadow = _shade(ctx, x, nv, ngv, -da, face, rho, ok)
        counts["shadow"] += n_shadow
        wa = None if weight is None else np.take(weight, hit, axis=0)
        if isinstance(rows, int) and len(hit) == len(o):  # every camera ray of the chunk hit
            out[rows:rows + len(o)] += lum
        else:
            scatter_add(out, r, lum if wa is None else wa * lum)
        if ctx.opt.level == "bounce":  # kept for the indirect pass only
            layers.append(Layer(r, x, nv, rho if wa is None else wa * rho, t,
                                 np.full(len(r), k == 0)))
        # continue through transmissive surfaces
        go = np.flatnonzero(ctx.clear_face[face])
        if len(go) == 0:
            return res
        rows, o, d, weight = continued(ctx, go, r, face, x, da, ngv, front, wa)
    if len(o) > 0:
        res.onward = Onward(rows, o, d, weight)
    return res


def _normalised(v: np.ndarray) -> np.ndarray:
    """Rows of ``v`` (N, 3) scaled to unit length (rows of length 0 stay 0). Plain form: the
    inputs here are interpolated unit normals, of length near 1, so no overflow guard."""
    n2 = np.einsum("ij,ij->i", v, v)
    return v * (1.0 / np.sqrt(np.where(n2 > 0, n2, 1.0)))[:, None]


def _normals(ctx: Context, face: np.ndarray, bary: np.ndarray, d: np.ndarray,
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Smooth and geometric unit normals on the viewer's side, and whether that side is the
    face's front (its winding normal's side). Hits on flat faces (corner normals equal to the
    face normal) take the geometric normal without interpolating."""
    ng = np.take(ctx.fn, face, axis=0)
    front = np.einsum("ij,ij->i", ng, d) <= 0.0
    sgn = np.where(front, 1.0, -1.0)
    ngv = ng * sgn[:, None]
    ns = ngv.copy()
    j = np.flatnonzero(ctx.smooth[face])
    if len(j):
        c = np.take(ctx.corners, face[j], axis=0)  # (m, 3 corners, 3)
        u, v = np.take(bary[:, 0], j), np.take(bary[:, 1], j)
        wts = np.stack([1.0 - u - v, u, v], axis=1)
        nj = _normalised(np.einsum("pk,pkj->pj", wts, c)) * sgn[j, None]
        # at silhouettes an interpolated normal can face away from the eye: use the face's
        bad = np.flatnonzero(np.einsum("ij,ij->i", nj, np.take(d, j, axis=0)) >= 0.0)
        if len(bad):
            nj[bad] = np.take(ngv, j[bad], axis=0)
        scatter_set(ns, j, nj)
    return ns, ngv, front


class _Surface:
    """The points a batch shades: positions ``x`` (P, 3) [m], smooth and geometric normals on
    the viewer's side, the direction ``view`` to the eye, faces, ρ (P, 3), and the same
    arrays transposed (3, P) for the per-lamp 1-D passes."""

    def __init__(self, ctx: Context, x: np.ndarray, nv: np.ndarray, ngv: np.ndarray,
                 view: np.ndarray, face: np.ndarray, rho: np.ndarray) -> None:
        self.x, self.nv, self.ngv, self.view, self.face, self.rho = x, nv, ngv, view, face, rho
        self.ks = ctx.ks[face]
        self.shiny = bool(np.any(self.ks > 0))
        self.x_t = np.ascontiguousarray(x.T)
        self.n_t = np.ascontiguousarray(nv.T)
        self.g_t = np.ascontiguousarray(ngv.T) if ctx.shadows else None


def _shade(ctx: Context, x: np.ndarray, nv: np.ndarray, ngv: np.ndarray, view: np.ndarray,
           face: np.ndarray, rho: np.ndarray, ok: np.ndarray) -> tuple[np.ndarray, int]:
    """Reflected luminance [cd/m²] (P, 3) toward ``view`` at points ``x``, and the number of
    shadow rays cast.

    Lamp by lamp, on the points each lamp lights only, with 1-D arrays: the per-lamp diffuse
    illuminance w_l = T_l E⊥_l max(N·L_l, 0) [lx] and specular term k_s s_l T_l E⊥_l [lx] go
    into dense (L, P) tables, and L = (ρ ⊙ (E_a + Σ_l w_l rgb_l) + Σ_l spec_l rgb_l)/π is one
    matrix product per table. Pairs whose visibility differs between channels (through a gel)
    are added with their RGB visibility.
    """
    pk = ctx.pack
    if pk.n == 0:
        return rho * ctx.amb / math.pi, 0
    e_t = np.ascontiguousarray((unit_contributions(x, None, pk) * pk.output).T)  # (L, P) [lx]
    if not ok.all():
        e_t[:, ~ok] = 0.0  # one-sided faces seen from behind reflect nothing
    srf = _Surface(ctx, x, nv, ngv, view, face, rho)
    diffuse = np.zeros((pk.n, len(x)))  # w_l [lx]
    glossy = np.zeros((pk.n, len(x))) if srf.shiny else None  # k_s s_l T_l E⊥_l [lx]
    tinted = np.zeros((len(x), 3))  # pairs seen through a gel, RGB [lx]
    n_rays = 0
    for li in range(pk.n):
        n_rays += _lamp_terms(ctx, srf, li, e_t[li], diffuse, glossy, tinted)
    lum = rho * (ctx.amb + diffuse.T @ pk.rgb)
    if glossy is not None:
        lum += glossy.T @ pk.rgb
    lum += tinted
    return lum / math.pi, n_rays


def _lit(ctx: Context, srf: _Surface, li: int, e_l: np.ndarray,
         ) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """The points lamp ``li`` lights (E⊥ > 0, facing it), their cos θ = N·L and E⊥ [lx]."""
    idx = np.flatnonzero(e_l > 0)
    if len(idx) == 0:
        return None
    v = ctx.pack.pos[li][:, None] - np.take(srf.x_t, idx, axis=1)  # (3, n) toward the lamp [m]
    cos = np.einsum("ij,ij->j", np.take(srf.n_t, idx, axis=1), v)
    d2 = np.einsum("ij,ij->j", v, v)
    front = np.flatnonzero(cos > 0)  # at the lamp itself v = 0: unlit
    if len(front) == 0:
        return None
    if len(front) < len(idx):
        idx, cos, d2 = idx[front], cos[front], d2[front]
    return idx, np.minimum(cos / np.sqrt(d2), 1.0), np.take(e_l, idx)


def _visibility(ctx: Context, srf: _Surface, li: int, idx: np.ndarray,
                ) -> tuple[np.ndarray | None, tuple | None, int]:
    """Lamp ``li``'s visibility [1] from the points ``idx`` as :func:`split_grey` gives it
    (None, None: no shadows), and the shadow rays cast."""
    if not ctx.shadows:
        return None, None, 0
    pk = ctx.pack
    if ctx.soft and ctx.radius[li] > 0:
        n = ctx.opt.samples
        q = np.broadcast_to(pk.pos[li], (len(idx), 3))
        vis, _ = soft_transmission(ctx.occ, srf.x[idx], srf.ngv[idx], q,
                                   np.broadcast_to(pk.frame[li], (len(idx), 3, 3)),
                                   np.full(len(idx), ctx.radius[li]), n, ctx.eps, "sobol",
                                   ctx.opt.seed + li)
        reps = max(2, min(REPLICATES, n))  # as soft_transmission splits them
        return (*split_grey(vis, np.arange(len(idx))), len(idx) * reps * max(1, n // reps))
    return (*_hard_visibility(ctx, srf.x_t, srf.g_t, idx, pk.pos[li]), len(idx))


def _glossy(ctx: Context, srf: _Surface, li: int, idx: np.ndarray, ep: np.ndarray,
            ) -> tuple[np.ndarray, np.ndarray] | None:
    """The specular terms k_s s_l E⊥_l [lx] of lamp ``li`` at the shiny points of ``idx``:
    (positions in ``idx``, terms), or None."""
    if not srf.shiny:
        return None
    sh = np.flatnonzero(np.take(srf.ks, idx) > 0)
    if len(sh) == 0:
        return None
    j = idx[sh]
    lv = ctx.pack.pos[li] - np.take(srf.x, j, axis=0)
    light = lv / np.sqrt(np.einsum("ij,ij->i", lv, lv))[:, None]
    spec = blinn_specular if ctx.opt.specular == "blinn" else phong_specular
    lobe = spec(np.take(srf.nv, j, axis=0), light, np.take(srf.view, j, axis=0),
                ctx.ns[srf.face[j]])
    return sh, srf.ks[j] * lobe * ep[sh]


def _lamp_terms(ctx: Context, srf: _Surface, li: int, e_l: np.ndarray, diffuse: np.ndarray,
                glossy: np.ndarray | None, tinted: np.ndarray) -> int:
    """Lamp ``li``'s row of the diffuse and specular tables and its light through gels (added
    into ``tinted``); returns the shadow rays cast."""
    lit = _lit(ctx, srf, li, e_l)
    if lit is None:
        return 0
    idx, cos, ep = lit
    grey, tint, n_rays = _visibility(ctx, srf, li, idx)
    e = ep * cos  # E [lx] unoccluded
    w = e if grey is None else e * grey
    gl = _glossy(ctx, srf, li, idx, ep)
    if tint is not None:  # through a gel: RGB visibility (grey is 0 there)
        c, vis = tint
        f = srf.rho[idx[c]] * e[c, None]
        if gl is not None:
            gs = np.zeros(len(idx))
            gs[gl[0]] = gl[1]
            f += gs[c, None]
        tinted[idx[c]] += f * vis * ctx.pack.rgb[li]
    if gl is not None and grey is not None:
        gl = (gl[0], gl[1] * grey[gl[0]])
    diffuse[li, idx] = w
    if gl is not None:
        glossy[li, idx[gl[0]]] = gl[1]
    return n_rays


def _hard_visibility(ctx: Context, x_t: np.ndarray, g_t: np.ndarray, idx: np.ndarray,
                     q: np.ndarray) -> tuple[np.ndarray, tuple | None]:
    """Hard-shadow visibility [1] of the lamp point ``q`` [m] from the points ``idx`` of
    ``x_t`` (3, P) with viewer-side geometric normals ``g_t`` (3, P), as
    :func:`split_grey` gives it: (n,) where R, G and B agree (0 blocked, 1 clear), and the
    pairs seen through a gel with their RGB transmission.

    On Embree the float32 rays go straight to the adapter: one OCCLUDED query against every
    face; only the segments it finds blocked are asked again (the same float32 rays) against
    the opaque faces, and only those that no opaque face blocks step through the gels
    (:func:`twin.shadows.transmission`)."""
    occ = ctx.occ
    everything = occ.opaque if occ.clear is None else ctx.caster
    p = np.take(x_t, idx, axis=1).T
    g = np.take(g_t, idx, axis=1).T
    ends = np.broadcast_to(q, p.shape)
    if getattr(everything, "raw_occluded", None) is None:  # the numpy reference caster
        return split_grey(_hard_transmission(ctx, p, g, ends), np.arange(len(idx)))
    o32, d32, tf = segment_rays(p, g, ends, ctx.eps, everything.center, np.float32)
    t32 = np.minimum(tf, FAR).astype(np.float32)
    blocked = (everything.raw_occluded(o32, d32, t32) == 0) & (tf > 0)
    grey = np.where(blocked, 0.0, 1.0)
    b = np.flatnonzero(blocked)
    if occ.clear is None or len(b) == 0:
        return grey, None
    opaque = occ.opaque
    if opaque is not None and np.array_equal(opaque.center, everything.center):
        # the same float32 rays (a sub-mesh keeps the set's vertices, so its centre)
        shut = opaque.raw_occluded(np.take(o32, b, axis=0), np.take(d32, b, axis=0),
                                   t32[b]) == 0
        b = b[~shut]
    if len(b) == 0:
        return grey, None
    o, dd, tfb = segments(p[b], g[b], ends[b], ctx.eps)
    g_b, tint = split_grey(transmission(occ, o, dd, tfb, ctx.eps), b)
    grey[b] = g_b
    return grey, tint


def _hard_transmission(ctx: Context, x: np.ndarray, n: np.ndarray, q: np.ndarray,
                       ) -> np.ndarray:
    """(P, 3) RGB visibility of points q from x on a caster without raw float32 queries
    (the numpy reference): opaque faces first, then only the segments that meet a gel step
    through it (:func:`twin.shadows.transmission`)."""
    occ = ctx.occ
    out = np.ones((len(x), 3))
    live = np.ones(len(x), bool)
    if occ.opaque is not None:
        blocked = _blocked(occ.opaque, x, n, q, ctx.eps)
        out[blocked] = 0.0
        live &= ~blocked
    if occ.clear is not None and live.any():
        idx = np.flatnonzero(live)
        idx = idx[_blocked(occ.clear, x[idx], n[idx], q[idx], ctx.eps)]
        if len(idx):
            o, d, tf = segments(x[idx], n[idx], q[idx], ctx.eps)
            out[idx] = transmission(occ, o, d, tf, ctx.eps)
    return out


def _blocked(caster, x: np.ndarray, n: np.ndarray, q: np.ndarray, eps: float) -> np.ndarray:
    """(P,) True where a face of ``caster`` crosses the offset segment x → q."""
    fused = getattr(caster, "occluded_segments", None)
    if fused is not None:
        return fused(x, n, q, eps)
    o, d, tf = segments(x, n, q, eps)
    return caster.occluded(o, d, tf) & (tf > 0)
