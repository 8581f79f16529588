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
import weakref
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field, replace
from functools import lru_cache

import numpy as np

from twin import native
from twin.camera import Camera, pixel_rays
from twin.geometry import Mesh
from twin.illuminance import LampPack, ambient_rgb, pack_lamps, unit_contributions
from twin.raycast import make_caster
from twin.raycast.base import segment_rays
from twin.reflect import blinn_specular, phong_specular, refract
from twin.sampling import REPLICATES, soft_transmission
from twin.scene import Scene
from twin.shadows import occluder_boxes, prepare, ray_offset, scene_size, segments, transmission
from twin.tolerances import MAX_TRANSMISSIVE_HITS
from twin.tonemap import auto_white, to_8bit

LEVELS = ("direct", "shadows", "soft", "bounce")
#: camera rays per work item
CHUNK = 65536
#: camera rays per work item of the compiled path (its per-hit arrays stay near the cache)
NATIVE_CHUNK = 16384
#: the renderer's fused C passes (twin/_native/shade.c), or None: the numpy path
_C = native.load("shade")
_F32_EMPTY = np.zeros(0, np.float32)
_F64_EMPTY = np.zeros(0)
_I64_EMPTY = np.zeros(0, np.int64)
_I32_EMPTY = np.zeros(0, np.int32)
#: per-face flags of the compiled path (shade.c F_*) and per-hit flags (H_*)
F_SMOOTH, F_TWO, F_CLEAR, F_SHINY, H_FRONT, H_OK = 1, 2, 4, 8, 16, 32
#: Embree's "no limit" distance (float32)
FAR = np.float32(1e30)
#: transparent surfaces followed per camera ray
MAX_DEPTH = 8
#: a ray whose remaining weight is below this stops [1]
WEIGHT_CUTOFF = 1e-4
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


def corner_normals(mesh: Mesh, crease_deg: float = 30.0) -> np.ndarray:
    """(F, 3, 3) unit normals at each face's corners: the area-weighted mean of the normals
    of the faces sharing the corner's vertex that lie within ``crease_deg`` [°] of the face."""
    fn = mesh.face_normals
    nf = mesh.n_faces
    if nf == 0:
        return np.zeros((0, 3, 3))
    area = mesh.face_areas
    vert = mesh.faces.ravel()
    order = np.argsort(vert, kind="stable")
    sv = vert[order]
    starts = np.searchsorted(sv, sv, side="left")  # group start of each sorted corner
    deg = np.searchsorted(sv, sv, side="right") - starts
    total = int(deg.sum())
    left = np.repeat(order, deg)  # corner index (into 3F)
    first = np.repeat(np.cumsum(deg) - deg, deg)
    right = order[np.repeat(starts, deg) + (np.arange(total) - first)]
    fl, fr = left // 3, right // 3
    agree = np.einsum("ij,ij->i", fn[fl], fn[fr]) >= math.cos(math.radians(crease_deg))
    w = np.where(agree, area[fr], 0.0)
    acc = np.zeros((3 * nf, 3))
    for k in range(3):
        acc[:, k] = np.bincount(left, weights=w * fn[fr, k], minlength=3 * nf)
    acc = acc.reshape(nf, 3, 3)
    n = np.linalg.norm(acc, axis=2, keepdims=True)
    return np.where(n > 0, acc / np.where(n > 0, n, 1.0), fn[:, None, :])


def _smooth_normals(mesh: Mesh, crease_deg: float) -> tuple[np.ndarray, np.ndarray]:
    """Corner normals (:func:`corner_normals`) and which faces need them: those whose corner
    normals differ from the face normal (by 1e-12); flat shading is exact on the others."""
    corners = corner_normals(mesh, crease_deg)
    smooth = (np.einsum("fkj,fj->fk", corners, np.asarray(mesh.face_normals))
              .min(axis=1, initial=1.0) < 1.0 - 1e-12) if mesh.n_faces else np.zeros(0, bool)
    return corners, smooth


#: sets whose casters and normal tables are kept (most recently used)
SETS_KEPT = 4
_SETS: dict[int, tuple[weakref.ref, dict]] = {}
_SETS_LOCK = threading.Lock()


def _for_set(mesh: Mesh, key: tuple, build: Callable):
    """``build()`` for ``mesh``, made once per set and kept for the next renders of it: the
    Embree scenes and the corner normals depend on the set only (a mesh's arrays are
    read-only), so previews after a settings change re-use them. At most SETS_KEPT sets."""
    with _SETS_LOCK:
        entry = _SETS.pop(id(mesh), None)
        if entry is None or entry[0]() is not mesh:
            entry = (weakref.ref(mesh), {})
        _SETS[id(mesh)] = entry  # most recent last
        while len(_SETS) > SETS_KEPT:
            del _SETS[next(iter(_SETS))]
        tables = entry[1]
        if key not in tables:
            tables[key] = build()
        return tables[key]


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


def _gel_boxes(ctx: _Context) -> np.ndarray:
    """(B, 2, 3) boxes [m] around the transmissive faces, padded by the ray offset (far more
    than float32 rounding): a shadow ray that meets none of them is blocked by opaque faces
    only. Empty without shadows or gels."""
    occ = ctx.occ
    if occ is None or occ.clear is None:
        return np.zeros((0, 2, 3))
    b = _for_set(ctx.mesh, ("gel boxes", ctx.opt.caster),
                 lambda: occluder_boxes(occ.clear.mesh)).copy()
    b[:, 0] -= ctx.eps
    b[:, 1] += ctx.eps
    return np.ascontiguousarray(b, np.float64)


def _native_tables(ctx: _Context) -> _Native | None:
    """The compiled path's tables, or None when it does not apply (no C module, no Embree,
    no faces): then the numpy path renders."""
    if _C is None:
        return None
    run = _embree_run(ctx.caster)
    if run is None or ctx.mesh.n_faces == 0:
        return None
    occ = ctx.occ
    shadows = occ is not None and not occ.empty
    soft = LEVELS.index(ctx.opt.level) >= 2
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


@dataclass
class _Layer:
    """Surfaces met by a chunk's rays: ray index, hit point, viewer-side normal, the
    weight ⊙ ρ that multiplies light arriving there, depth (first layer only)."""

    ray: np.ndarray
    x: np.ndarray
    n: np.ndarray
    w_rho: np.ndarray
    depth: np.ndarray
    first: np.ndarray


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


def _pool(threads: int) -> ThreadPoolExecutor:
    """The renderer's worker threads, made once per process and thread count (starting
    threads costs about a millisecond per render). Work items never wait on each other, so
    concurrent renders only queue."""
    with _SETS_LOCK:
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


def _trace(ctx: _Context, o: np.ndarray, d: np.ndarray, rows: int | np.ndarray,
           weight: np.ndarray | None, depths: range, out: np.ndarray, depth: np.ndarray,
           ) -> tuple[dict, list[_Layer], tuple | None]:
    """Follow rays (origins ``o``, directions ``d`` (n, 3)) through the layers ``depths``
    (0: the camera's), shading every surface met into ``out`` at the rays' pixel ``rows``
    (n,) — or ``rows + ray index`` for a chunk of camera rays — with RGB ``weight`` (n, 3)
    (None: 1). Returns ray counts, the layers kept for the bounce pass, and the rays that go
    on through glass and gels (rows, o, d, weight), or None. The camera layer works on the
    chunk's arrays as they are; only rays that pass a transmissive surface are copied."""
    counts = {"camera": 0, "transmitted": 0, "shadow": 0}
    layers = []
    for k in depths:
        if len(o) == 0:
            return counts, layers, None
        h = ctx.caster.intersect(o, d)
        counts["camera" if k == 0 else "transmitted"] += len(o)
        hit = np.flatnonzero(h.hit)
        if len(hit) == 0:
            return counts, layers, None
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
            _scatter_add(out, r, lum if wa is None else wa * lum)
        if ctx.opt.level == "bounce":  # kept for the indirect pass only
            layers.append(_Layer(r, x, nv, rho if wa is None else wa * rho, t,
                                 np.full(len(r), k == 0)))
        # continue through transmissive surfaces
        go = np.flatnonzero(ctx.clear_face[face])
        if len(go) == 0:
            return counts, layers, None
        rows, o, d, weight = _continued(ctx, go, r, face, x, da, ngv, front, wa)
    if len(o) == 0:
        return counts, layers, None
    return counts, layers, (rows, o, d, weight)


def _continued(ctx: _Context, go: np.ndarray, r: np.ndarray, face: np.ndarray, x: np.ndarray,
               da: np.ndarray, ngv: np.ndarray, front: np.ndarray, wa: np.ndarray | None,
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The rays that go on from the hits ``go`` on transmissive faces: pixel rows, origins
    offset through the surface, directions (bent by Snell where η ≠ 1, mirrored on total
    internal reflection) and RGB weights; rays whose weight fell below WEIGHT_CUTOFF stop."""
    r, face, x, da, ngv, front = r[go], face[go], x[go], da[go], ngv[go], front[go]
    nd = da.copy()
    bend = ctx.eta[face] != 1.0
    if bend.any():
        eta = ctx.eta[face[bend]]
        eta_i = np.where(front[bend], 1.0, eta)
        eta_t = np.where(front[bend], eta, 1.0)
        nd[bend], _ = refract(-da[bend], ngv[bend], eta_i, eta_t)
    side = np.where(np.einsum("ij,ij->i", ngv, nd) >= 0, 1.0, -1.0)
    wn = ctx.kt[face] if wa is None else wa[go] * ctx.kt[face]
    live = wn.max(axis=1) > WEIGHT_CUTOFF
    o = (x + (ctx.eps * side)[:, None] * ngv)[live]
    return r[live], o, nd[live], wn[live]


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


def _trace_native(ctx: _Context, rays: tuple, rows: int | np.ndarray,
                  weight: np.ndarray | None, depths: range, out: np.ndarray, depth: np.ndarray,
                  ) -> tuple[dict, list[_Layer], tuple | None]:
    """:func:`_trace` on the compiled passes (twin/_native/shade.c): ``rays`` as
    :class:`_CameraRays` or :func:`_rays32` give them; the same results, layers and
    continued rays."""
    nat = ctx.native
    counts = {"camera": 0, "transmitted": 0, "shadow": 0}
    layers = []
    for k in depths:
        o64, ostride, d64, o32, d32 = rays
        n = len(d64)
        if n == 0:
            return counts, layers, None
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
            return counts, layers, None
        idx, face, fl, t = idx[:m], face[:m], fl[:m], t[:m]
        x, nv, ngv, da = x[:m], nv[:m], ngv[:m], da[:m]
        r = idx + rows if isinstance(rows, int) else np.take(rows, idx)
        wa = None if weight is None else np.ascontiguousarray(np.take(weight, idx, axis=0))
        counts["shadow"] += _shade_native(ctx, x, nv, ngv, da, face, fl, r, wa, out)
        if ctx.opt.level == "bounce":  # kept for the indirect pass only
            rho = np.take(ctx.rho, face, axis=0)
            rho[(fl & H_OK) == 0] = 0.0
            layers.append(_Layer(r, x, nv, rho if wa is None else wa * rho, t,
                                 np.full(len(r), k == 0)))
        go = np.flatnonzero(fl & F_CLEAR)
        if len(go) == 0:
            return counts, layers, None
        front = (fl & H_FRONT) != 0
        rows, o, d, weight = _continued(ctx, go, r, face.astype(np.int64), x, da, ngv, front,
                                        wa)
        if len(o) == 0:
            return counts, layers, None
        rays = _rays32(nat, o, d)
    return counts, layers, (rows, rays[0], rays[2], weight)


def _c(a: np.ndarray, dtype: type = np.float32) -> np.ndarray:
    return np.ascontiguousarray(a, dtype)


def _shade_native(ctx: _Context, x: np.ndarray, nv: np.ndarray, ngv: np.ndarray,
                  da: np.ndarray, face: np.ndarray, fl: np.ndarray, rows: np.ndarray,
                  wa: np.ndarray | None, out: np.ndarray) -> int:
    """:func:`_shade` on the compiled passes, adding the weighted luminance into ``out`` at
    ``rows``; returns the number of shadow rays cast. One pass makes every lit pair's
    E = E⊥ max(N·L, 0), specular term and float32 shadow ray; Embree answers the hard pairs
    in one OCCLUDED query; blocked pairs whose segment meets a gel's box step through the set
    (:func:`_through_gels`); disc lamps at the soft level are sampled by
    :func:`twin.sampling.soft_transmission`; one pass accumulates the luminance."""
    nat, pk = ctx.native, ctx.pack
    m, nl = len(x), pk.n
    rows = np.ascontiguousarray(rows, np.int64)
    wbuf = _F64_EMPTY if wa is None else wa
    if nl == 0:
        _C.accumulate(m, rows, face, fl, wbuf, nat.rho, ctx.amb, np.zeros((0, 3)), 0,
                      _I32_EMPTY, _I32_EMPTY, _F64_EMPTY, _F64_EMPTY, 0, _I32_EMPTY,
                      _F32_EMPTY, _F64_EMPTY, _I64_EMPTY, _F64_EMPTY, out)
        return 0
    cap = m * nl
    ph = np.empty((cap,), np.int32)
    pl = np.empty((cap,), np.int32)
    pe = np.empty((cap,), np.float64)
    pg = np.empty((cap,), np.float64)
    nh_l = nat.n_hard
    if nh_l:
        o32 = np.empty((cap, 3), np.float32)
        d32 = np.empty((cap, 3), np.float32)
        t32 = np.empty((cap,), np.float32)
    else:
        o32 = d32 = t32 = _F32_EMPTY
    lend = np.empty(nl, np.int64)
    n_pairs = _C.pairs(m, x, nv, ngv, da, face, fl, nat.packed, nat.order, nh_l, pk.output,
                       nat.ks, nat.ns, int(ctx.opt.specular == "phong"), ctx.eps, nat.center,
                       ph, pl, pe, pg, o32, d32, t32, lend)
    grey = _F64_EMPTY  # visibility of the pairs after the hard ones (none: 1)
    tints: list[tuple[np.ndarray, np.ndarray]] = []
    nh = int(lend[nh_l - 1]) if nh_l and n_pairs else 0
    res = _I32_EMPTY
    if nh:  # one OCCLUDED query for every hard pair; 0: blocked
        res = _c(nat.run(o32[:nh], d32[:nh], dists=t32[:nh], query="OCCLUDED"), np.int32)
        if len(nat.gel_boxes):  # blocked rays that may be blocked by a gel only
            b = np.empty(nh, np.int64)
            k = _C.gel_blocked(nh, res, t32, ph, pl, x, ngv, nat.lamp_pos, ctx.eps,
                               nat.gel_boxes, b)
            if k:
                tints += _through_gels(ctx, o32, d32, t32, b[:k])
    n_rays = nh
    if n_pairs > nh and nat.shadows:
        grey = np.ones(n_pairs)
        for oi in range(nh_l, nl):  # disc lamps at the soft level
            a = int(lend[oi - 1]) if oi else 0
            b = int(lend[oi])
            if b == a:
                continue
            li = int(nat.order[oi])
            j = ph[a:b]
            q = np.broadcast_to(pk.pos[li], (b - a, 3))
            vis, _ = soft_transmission(ctx.occ, np.take(x, j, axis=0), np.take(ngv, j, axis=0),
                                       q, np.broadcast_to(pk.frame[li], (b - a, 3, 3)),
                                       np.full(b - a, ctx.radius[li]), ctx.opt.samples,
                                       ctx.eps, "sobol", ctx.opt.seed + li)
            reps = max(2, min(REPLICATES, ctx.opt.samples))  # as soft_transmission splits
            n_rays += (b - a) * reps * max(1, ctx.opt.samples // reps)
            g, tint = _split_grey(vis, np.arange(a, b))
            grey[a:b] = g
            if tint is not None:
                tints.append(tint)
    if tints:
        tp = np.concatenate([t[0] for t in tints]).astype(np.int64)
        tv = np.ascontiguousarray(np.concatenate([t[1] for t in tints]), np.float64)
    else:
        tp, tv = _I64_EMPTY, _F64_EMPTY
    _C.accumulate(m, rows, face, fl, wbuf, nat.rho, ctx.amb, pk.rgb, n_pairs, ph, pl, pe, pg,
                  nh, res, t32, grey, tp, tv, out)
    return n_rays


def _through_gels(ctx: _Context, o32: np.ndarray, d32: np.ndarray, t32: np.ndarray,
                  b: np.ndarray) -> list[tuple]:
    """Pairs ``b`` that the query against every face found blocked and whose segment meets a
    gel's box (``shade.gel_blocked``): their float32 rays step from hit to hit through the
    whole set (the first opaque face met blocks; each transmissive face multiplies by its
    k_t, and the ray goes on ε past it, as :func:`twin.shadows.transmission` does, in float64
    from the float32 rays; more than MAX_TRANSMISSIVE_HITS crossings count as blocked).
    Returns [(pair indices, RGB visibility (k, 3))] for the accumulation; blocked rays that
    meet no gel box stay 0."""
    run = ctx.native.run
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


def _scatter_add(a: np.ndarray, rows: np.ndarray, v: np.ndarray) -> None:
    """a[rows] += v for unique ``rows`` of (N, 3) arrays, column by column: numpy holds the
    GIL through 2-D fancy assignment but not through 1-D, and the tiles run on threads."""
    for k in range(a.shape[1]):
        col = a[:, k]
        col[rows] += v[:, k]


def _scatter_set(a: np.ndarray, rows: np.ndarray, v: np.ndarray) -> None:
    """a[rows] = v, column by column (see :func:`_scatter_add`)."""
    for k in range(a.shape[1]):
        a[:, k][rows] = v[:, k]


def _normalised(v: np.ndarray) -> np.ndarray:
    """Rows of ``v`` (N, 3) scaled to unit length (rows of length 0 stay 0). Plain form: the
    inputs here are interpolated unit normals, of length near 1, so no overflow guard."""
    n2 = np.einsum("ij,ij->i", v, v)
    return v * (1.0 / np.sqrt(np.where(n2 > 0, n2, 1.0)))[:, None]


def _normals(ctx: _Context, face: np.ndarray, bary: np.ndarray, d: np.ndarray,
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
        _scatter_set(ns, j, nj)
    return ns, ngv, front


def _shade(ctx: _Context, x: np.ndarray, nv: np.ndarray, ngv: np.ndarray, view: np.ndarray,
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
    ks = ctx.ks[face]
    shiny = bool(np.any(ks > 0))
    shadows = ctx.occ is not None and not ctx.occ.empty
    soft = LEVELS.index(ctx.opt.level) >= 2
    spec = blinn_specular if ctx.opt.specular == "blinn" else phong_specular
    x_t = np.ascontiguousarray(x.T)
    n_t = np.ascontiguousarray(nv.T)
    g_t = np.ascontiguousarray(ngv.T) if shadows else None
    diffuse = np.zeros((pk.n, len(x)))  # w_l [lx]
    glossy = np.zeros((pk.n, len(x))) if shiny else None  # k_s s_l T_l E⊥_l [lx]
    tinted = np.zeros((len(x), 3))  # pairs seen through a gel, RGB [lx]
    n_rays = 0
    for li in range(pk.n):
        idx = np.flatnonzero(e_t[li] > 0)
        if len(idx) == 0:
            continue
        v = pk.pos[li][:, None] - np.take(x_t, idx, axis=1)  # (3, n) toward the lamp [m]
        cos = np.einsum("ij,ij->j", np.take(n_t, idx, axis=1), v)
        d2 = np.einsum("ij,ij->j", v, v)
        front = np.flatnonzero(cos > 0)  # at the lamp itself v = 0: unlit
        if len(front) == 0:
            continue
        if len(front) < len(idx):
            idx, cos, d2 = idx[front], cos[front], d2[front]
        cos = np.minimum(cos / np.sqrt(d2), 1.0)
        ep = np.take(e_t[li], idx)
        grey, tint = None, None  # visibility [1]: (n,) where equal in R, G, B; the rest RGB
        if shadows:
            if soft and ctx.radius[li] > 0:
                n = ctx.opt.samples
                q = np.broadcast_to(pk.pos[li], (len(idx), 3))
                vis, _ = soft_transmission(ctx.occ, x[idx], ngv[idx], q,
                                           np.broadcast_to(pk.frame[li], (len(idx), 3, 3)),
                                           np.full(len(idx), ctx.radius[li]), n, ctx.eps,
                                           "sobol", ctx.opt.seed + li)
                reps = max(2, min(REPLICATES, n))  # as soft_transmission splits them
                n_rays += len(idx) * reps * max(1, n // reps)
                grey, tint = _split_grey(vis, np.arange(len(idx)))
            else:
                n_rays += len(idx)
                grey, tint = _hard_visibility(ctx, x_t, g_t, idx, pk.pos[li])
        e = ep * cos  # E [lx] unoccluded
        w = e if grey is None else e * grey
        gl = None
        if shiny:
            sh = np.flatnonzero(np.take(ks, idx) > 0)
            if len(sh):
                j = idx[sh]
                lv = pk.pos[li] - np.take(x, j, axis=0)
                light = lv / np.sqrt(np.einsum("ij,ij->i", lv, lv))[:, None]
                lobe = spec(np.take(nv, j, axis=0), light, np.take(view, j, axis=0),
                            ctx.ns[face[j]])
                gl = (sh, ks[j] * lobe * ep[sh])
        if tint is not None:  # through a gel: RGB visibility (grey is 0 there)
            c, vis = tint
            f = rho[idx[c]] * e[c, None]
            if gl is not None:
                gs = np.zeros(len(idx))
                gs[gl[0]] = gl[1]
                f += gs[c, None]
            tinted[idx[c]] += f * vis * pk.rgb[li]
        if gl is not None and grey is not None:
            gl = (gl[0], gl[1] * grey[gl[0]])
        diffuse[li, idx] = w
        if gl is not None:
            glossy[li, idx[gl[0]]] = gl[1]
    lum = rho * (ctx.amb + diffuse.T @ pk.rgb)
    if glossy is not None:
        lum += glossy.T @ pk.rgb
    lum += tinted
    return lum / math.pi, n_rays


def _hard_visibility(ctx: _Context, x_t: np.ndarray, g_t: np.ndarray, idx: np.ndarray,
                     q: np.ndarray) -> tuple[np.ndarray, tuple | None]:
    """Hard-shadow visibility [1] of the lamp point ``q`` [m] from the points ``idx`` of
    ``x_t`` (3, P) with viewer-side geometric normals ``g_t`` (3, P), as
    :func:`_split_grey` gives it: (n,) where R, G and B agree (0 blocked, 1 clear), and the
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
        return _split_grey(_hard_transmission(ctx, p, g, ends), np.arange(len(idx)))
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
    g_b, tint = _split_grey(transmission(occ, o, dd, tfb, ctx.eps), b)
    grey[b] = g_b
    return grey, tint


def _split_grey(vis: np.ndarray, rows: np.ndarray) -> tuple[np.ndarray, tuple | None]:
    """RGB visibilities ``vis`` (m, 3) [1] of pairs ``rows`` as (m,) where the channels
    agree (0 elsewhere) and (rows, vis) of the others (None: all agree)."""
    same = (vis[:, 0] == vis[:, 1]) & (vis[:, 1] == vis[:, 2])
    if same.all():
        return vis[:, 0].copy(), None
    c = np.flatnonzero(~same)
    return np.where(same, vis[:, 0], 0.0), (rows[c], vis[c])


def _hard_transmission(ctx: _Context, x: np.ndarray, n: np.ndarray, q: np.ndarray,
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
