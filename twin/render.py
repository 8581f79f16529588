"""Ray-traced previews: the twin's full model seen through a camera, in luminance [cd/m²].

Notes
-----
Every pixel's ray (:mod:`twin.camera`) is intersected with the set by Embree. At the first
surface x, with V the direction back to the eye and N the (smooth) normal on V's side, the
reflected luminance is the Hearn & Baker model in photometric units (:mod:`twin.reflect`):

    L = (1/π) [ρ ⊙ E_a + Σ_l rgb_l ⊙ T_l E⊥_l (ρ max(N·L_l, 0) + k_s s_l)]

with ρ = k_d the surface's diffuse reflectance (RGB; k_a = k_d for set surfaces), E_a the
ambient illuminance (RGB; at the bounce level plus the indirect illuminance), E⊥_l the
lamp's illuminance at normal incidence from the Warn kernel of :mod:`twin.illuminance`
(concentration, cone, flaps, doors, attenuation or 1/(d² + r²), dimmer output),
rgb_l its unit-luminance colour, T_l the RGB visibility at the chosen fidelity level
(1; hard shadows through gels by :mod:`twin.shadows`; the sampled disc of
:mod:`twin.sampling`) and s_l the specular lobe (N·H)^n_s (Blinn) or (V·R)^n_s (Phong), lit
and viewed from the front only. A one-sided surface seen from behind reflects nothing.

Transparency: where the surface has a transmittance k_t > 0 the ray continues and the pixel
gets L(x) + k_t ⊙ L(behind) — the Hearn & Baker blend I = (1 − k_t) I_refl + k_t I_trans with
the (1 − k_t) already inside ρ (ρ + k_t ≤ 1 is enforced). A surface of refractive index
η ≠ 1 is an interface of a solid: entering from its front the ray bends by Snell's law
(η_i = 1, η_t = η), leaving from behind η_i = η, η_t = 1, and beyond the critical angle it
is totally internally reflected, keeping the k_t share (:func:`twin.reflect.refract`).
Surfaces of η = 1 (gels, diffusion frames) pass the ray straight. No Fresnel term.

Normals: the corner normals of each face average the area-weighted normals of the faces
around the corner that lie within ``crease_deg`` of it (smooth spheres, sharp boxes), and are
interpolated with the hit's barycentrics (Phong shading); the geometric normal sets the
side and the shadow rays' offset, which scales with the scene (:func:`twin.shadows.ray_offset`).

Bounce: the indirect illuminance (:func:`twin.bounce.indirect`) is computed at every
``bounce_stride``-th pixel of the first hits and interpolated to the others with bilinear
weights restricted to lattice points on the same surface (normals within 25°, depth within
5 %); pixels without such a neighbour are gathered themselves. Indirect light is smooth, so
this costs 1/stride² of a per-pixel gather.

The luminance image is tone-mapped by :mod:`twin.tonemap` (the luminance shown as white is
stated). The work runs in chunks of pixels on two threads (Embree and numpy release the GIL;
numpy keeps it through 2-D fancy indexing, so gathers use ``np.take`` and scatters go column
by column). Per chunk: one Warn-kernel call for every hit and lamp; per lamp, 1-D passes over
the pairs it lights, one float32 OCCLUDED query straight to the Embree adapter against every
face (segments it finds blocked are asked again against the opaque faces, and only the rest
step through gels), and the diffuse and specular terms stored in (L, P) tables that one
matrix product turns into RGB. Rays that pass glass or a gel are followed for all chunks
together after the camera layer.

Compiled path (twin/_native/shade.c, used when it is built and the caster is Embree; the
numpy path above stays the reference and renders everything else): per chunk of up to
16384 camera rays (smaller toward the end, so both threads finish together), one C pass
makes the rays (float64, and the float32 copies re-centred on the
set that Embree takes), embreex's ``run`` intersects them on the chunk's own thread, one
pass turns the hits into points, viewer-side normals and face flags, and one pass over the
lamps and hits finds every lit pair (N·L > 0 first, then E⊥ from the Warn kernel of
twin/_native/warn_kernel.h), its diffuse term E⊥ max(N·L, 0), its specular term and its
float32 shadow ray, built as :func:`twin.raycast.base.segment_rays` builds it. One OCCLUDED
query answers every hard pair; a blocked ray whose segment meets a transmissive face's box
(a cone test per lamp and box, then the slab test) steps through the set from hit to hit
for its RGB transmission; disc lamps at the soft level go to
:func:`twin.sampling.soft_transmission`; one pass adds ρ ⊙ (E_a + Σ w_l rgb_l) + Σ spec_l
rgb_l (over π, times the ray's weight) into the image; rays that pass glass or a gel go on
in the same chunk (on its thread). The set's Embree scenes and corner normals are kept per
mesh (its arrays are read-only) for the next render of the same set, the lamp pack for the
last few rigs, and the worker threads for the process.
"""

from __future__ import annotations

import math
import os
import threading
import time
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field, replace
from functools import lru_cache

import numpy as np

from twin.camera import Camera, pixel_rays
from twin.geometry import Mesh
from twin.illuminance import LampPack, ambient_rgb, pack_lamps
from twin.raycast import make_caster
from twin.render_common import (  # noqa: F401 (corner_normals: public)
    LEVELS,
    MAX_DEPTH,
    _for_set,
    _Layer,
    _smooth_normals,
    corner_normals,
)
from twin.render_native import _CameraRays, _native_tables, _trace_native
from twin.render_numpy import _trace
from twin.scene import Scene
from twin.shadows import prepare, ray_offset, scene_size
from twin.tonemap import auto_white, to_8bit

#: camera rays per work item
CHUNK = 65536
#: camera rays per work item of the compiled path (its per-hit arrays stay near the cache)
NATIVE_CHUNK = 16384
#: bounce interpolation: neighbours on the same surface within these limits
SAME_NORMAL_COS = math.cos(math.radians(25.0))
SAME_DEPTH_REL = 0.05


@dataclass(frozen=True)
class RenderOptions:
    """How to render: fidelity ``level``; ``samples`` disc samples per pixel–lamp pair (soft);
    ``bounce_samples`` paths per gathered pixel and ``bounces`` k (bounce); ``bounce_stride``
    [px] of the gather lattice; ``subpixels`` s (s × s rays per pixel, averaged);
    ``specular`` "blinn" | "phong"; ``crease_deg`` [°] of smooth normals; ``caster``
    "embree" | "numpy" | "auto"; ``seed``; ``threads``."""

    level: str = "shadows"
    samples: int = 16
    bounce_samples: int = 64
    bounces: int | None = 2
    bounce_stride: int = 8
    subpixels: int = 1
    specular: str = "blinn"
    crease_deg: float = 30.0
    caster: str = "auto"
    seed: int = 0
    threads: int = max(1, min(2, os.cpu_count() or 1))

    def __post_init__(self) -> None:
        if self.level not in LEVELS:
            raise ValueError(f"unknown fidelity level '{self.level}' ({', '.join(LEVELS)})")
        if self.specular not in ("blinn", "phong"):
            raise ValueError("specular must be 'blinn' or 'phong'")
        if self.samples < 1 or self.subpixels < 1 or self.bounce_stride < 1:
            raise ValueError("samples, subpixels and bounce_stride must be >= 1")


@dataclass(frozen=True)
class RenderResult:
    """A rendered preview: ``luminance`` (H, W, 3) [cd/m²] linear RGB; ``hit`` (H, W) share
    of each pixel's rays that met the set [1]; ``depth`` (H, W) distance [m] to the first
    surface (inf: none); ``white_cd_m2`` the luminance shown as white and ``tone`` the
    mapping (:mod:`twin.tonemap`); ``rays`` counts by kind (camera, transmitted, shadow);
    ``seconds``; ``level``; ``explanation`` lines."""

    camera: Camera
    luminance: np.ndarray
    hit: np.ndarray
    depth: np.ndarray
    white_cd_m2: float
    tone: str
    rays: dict = field(default_factory=dict)
    seconds: float = 0.0
    level: str = "shadows"
    explanation: tuple[str, ...] = ()

    def image(self) -> np.ndarray:
        """(H, W, 3) uint8 sRGB."""
        return to_8bit(self.luminance, self.white_cd_m2, self.tone)

    @property
    def rays_total(self) -> int:
        return int(sum(self.rays.values()))


class _Context:
    """What every chunk needs: the scene packed, the casters, the per-face tables."""

    def __init__(self, scene: Scene, mesh: Mesh, cam: Camera, opt: RenderOptions) -> None:
        self.scene, self.mesh, self.opt = scene, mesh, opt
        self.pack = _lamp_pack(scene.lamps)
        self.amb = ambient_rgb(scene)
        self.caster = _for_set(mesh, ("caster", opt.caster),
                               lambda: make_caster(mesh, opt.caster))
        self.occ = _for_set(mesh, ("occluders", opt.caster), lambda: prepare(mesh, opt.caster)) \
            if LEVELS.index(opt.level) >= 1 else None
        self.eps = ray_offset(scene_size(mesh.vertices, self.pack.pos,
                                         np.asarray(cam.position, float)))
        self.fn = np.asarray(mesh.face_normals)
        self.corners, self.smooth = _for_set(mesh, ("normals", opt.crease_deg),
                                             lambda: _smooth_normals(mesh, opt.crease_deg))
        mats = mesh.materials
        fm = mesh.face_material
        self.rho = mesh.face_reflectance
        self.kt = mesh.face_transmittance
        self.clear_face = np.any(self.kt > 0, axis=1)
        self.two = mesh.face_two_sided
        self.ks = np.array([m.k_s for m in mats], float)[fm]
        self.ns = np.array([m.n_s for m in mats], float)[fm]
        self.eta = np.array([m.refractive_index for m in mats], float)[fm]
        self.radius = np.sqrt(self.pack.r2)
        self.native = _native_tables(self)


def render(scene: Scene, mesh: Mesh, cam: Camera, options: RenderOptions | None = None,
           progress: Callable[[int, int], None] | None = None) -> RenderResult:
    """Render ``scene`` (lamps, ambient) among the set ``mesh`` through ``cam``.

    ``progress(done, total)`` is called as work units (camera rays, then gathered pixels)
    finish. Returns a :class:`RenderResult` whose ``luminance`` is in cd/m².
    """
    opt = options or RenderOptions()
    t0 = time.perf_counter()
    s = opt.subpixels
    big = replace(cam, width=cam.width * s, height=cam.height * s)
    ctx = _Context(scene, mesh, big, opt)
    nat = ctx.native
    if nat is None:
        o, d = pixel_rays(big)
    else:  # rays made chunk by chunk on the worker threads
        cam_rays = _CameraRays(big, nat.center)
    n = big.width * big.height
    chunk = CHUNK if nat is None else NATIVE_CHUNK
    out = np.zeros((n, 3))
    # the compiled camera pass writes every ray's depth (inf for a miss)
    depth = np.full(n, np.inf) if nat is None else np.empty(n)
    counts = {"camera": 0, "transmitted": 0, "shadow": 0}
    layers: list[_Layer] = []
    spans = _spans(n, chunk, opt.threads if nat is not None else 0)
    total = n + (n // max(1, opt.bounce_stride) ** 2 if opt.level == "bounce" else 0)
    done = [0]

    going = []  # rays continuing through glass and gels, per chunk (numpy path)

    def work(a: int, b: int) -> tuple[dict, list[_Layer]]:
        if nat is None:
            c, lay, cont = _trace(ctx, o[a:b], d[a:b], a, None, range(1), out, depth)
        else:  # glass and gels followed in the chunk's thread too (its pixels only); rays
            # still going after MAX_DEPTH surfaces stop, as on the numpy path
            c, lay, _ = _trace_native(ctx, cam_rays(a, b), a, None, range(MAX_DEPTH), out,
                                      depth)
            cont = None
        if cont is not None:
            going.append(cont)
        return c, lay

    def finished(c: dict, lay: list[_Layer], k: int) -> None:
        for key, v in c.items():
            counts[key] += v
        layers.extend(lay)
        done[0] += k
        if progress is not None:
            progress(done[0], total)

    if opt.threads > 1 and len(spans) > 1:
        ex = _pool(opt.threads)
        futs = [(ex.submit(work, a, b), b - a) for a, b in spans]
        for f, k in futs:
            finished(*f.result(), k)
    else:
        for a, b in spans:
            finished(*work(a, b), b - a)
    if going:  # the transmitted layers of every chunk together: few rays, one pass each
        going.sort(key=lambda g: g[0][0])
        rows, oc, dc, wc = (np.concatenate(z) for z in zip(*going, strict=True))
        c, lay, _ = _trace(ctx, oc, dc, rows, wc, range(1, MAX_DEPTH), out, depth)
        finished(c, lay, 0)
    why = [_level_text(ctx, counts)]
    if opt.level == "bounce" and mesh.n_faces and layers:
        e_ind, text, n_gather = _indirect(ctx, big, layers, depth, progress, done, total)
        for lay, e in zip(layers, e_ind, strict=True):
            np.add.at(out, lay.ray, lay.w_rho * e / math.pi)
        why.append(text)
        counts["bounce_gathered"] = n_gather
    hit = np.isfinite(depth)
    h, w = cam.height, cam.width
    if s == 1:  # one ray per pixel: the arrays are the image (a mean of one is exact)
        lum, hit_share, dep = out.reshape(h, w, 3), hit.reshape(h, w).astype(float), \
            depth.reshape(h, w)
    else:
        lum = out.reshape(h, s, w, s, 3).mean(axis=(1, 3))
        hit_share = hit.reshape(h, s, w, s).mean(axis=(1, 3))
        dep = depth.reshape(h, s, w, s).min(axis=(1, 3))
    white = cam.white_cd_m2 if cam.white_cd_m2 is not None else auto_white(lum)
    if cam.white_cd_m2 is None:
        why.append(f"exposure: auto, white = {white:.4g} cd/m² (99th percentile of lit pixels)")
    else:
        why.append(f"exposure: white = {white:.4g} cd/m² ({cam.tone})")
    return RenderResult(camera=cam, luminance=lum, hit=hit_share, depth=dep, white_cd_m2=white,
                        tone=cam.tone, rays={k: v for k, v in counts.items()
                                             if k != "bounce_gathered"},
                        seconds=time.perf_counter() - t0, level=opt.level,
                        explanation=tuple(why))


@lru_cache(maxsize=8)
def _lamp_pack_of(lamps: tuple) -> LampPack:
    return pack_lamps(lamps)


def _lamp_pack(lamps) -> LampPack:
    """pack_lamps, kept for the last few rigs (lamps are frozen dataclasses: equal lamps pack
    to equal arrays, which nobody writes to), so re-renders of a rig skip it."""
    try:
        return _lamp_pack_of(tuple(lamps))
    except TypeError:  # an unhashable field
        return pack_lamps(lamps)


_POOLS: dict[int, ThreadPoolExecutor] = {}
_POOLS_LOCK = threading.Lock()


def _pool(threads: int) -> ThreadPoolExecutor:
    """The renderer's worker threads, made once per process and thread count (starting
    threads costs about a millisecond per render). Work items never wait on each other, so
    concurrent renders only queue."""
    with _POOLS_LOCK:
        if threads not in _POOLS:
            _POOLS[threads] = ThreadPoolExecutor(threads, thread_name_prefix="twin-render")
        return _POOLS[threads]


#: the smallest work item of the compiled path's tail [camera rays]
MIN_CHUNK = 2048


def _spans(n: int, chunk: int, threads: int) -> list[tuple[int, int]]:
    """Work items (a, b) over n camera rays: ``chunk`` rays each, or with ``threads`` > 0
    guided (each item at most 1/(2·threads) of what is left, down to MIN_CHUNK) so the
    threads finish together instead of one waiting for the other's last big item."""
    out, a = [], 0
    while a < n:
        k = chunk if threads <= 0 else max(min(chunk, (n - a) // (2 * threads)), MIN_CHUNK)
        out.append((a, min(n, a + k)))
        a = out[-1][1]
    return out


def _level_text(ctx: _Context, counts: dict) -> str:
    lvl = ctx.opt.level
    if lvl == "direct":
        return "direct: Warn model without occlusion (no shadow rays)"
    if lvl == "shadows":
        return f"shadows: one ray per lit pixel–lamp pair ({counts['shadow']} rays, gels per RGB)"
    return (f"{lvl}: disc lamps sampled with {ctx.opt.samples} rays per lit pixel–lamp pair, "
            f"point lamps one ray ({counts['shadow']} shadow rays)")


def _indirect(ctx: _Context, cam: Camera, layers: list[_Layer], depth: np.ndarray,
              progress, done: list, total: int) -> tuple[list[np.ndarray], str, int]:
    """Indirect illuminance [lx] (RGB) at every layer's points: first layers through the
    gather lattice and interpolation, deeper layers gathered point by point."""
    from twin.bounce import indirect

    opt = ctx.opt
    w, h = cam.width, cam.height
    n_pix = w * h
    lay_x = np.full((n_pix, 3), np.nan)
    lay_n = np.zeros((n_pix, 3))
    for lay in layers:
        f = lay.first
        lay_x[lay.ray[f]] = lay.x[f]
        lay_n[lay.ray[f]] = lay.n[f]
    k = opt.bounce_stride
    rows = np.arange(min(k // 2, h - 1), h, k)
    cols = np.arange(min(k // 2, w - 1), w, k)
    if rows[-1] != h - 1:
        rows = np.append(rows, h - 1)
    if cols[-1] != w - 1:
        cols = np.append(cols, w - 1)
    node = (rows[:, None] * w + cols[None, :]).ravel()
    node_ok = np.isfinite(depth[node])
    every = ctx.caster
    occ = ctx.occ if ctx.occ is not None else prepare(ctx.mesh, opt.caster)

    def gather(pts: np.ndarray, nrm: np.ndarray, seed: int) -> np.ndarray:
        if len(pts) == 0:
            return np.zeros((0, 3))
        res = indirect(pts, nrm, ctx.pack, ctx.mesh, every, occ, ctx.eps, opt.bounce_samples,
                       opt.bounces, 0.01, seed)
        return res.rgb

    node_e = np.zeros((len(node), 3))
    idx = np.flatnonzero(node_ok)
    node_e[idx] = gather(lay_x[node[idx]], lay_n[node[idx]], opt.seed + 101)
    done[0] += len(idx)
    if progress is not None:
        progress(min(done[0], total), total)
    # interpolate to every first-layer pixel from the 4 lattice nodes around it
    pix = np.flatnonzero(np.isfinite(depth))
    pr, pc = pix // w, pix % w
    ri = np.clip(np.searchsorted(rows, pr, side="right") - 1, 0, len(rows) - 1)
    ci = np.clip(np.searchsorted(cols, pc, side="right") - 1, 0, len(cols) - 1)
    acc = np.zeros((len(pix), 3))
    wsum = np.zeros(len(pix))
    for dr in (0, 1):
        for dc in (0, 1):
            r2 = np.minimum(ri + dr, len(rows) - 1)
            c2 = np.minimum(ci + dc, len(cols) - 1)
            span_r = np.maximum(rows[np.minimum(ri + 1, len(rows) - 1)] - rows[ri], 1)
            span_c = np.maximum(cols[np.minimum(ci + 1, len(cols) - 1)] - cols[ci], 1)
            fr = np.clip((pr - rows[ri]) / span_r, 0.0, 1.0)
            fc = np.clip((pc - cols[ci]) / span_c, 0.0, 1.0)
            wb = (fr if dr else 1.0 - fr) * (fc if dc else 1.0 - fc)
            j = r2 * len(cols) + c2
            nd = node[j]
            same = node_ok[j] & (np.einsum("ij,ij->i", lay_n[nd], lay_n[pix])
                                 >= SAME_NORMAL_COS)
            same &= np.abs(depth[nd] - depth[pix]) <= SAME_DEPTH_REL * depth[pix]
            wgt = np.where(same, wb + 1e-9, 0.0)
            acc += wgt[:, None] * node_e[j]
            wsum += wgt
    e_first = np.zeros((n_pix, 3))
    good = wsum > 0
    e_first[pix[good]] = acc[good] / wsum[good, None]
    lonely = pix[~good]
    e_first[lonely] = gather(lay_x[lonely], lay_n[lonely], opt.seed + 202)
    out = []
    n_deep = 0
    for i, lay in enumerate(layers):
        e = e_first[lay.ray].copy()
        deep = ~lay.first
        if deep.any():
            e[deep] = gather(lay.x[deep], lay.n[deep], opt.seed + 303 + i)
            n_deep += int(deep.sum())
        out.append(e)
    text = (f"bounce: indirect light gathered at {len(idx)} lattice pixels (every {k} px) and "
            f"{len(lonely) + n_deep} edge/transparent pixels, {opt.bounce_samples} paths each, "
            f"{opt.bounces if opt.bounces is not None else 'auto'} bounces; interpolated on "
            f"each surface")
    return out, text, len(idx) + len(lonely) + n_deep
