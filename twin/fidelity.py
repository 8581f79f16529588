"""Fidelity levels — direct | shadows | soft | bounce — and the chooser that models only what
a scene requires for a given relative tolerance, saying what it chose and why.

Notes
-----
Levels are cumulative:

1. ``direct``: the twin core's Warn model, no occlusion, ambient a constant
   (:func:`twin.prediction.predict`).
2. ``shadows``: hard shadows, one ray per lamp–target pair from the lamp's centre, through
   gels per RGB channel (:mod:`twin.shadows`).
3. ``soft``: lamps with ``radius_m`` > 0 are emitting discs sampled with ``samples`` points
   per pair (:mod:`twin.sampling`); radius-0 lamps keep one ray.
4. ``bounce``: plus diffuse interreflection from the set (:mod:`twin.bounce`), ``bounces``
   k, or until the tail is below the tolerance.

The illuminance of lamp l at target t is E_tl · LUMA·(rgb_l ⊙ V_tl) with E_tl the direct
model's value and V_tl the RGB visibility (1 direct, 0/1 or k_t products for hard shadows,
the disc's weighted visible fraction for soft); the ambient stays a constant at every level;
the indirect illuminance is added. ``lux_err`` [lx] is the standard error of the sampled
parts, √(Σ_l (E_tl · LUMA·(rgb_l ⊙ σ_tl))² + σ_ind²) (lamps sampled independently).

With a tolerance ε (relative), the chooser (:func:`predict_at_fidelity` with
``tolerance``) decides per lamp–target pair and per scene:

- no rays where no occluder can lie between lamp and target: the segment (from just off the
  target's surface) misses every part's bounding box, or every face's box for small parts,
  in 4 pieces each grown by the ray offset plus its share of the lamp's radius (the cone to
  a disc lamp widens from 0 at the target to r at the lamp);
- no disc sampling where a lamp's size is negligible at that distance: a probe of the disc's
  centre and 8 rim points agrees (all clear or all blocked) and r/d ≤ PROBE_MAX_RATIO; pairs
  in a penumbra are sampled, doubling the samples until the pair's standard error is within
  its share of ε/(4√2) of the target's lux;
- no bounce where the set is too dark to matter: a 16-path two-bounce pilot bounds the
  indirect light by (E₂ + 4σ₂)/(1 − ρ_max); below ε of the direct light it is skipped, else
  a first gather of 256 paths per target measures its own standard error and as many more
  paths follow as σ ≤ ε/(4√2) of the lux needs (pooled, at most 4096); the bounces k from
  ρ_max^(k+1) ≤ (ε/4)(1 − ρ_max) (:func:`twin.bounce.bounces_for`).

The budget: the truncated bounce tail ≤ ε/4 and the standard error σ ≤ ε/4 (sampled disc
pairs and paths together, ε/(4√2) each), so |error| ≤ ε holds at 3σ for every target, not
just on average (with σ ≤ ε/2 the benchmark showed the worst of 68 targets beyond ε).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from twin.direct import (
    LUMA,
    ambient_rgb,
    pack_lamps,
    target_arrays,
    unit_contributions,
)
from twin.geometry import Mesh, empty
from twin.prediction import Prediction, target_luminance
from twin.raycast import make_caster
from twin.sampling import soft_transmission
from twin.scene import Scene
from twin.shadows import (
    Occluders,
    lamp_visibility,
    pair_transmission,
    prepare,
    ray_offset,
    scene_size,
)
from twin.shadows import segment_hits_boxes as _hits_boxes

LEVELS = ("direct", "shadows", "soft", "bounce")
#: a unanimous disc probe skips sampling only for discs smaller than this at the target [1]
PROBE_MAX_RATIO = 0.1
#: parts of a lamp–target segment tested against the boxes (each grown by its share of r)
BOX_PIECES = 4
#: rim points of the disc probe
PROBE_RIM = 8
#: most samples the chooser gives a penumbra pair / a bounce receiver
MAX_SOFT_SAMPLES = 4096
MAX_BOUNCE_SAMPLES = 4096
#: shares of the tolerance ε: each sampled part (disc, bounce) has σ ≤ SIGMA_SHARE·ε, so
#: together σ ≤ ε/4; the bounce tail ≤ TAIL_SHARE·ε; so |error| ≤ ε at 3σ
SIGMA_SHARE = 0.25 / math.sqrt(2.0)
TAIL_SHARE = 0.25
#: paths per receiver of the chooser's first bounce gather (more follow if its errors ask)
FIRST_BOUNCE_SAMPLES = 256
#: paths of the bounce pilot per receiver
PILOT_SAMPLES = 16


@dataclass(frozen=True)
class SetGeometry:
    """The set for the higher fidelity levels: its ``mesh`` and the config's defaults
    (``fidelity`` level, ``samples``, ``bounces`` (None: until the tolerance),
    ``tolerance`` [1] or None)."""

    mesh: Mesh = field(default_factory=empty)
    fidelity: str = "direct"
    samples: int = 64
    bounces: int | None = 3
    tolerance: float | None = None


@dataclass(frozen=True, eq=False)
class FidelityPrediction(Prediction):
    """A :class:`twin.prediction.Prediction` plus what was modelled: ``explanation`` (lines
    for people) and ``choices`` (the same for programs: level, rays, samples, bounces)."""

    explanation: tuple[str, ...] = ()
    choices: dict = field(default_factory=dict)


def predict_at_fidelity(scene: Scene, geometry: SetGeometry | Mesh | None = None,
                        level: str = "direct", samples: int = 64, bounces: int | None = 3,
                        tolerance: float | None = None, *, seed: int = 0,
                        caster: str = "auto", method: str = "sobol",
                        bounce_samples: int | None = None) -> FidelityPrediction:
    """Illuminance [lx] at the targets of ``scene`` among the ``geometry`` at a fidelity level.

    ``level`` one of LEVELS (with ``tolerance``: the highest level the chooser may use);
    ``samples`` disc samples per lamp–target pair (soft); ``bounces`` k (None: until the
    remaining light is below 1 %; with ``tolerance`` the chooser picks k itself);
    ``tolerance`` ε [1] switches on the chooser; ``bounce_samples``
    paths per target (default 4 × samples); ``seed`` fixes every random choice; ``caster``
    "embree" | "numpy" | "auto"; ``method`` "sobol" | "stratified" | "random".
    """
    if level not in LEVELS:
        raise ValueError(f"unknown fidelity level '{level}' ({', '.join(LEVELS)})")
    if samples < 1:
        raise ValueError("samples must be >= 1")
    if tolerance is not None and not (0.0 < tolerance < 1.0):
        raise ValueError("tolerance must lie in (0, 1)")
    mesh = geometry.mesh if isinstance(geometry, SetGeometry) else (geometry or empty())
    rank = LEVELS.index(level)
    auto = tolerance is not None
    pack = pack_lamps(scene.lamps)
    pts, nrm = target_arrays(scene.targets)
    n_t, n_l = len(pts), pack.n
    e = unit_contributions(pts, nrm, pack) * pack.output  # (T, L) [lx]
    vis = np.ones((n_t, n_l, 3))
    vis_se = np.zeros((n_t, n_l, 3))
    why: list[str] = []
    choices: dict = {"level": level, "tolerance": tolerance}
    used = "direct"
    radius = np.sqrt(pack.r2)
    lit = e > 0
    eps = ray_offset(scene_size(mesh.vertices, pts, pack.pos))
    occ: Occluders | None = None
    if rank >= 1 and mesh.n_faces and lit.any():
        occ = prepare(mesh, caster)
        ti, li = np.nonzero(lit)
        n_pairs = len(ti)
        if auto:
            r = radius[li] if rank >= 2 else np.zeros(len(li))
            may = _may_block(pts[ti], nrm[ti], pack.pos[li], r, eps, occ.part_bounds)
            why.append(f"shadows: {int(may.sum())} of {n_pairs} lit lamp–target pairs can have "
                       f"an occluder between them (the segment meets a part's bounding box); "
                       f"{n_pairs - int(may.sum())} need no rays")
            ti, li = ti[may], li[may]
        else:
            why.append(f"shadows: one ray per lit lamp–target pair ({n_pairs} pairs)")
        choices["shadow_pairs"] = int(len(ti))
        if len(ti):
            used = "shadows"
        disc = radius[li] > 0 if rank >= 2 else np.zeros(len(ti), bool)
        hard = ~disc
        if hard.any():
            vis[ti[hard], li[hard]] = lamp_visibility(occ, pts, nrm, pack.pos,
                                                      pack.frame[:, 2, :], ti[hard], li[hard],
                                                      eps)
        if disc.any():
            st, sl = ti[disc], li[disc]
            m, s, n_used, n_max, text = _soft(occ, pts, nrm, pack, st, sl, radius, e, samples,
                                              eps, method, seed, tolerance)
            vis[st, sl], vis_se[st, sl] = m, s
            why.extend(text)
            choices["soft_pairs"] = n_used
            choices["soft_samples"] = n_max
            if n_used:
                used = "soft"
    elif rank >= 1:
        why.append("shadows: no set geometry (or nothing lit): nothing can cast a shadow")
    if rank < 1:
        why.append("direct: Warn model without occlusion; ambient a constant")

    amb = ambient_rgb(scene)
    tinted = pack.rgb[None] * vis  # (T, L, 3)
    rgb_dir = np.einsum("tl,tlc->tc", e, tinted)
    per_lamp = e * (tinted @ LUMA)
    err2 = np.sum((e * ((pack.rgb[None] * vis_se) @ LUMA)) ** 2, axis=1)
    ind_rgb = np.zeros((n_t, 3))
    if rank >= 3 and mesh.n_faces and n_t:
        occ = occ or prepare(mesh, caster)
        res, text = _bounce(mesh, occ, pts, nrm, pack, eps, rgb_dir, samples, bounces,
                            tolerance, bounce_samples, caster, seed)
        why.extend(text)
        if res is not None:
            ind_rgb = res.rgb
            err2 = err2 + res.lux_err ** 2
            used = "bounce"
            choices["bounces"] = res.bounces
            choices["bounce_samples"] = res.samples
    elif rank >= 3:
        why.append("bounce: no set geometry: no interreflection")
    rgb = rgb_dir + amb + ind_rgb
    lux = per_lamp.sum(axis=1) + scene.ambient_lux + ind_rgb @ LUMA
    lum = _luminance(scene, pack, e, vis, amb + ind_rgb)
    choices["used"] = used
    if auto:
        why.append(f"chosen: {used} (the cheapest model for a relative tolerance of "
                   f"{tolerance:g})")
    return FidelityPrediction(
        target_names=tuple(t.name for t in scene.targets),
        lamp_names=tuple(lp.name for lp in scene.lamps),
        lux=lux, rgb=rgb, per_lamp=per_lamp, ambient_lux=scene.ambient_lux, luminance=lum,
        lux_err=np.sqrt(err2), fidelity=used if auto else level,
        explanation=tuple(why), choices=choices)


def _may_block(p: np.ndarray, n: np.ndarray, b: np.ndarray, r: np.ndarray, eps: float,
               boxes: np.ndarray, pieces: int = BOX_PIECES) -> np.ndarray:
    """(P,) True where some box may cut the cone from receivers ``p`` (unit normals ``n``) to
    discs of radius ``r`` [m] centred at ``b``: the segment in ``pieces`` parts, part k grown
    by ε + r·(k+1)/pieces (a ray to any disc point lies within r·t of the axis at the
    fraction t of the way). Boxes behind the receiver's own surface (within 2ε) are skipped
    where the whole disc is in front of it (n·(b − p) > r): a target's floor is not between
    it and the lamp."""
    out = np.zeros(len(p), bool)
    front = np.einsum("ij,ij->i", n, b - p) > r + 2.0 * eps
    behind = (p, n, np.where(front, 2.0 * eps, -np.inf))
    v = b - p
    for k in range(pieces):
        t0, t1 = k / pieces, (k + 1) / pieces
        out |= _hits_boxes(p + t0 * v, p + t1 * v, boxes, eps + r * t1, behind)
    return out


def _soft(occ, pts, nrm, pack, ti, li, radius, e, samples, eps, method, seed, tol):
    """Disc visibility for pairs (ti, li); the chooser's probe and doubling when tol is set."""
    n_p = len(ti)
    mean = np.ones((n_p, 3))
    se = np.zeros((n_p, 3))
    frame = pack.frame[li]
    text = []
    todo = np.ones(n_p, bool)
    if tol is not None:
        ang = np.random.default_rng(seed + 7).uniform(0, 2 * np.pi, n_p)
        rim = []
        for k in range(PROBE_RIM):
            a = ang + 2 * np.pi * k / PROBE_RIM
            q = (pack.pos[li] + (radius[li] * np.cos(a))[:, None] * frame[:, 0]
                 + (radius[li] * np.sin(a))[:, None] * frame[:, 1])
            rim.append(pair_transmission(occ, pts[ti], nrm[ti], q, eps))
        centre = pair_transmission(occ, pts[ti], nrm[ti], pack.pos[li], eps)
        rim = np.stack(rim)
        same = np.all(np.abs(rim - centre[None]) <= 1e-12, axis=(0, 2))
        d = np.linalg.norm(pack.pos[li] - pts[ti], axis=1)
        small = radius[li] <= PROBE_MAX_RATIO * d
        skip = same & small
        mean[skip] = centre[skip]
        todo = ~skip
        text.append(f"soft: {int(skip.sum())} disc-lamp pairs see the whole disc or none of it "
                    f"(9-point probe unanimous, r/d ≤ {PROBE_MAX_RATIO:g}): one ray, no "
                    f"sampling; {int(todo.sum())} in a penumbra or close to a large disc")
    n = int(samples)
    lux_t = e.sum(axis=1)
    rounds = n_max = 0
    log: list[str] = []
    while todo.any():
        idx = np.flatnonzero(todo)
        m, s = soft_transmission(occ, pts[ti[idx]], nrm[ti[idx]], pack.pos[li[idx]],
                                 frame[idx], radius[li[idx]], n, eps, method, seed + rounds)
        mean[idx], se[idx] = m, s
        rounds += 1
        n_max = n  # the most samples any pair took
        if tol is None:
            text.append(f"soft: {len(idx)} disc-lamp pairs sampled with {n} samples each "
                        f"({method})")
            break
        # each sampled pair gets an equal share of SIGMA_SHARE·ε of its target's lux, the
        # lux estimated with the disc visibilities sampled so far
        lost = e[ti, li] * (1.0 - (pack.rgb[li] * mean) @ LUMA)
        lux_now = np.maximum(lux_t - np.bincount(ti, lost, minlength=len(pts)), 0.0)
        share = np.bincount(ti[idx], minlength=len(pts))[ti[idx]]
        err = e[ti[idx], li[idx]] * ((pack.rgb[li[idx]] * s) @ LUMA)
        ok = err <= SIGMA_SHARE * tol * lux_now[ti[idx]] / np.sqrt(share)
        log.append(f"{int(ok.sum())}/{len(idx)} at {n}")
        todo[idx[ok]] = False
        if n >= MAX_SOFT_SAMPLES:
            break
        n *= 2
    if tol is not None and log:
        cap = (f"; {int(todo.sum())} still above their share at the {MAX_SOFT_SAMPLES}-sample "
               f"cap (their lux_err says so)" if todo.any() else "")
        text.append(f"soft: penumbra pairs meeting their share of the tolerance, by samples: "
                    f"{', '.join(log)}{cap}")
    return mean, se, int(n_p if tol is None else (~skip).sum() if n_p else 0), n_max, text


def _bounce(mesh, occ, pts, nrm, pack, eps, rgb_dir, samples, bounces, tol, bounce_samples,
            caster, seed):
    from twin.bounce import indirect

    rho = mesh.face_reflectance @ LUMA
    rho_max = float(rho.max()) if len(rho) else 0.0
    every = make_caster(mesh, caster)
    text = []
    if rho_max <= 0:
        return None, ["bounce: every set surface is black (ρ = 0): no interreflection"]
    if tol is None:
        s = int(bounce_samples or 4 * samples)
        res = indirect(pts, nrm, pack, mesh, every, occ, eps, s, bounces,
                       0.01 if bounces is None else 0.0, seed)
        text.append(f"bounce: {res.bounces} bounces, {s} paths per target "
                    f"(set reflectance up to {rho_max:.2f})")
        return res, text
    direct = rgb_dir @ LUMA
    # two bounces: a receiver that sees only unlit surfaces (under a desk) gets its light at
    # the second bounce, which a one-bounce pilot would miss
    pilot = indirect(pts, nrm, pack, mesh, every, occ, eps, PILOT_SAMPLES, 2, 0.0, seed + 11)
    upper = (pilot.lux + 4 * pilot.lux_err) / max(1e-12, 1.0 - rho_max)
    need = upper > tol * direct
    lit = direct > 0
    ratio = _pct(float(np.max(upper[lit] / direct[lit]))) if lit.any() else "-"
    dark = int(np.sum(~lit & (upper > 0)))
    if not need.any():
        text.append(f"bounce: skipped — a {PILOT_SAMPLES}-path pilot bounds indirect light by "
                    f"{ratio} of direct (ρ_max = {rho_max:.2f}), below the tolerance")
        return None, text
    # two stages: a first gather, then as many more paths as its own errors ask for
    kw = dict(bounces=None, tolerance=TAIL_SHARE * tol)
    s1 = int(bounce_samples or FIRST_BOUNCE_SAMPLES)
    res = indirect(pts, nrm, pack, mesh, every, occ, eps, s1, seed=seed, **kw)
    goal = SIGMA_SHARE * tol * np.maximum(direct + res.lux, 1e-300)
    want = int(math.ceil(s1 * float(np.max((res.lux_err / goal) ** 2))))
    capped = ""
    if bounce_samples is None and want > s1:
        s2 = min(MAX_BOUNCE_SAMPLES, want) - s1
        if want > MAX_BOUNCE_SAMPLES:
            capped = (f"; capped at {MAX_BOUNCE_SAMPLES} paths ({want} asked): lux_err may "
                      f"exceed the tolerance's share")
        more = indirect(pts, nrm, pack, mesh, every, occ, eps, s2, seed=seed + 1, **kw)
        res = _pool(res, more)
    only = f"; {dark} targets get light only by bounce" if dark else ""
    text.append(f"bounce: needed — a {PILOT_SAMPLES}-path pilot bounds indirect light by up to "
                f"{ratio} of direct (ρ_max = {rho_max:.2f}){only}; {res.samples} paths per "
                f"target, {res.bounces} bounces (until the tail < {TAIL_SHARE * tol:g})"
                + capped)
    return res, text


def _pool(a, b):
    """Two independent bounce estimates pooled by their path counts."""
    from twin.bounce import BounceResult

    n = a.samples + b.samples
    wa, wb = a.samples / n, b.samples / n
    return BounceResult(wa * a.rgb + wb * b.rgb, np.hypot(wa * a.rgb_err, wb * b.rgb_err),
                        wa * a.lux + wb * b.lux, np.hypot(wa * a.lux_err, wb * b.lux_err),
                        max(a.bounces, b.bounces), n, b.last_share)


def _pct(x: float) -> str:
    if not np.isfinite(x):
        return "∞"
    return f"{100 * x:.0f}%" if x >= 0.1 else f"{100 * x:.2g}%"


def _luminance(scene: Scene, pack, e: np.ndarray, vis: np.ndarray, amb: np.ndarray,
               ) -> np.ndarray:
    """Reflected luminance [cd/m²] with each lamp's light tinted/shadowed per target."""
    out = np.full((len(scene.targets), 3), np.nan)
    for i, t in enumerate(scene.targets):
        if t.viewer is None:
            continue
        pk = replace(pack, rgb=pack.rgb * vis[i])
        one = replace(scene, targets=(t,))
        out[i] = target_luminance(one, pk, e[i:i + 1], amb[i])[0]
    return out
