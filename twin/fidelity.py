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
4. ``bounce``: plus diffuse interreflection from the set (:mod:`twin.bounce`): ``bounces``
   k as asked, or by default unbiased (every path followed until Russian roulette ends it).

The illuminance of lamp l at target t is E_tl · LUMA·(rgb_l ⊙ V_tl) with E_tl the direct
model's value and V_tl the RGB visibility (1 direct, 0/1 or k_t products for hard shadows,
the disc's weighted visible fraction for soft); the ambient stays a constant at every level;
the indirect illuminance is added. ``lux_err`` [lx] = ``lux_err_stat`` +
``lux_err_truncation``: the standard error of the sampled parts,
√(Σ_l (E_tl · LUMA·(rgb_l ⊙ σ_tl))² + σ_ind²) (lamps sampled independently; σ_tl at its
95 % upper bound, or where every disc sample agreed a bound on the part no sample saw:
:func:`twin.sampling.soft_error`), plus a bound
on the bounce light not gathered, LUMA · R with R per RGB channel (:func:`twin.bounce.
tail_bound`: T_k q_c/(1 − q_c) after the last bounce k, q_c = max (ρ_c + k_t,c) over the
set); the truncation part is 0 where Russian roulette ended every path, and with
``bounces=k`` it is what the k bounces leave out (the value is the k-bounce sum), bounded
from one more bounce traced for it, T_k+1/(1 − q_c).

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
  indirect light per RGB channel by (E₂,c + 4σ₂,c)/(1 − q_c), combined into lux; below ε of
  every target's direct light it is skipped (a heuristic: light that arrives only after
  three or more bounces from unlit corners can fool it), else a first unbiased gather of 256
  paths per target measures its own standard error and as many more paths follow as
  σ ≤ ε/(4√2) of the lux needs (pooled, at most 4096 per target, or more while all targets
  together take at most 2^17 paths); Russian roulette starts once what is left is below
  ε/4 (or 1 %) of the light, so its noise stays a small part of σ.

The budget: the bounce light not gathered (only paths cut at ``twin.bounce.MAX_BOUNCES``)
≤ ε/4, said in the explanation when it is more, and the standard error σ ≤ ε/4 (sampled
disc pairs and paths together, ε/(4√2) each), so |error| ≤ ε holds at 3σ for every target,
not just on average (with σ ≤ ε/2 the benchmark showed the worst of 68 targets beyond ε).
Where a cap (4096 samples or paths) stops short, ``lux_err`` shows the real error.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from twin.bounce import (
    MAX_BOUNCES,
    MIN_BOUNCES,
    ROULETTE_SHARE,
    BounceResult,
    decay_bound,
    indirect,
)
from twin.direct import (
    LUMA,
    LampPack,
    ambient_rgb,
    luminance,
    pack_lamps,
    target_arrays,
    unit_contributions,
)
from twin.geometry import Mesh, empty
from twin.prediction import Prediction, target_luminance
from twin.raycast import make_caster
from twin.sampling import soft_transmission
from twin.scene import Scene
from twin.setcache import for_set
from twin.shadows import (
    Occluders,
    cone_may_block,
    lamp_visibility,
    pair_transmission,
    prepare,
    ray_offset,
    scene_size,
)
from twin.streams import POINT, uniform
from twin.wording import count

LEVELS = ("direct", "shadows", "soft", "bounce")
#: a unanimous disc probe skips sampling only for discs smaller than this at the target [1]
PROBE_MAX_RATIO = 0.1
#: parts of a lamp–target segment tested against the boxes (each grown by its share of r)
BOX_PIECES = 4
#: rim points of the disc probe
PROBE_RIM = 8
#: most samples the chooser gives a penumbra pair / a bounce receiver (a receiver may get
#: more while all of them together take at most MAX_BOUNCE_PATHS)
MAX_SOFT_SAMPLES = 4096
MAX_BOUNCE_SAMPLES = 4096
MAX_BOUNCE_PATHS = 1 << 17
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
    (``fidelity`` level, ``samples``, ``bounces`` (None: unbiased, see
    :mod:`twin.bounce`), ``tolerance`` [1] or None)."""

    mesh: Mesh = field(default_factory=empty)
    fidelity: str = "direct"
    samples: int = 64
    bounces: int | None = None
    tolerance: float | None = None


@dataclass(frozen=True, eq=False)
class FidelityPrediction(Prediction):
    """A :class:`twin.prediction.Prediction` plus what was modelled: ``explanation`` (lines
    for people), ``choices`` (the same for programs: level, rays, samples, bounces), and
    ``lux_err`` in its two parts (T,) [lx]: ``lux_err_stat`` the standard error of the
    sampled parts and ``lux_err_truncation`` a bound on the bounce light not gathered
    (``lux_err`` is their sum; None: not computed)."""

    explanation: tuple[str, ...] = ()
    choices: dict = field(default_factory=dict)
    lux_err_stat: np.ndarray | None = None
    lux_err_truncation: np.ndarray | None = None


def predict_at_fidelity(scene: Scene, geometry: SetGeometry | Mesh | None = None,
                        level: str = "direct", samples: int = 64, bounces: int | None = None,
                        tolerance: float | None = None, *, seed: int = 0,
                        caster: str = "auto", method: str = "sobol",
                        bounce_samples: int | None = None, keys: np.ndarray | None = None,
                        population: int | None = None) -> FidelityPrediction:
    """Illuminance [lx] at the targets of ``scene`` among the ``geometry`` at a fidelity level.

    ``level`` one of LEVELS (with ``tolerance``: the highest level the chooser may use);
    ``samples`` disc samples per lamp–target pair (soft); ``bounces`` k (None: unbiased,
    Russian roulette, see :mod:`twin.bounce`); ``tolerance`` ε [1] switches on the chooser;
    ``bounce_samples`` paths per target (default 4 × samples); ``seed`` fixes every random
    choice; ``caster`` "embree" | "numpy" | "auto"; ``method`` "sobol" | "stratified" |
    "random". ``lux_err`` = ``lux_err_stat`` + ``lux_err_truncation`` (see the module notes).

    ``keys`` (T,) integers: each target's random stream, and ``population`` the targets of
    the whole job (default T): with keys, a target's numbers depend only on ``seed``, its
    key and ``population``, never on the other targets of the call, so a map split into
    any batches gives the same numbers (:mod:`twin.streams`). Without, the bounce stage
    keys the targets 0 … T − 1 and the soft stage rotates its discs from one stream.
    """
    _check_arguments(level, samples, tolerance)
    st = _setup(scene, geometry, level, samples, tolerance, seed, caster, method)
    st = replace(st, keys=None if keys is None else np.asarray(keys, np.int64),
                 population=len(st.pts) if population is None else int(population))
    why: list[str] = []
    choices: dict = {"level": level, "tolerance": tolerance}
    vis, vis_se, occ, used = _visibility(st, why, choices)
    rgb_dir = np.einsum("tl,tlc->tc", st.e, st.pack.rgb[None] * vis)
    res = None
    if st.rank >= 3 and st.mesh.n_faces and len(st.pts):
        occ = occ or prepare(st.mesh, caster)
        res, text = _bounce(st, occ, rgb_dir, bounces, bounce_samples)
        why.extend(text)
        if res is not None:
            used = "bounce"
            choices.update(bounces=res.bounces, bounce_samples=res.samples,
                           roulette=res.roulette)
    elif st.rank >= 3:
        why.append("bounce: no set geometry: no interreflection")
    if st.rank < 1:
        from twin.photometry.models import models_text

        why.append(f"direct: no occlusion; lamp models: {models_text(scene.lamps)}; "
                   f"ambient a constant")
    choices["used"] = used
    if tolerance is not None:
        why.append(f"chosen: {used} (the cheapest model for a relative tolerance of "
                   f"{tolerance:g})")
    return _assemble(scene, st, vis, vis_se, rgb_dir, res, used, why, choices)


@dataclass(frozen=True, eq=False)
class _Setup:
    """What every stage reads: the set ``mesh``, the lamp ``pack``, the targets ``pts``,
    ``nrm``, the direct model's (T, L) ``e`` [lx], the ray offset ``eps`` [m], the level's
    ``rank`` in LEVELS and the caller's sampling choices."""

    mesh: Mesh
    pack: LampPack
    pts: np.ndarray
    nrm: np.ndarray
    e: np.ndarray
    eps: float
    rank: int
    tolerance: float | None
    samples: int
    seed: int
    caster: str
    method: str
    keys: np.ndarray | None = None  # None: 0 … T − 1 (the soft stage: one stream per call)
    population: int = 0


def _check_arguments(level: str, samples: int, tolerance: float | None) -> None:
    if level not in LEVELS:
        raise ValueError(f"unknown fidelity level '{level}' ({', '.join(LEVELS)})")
    if samples < 1:
        raise ValueError("samples must be >= 1")
    if tolerance is not None and not (0.0 < tolerance < 1.0):
        raise ValueError("tolerance must lie in (0, 1)")


def _setup(scene, geometry, level, samples, tolerance, seed, caster, method) -> _Setup:
    mesh = geometry.mesh if isinstance(geometry, SetGeometry) else (geometry or empty())
    pack = pack_lamps(scene.lamps)
    pts, nrm = target_arrays(scene.targets)
    e = unit_contributions(pts, nrm, pack) * pack.output  # (T, L) [lx]
    eps = ray_offset(scene_size(mesh.vertices, pts, pack.pos))
    return _Setup(mesh, pack, pts, nrm, e, eps, LEVELS.index(level), tolerance, int(samples),
                  seed, caster, method)


def _visibility(st: _Setup, why: list[str], choices: dict):
    """The shadows and soft stages: RGB visibility (T, L, 3) of each lamp from each target,
    its standard error, the occluders (None: not needed) and the level used so far."""
    n_t, n_l = st.e.shape
    vis = np.ones((n_t, n_l, 3))
    vis_se = np.zeros((n_t, n_l, 3))
    lit = st.e > 0
    if st.rank < 1:
        return vis, vis_se, None, "direct"
    if not (st.mesh.n_faces and lit.any()):
        why.append("shadows: no set geometry (or nothing lit): nothing can cast a shadow")
        return vis, vis_se, None, "direct"
    occ = prepare(st.mesh, st.caster)
    ti, li = _shadow_pairs(st, occ, lit, why)
    choices["shadow_pairs"] = int(len(ti))
    used = "shadows" if len(ti) else "direct"
    pack, radius = st.pack, np.sqrt(st.pack.r2)
    disc = radius[li] > 0 if st.rank >= 2 else np.zeros(len(ti), bool)
    hard = ~disc
    if hard.any():
        vis[ti[hard], li[hard]] = lamp_visibility(occ, st.pts, st.nrm, pack.pos,
                                                  pack.frame[:, 2, :], ti[hard], li[hard],
                                                  st.eps)
    if disc.any():
        sti, sli = ti[disc], li[disc]
        m, s, n_used, n_max, text = _soft(occ, st.pts, st.nrm, pack, sti, sli, radius, st.e,
                                          st.samples, st.eps, st.method, st.seed,
                                          st.tolerance,
                                          None if st.keys is None else st.keys[sti] * n_l + sli)
        vis[sti, sli], vis_se[sti, sli] = m, s
        why.extend(text)
        choices["soft_pairs"] = n_used
        choices["soft_samples"] = n_max
        if n_used:
            used = "soft"
    return vis, vis_se, occ, used


def _shadow_pairs(st: _Setup, occ: Occluders, lit: np.ndarray, why: list[str]):
    """The lit lamp–target pairs (ti, li) that get shadow rays: all of them, or with the
    chooser those whose segment meets a part's bounding box."""
    ti, li = np.nonzero(lit)
    n_pairs = len(ti)
    if st.tolerance is None:
        why.append(f"shadows: one ray per lit lamp–target pair ({count(n_pairs, 'pair')})")
        return ti, li
    r = np.sqrt(st.pack.r2)[li] if st.rank >= 2 else np.zeros(len(li))
    may = cone_may_block(st.pts[ti], st.nrm[ti], st.pack.pos[li], r, st.eps, occ.part_bounds,
                         BOX_PIECES)
    why.append(f"shadows: {int(may.sum())} of {n_pairs} lit lamp–target pairs can have "
               f"an occluder between them (the segment meets a part's bounding box); "
               f"{n_pairs - int(may.sum())} need no rays")
    return ti[may], li[may]


def _assemble(scene: Scene, st: _Setup, vis, vis_se, rgb_dir, res, used, why, choices,
              ) -> FidelityPrediction:
    """The prediction: direct (per lamp) + ambient + indirect, and its error parts."""
    pack, e = st.pack, st.e
    amb = ambient_rgb(scene)
    per_lamp = e * luminance(pack.rgb[None] * vis)
    err2 = np.sum((e * luminance(pack.rgb[None] * vis_se)) ** 2, axis=1)
    ind_rgb = np.zeros((len(st.pts), 3))
    trunc = np.zeros(len(st.pts))
    if res is not None:
        ind_rgb = res.rgb
        err2 = err2 + res.lux_err ** 2
        trunc = res.lux_tail
    stat = np.sqrt(err2)
    return FidelityPrediction(
        target_names=tuple(t.name for t in scene.targets),
        lamp_names=tuple(lp.name for lp in scene.lamps),
        lux=per_lamp.sum(axis=1) + scene.ambient_lux + luminance(ind_rgb),
        rgb=rgb_dir + amb + ind_rgb, per_lamp=per_lamp, ambient_lux=scene.ambient_lux,
        luminance=_luminance(scene, pack, e, vis, amb + ind_rgb), lux_err=stat + trunc,
        fidelity=used if st.tolerance is not None else LEVELS[st.rank],
        explanation=tuple(why), choices=choices, lux_err_stat=stat, lux_err_truncation=trunc)


def _soft(occ, pts, nrm, pack, ti, li, radius, e, samples, eps, method, seed, tol, keys):
    """Disc visibility for pairs (ti, li) of random streams ``keys``; the chooser's probe and
    doubling when tol is set."""
    n_p = len(ti)
    mean = np.ones((n_p, 3))
    se = np.zeros((n_p, 3))
    frame = pack.frame[li]
    text = []
    todo = np.ones(n_p, bool)
    if tol is not None:
        ang = (np.random.default_rng(seed + 7).uniform(0, 2 * np.pi, n_p) if keys is None
               else 2 * np.pi * uniform(seed + 7, keys, POINT, 0))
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
                                 frame[idx], radius[li[idx]], n, eps, method, seed + rounds,
                                 keys=None if keys is None else keys[idx])
        mean[idx], se[idx] = m, s
        rounds += 1
        n_max = n  # the most samples any pair took
        if tol is None:
            text.append(f"soft: {count(len(idx), 'disc-lamp pair')} sampled with "
                        f"{count(n, 'sample')} each ({method})")
            break
        # each sampled pair gets an equal share of SIGMA_SHARE·ε of its target's lux, the
        # lux estimated with the disc visibilities sampled so far
        lost = e[ti, li] * (1.0 - luminance(pack.rgb[li] * mean))
        lux_now = np.maximum(lux_t - np.bincount(ti, lost, minlength=len(pts)), 0.0)
        share = np.bincount(ti[idx], minlength=len(pts))[ti[idx]]
        err = e[ti[idx], li[idx]] * luminance(pack.rgb[li[idx]] * s)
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


def _bounce(st: _Setup, occ: Occluders, rgb_dir: np.ndarray, bounces: int | None,
            bounce_samples: int | None):
    """The bounce stage: (BounceResult or None, explanation lines)."""
    q = decay_bound(st.mesh)
    if q.max() <= 0:
        return None, ["bounce: every set surface is black (ρ = 0): no interreflection"]
    every = for_set(st.mesh, ("caster", st.caster), lambda: make_caster(st.mesh, st.caster))
    direct = luminance(rgb_dir)
    q_text = "q = (" + ", ".join(f"{x:.2f}" for x in q) + ") per RGB channel"
    if st.tolerance is None:
        s = int(bounce_samples or 4 * st.samples)
        res = indirect(st.pts, st.nrm, st.pack, st.mesh, every, occ, st.eps, s, bounces,
                       ROULETTE_SHARE, st.seed, direct, lookahead=True, keys=st.keys)
        return res, [_bounce_text(res, bounces, direct, q_text)]
    need, text = _bounce_pilot(st, occ, every, direct, q, q_text)
    if not need.any():
        return None, [text]
    sel = np.flatnonzero(need)
    res, lines = _bounce_to_tolerance(st, occ, every, direct, bounce_samples, text, sel)
    return _expand(res, sel, len(st.pts)), lines


def _bounce_text(res, bounces: int | None, direct: np.ndarray, q_text: str) -> str:
    """What the bounce stage did, and what it left out."""
    light = np.maximum(direct + res.lux, 1e-300)
    left = _pct(float(np.max(res.lux_tail / light)))
    if bounces is None:
        cap = (f"; paths still alive at {MAX_BOUNCES} bounces were cut: their light not "
               f"gathered is up to {left} of a target's (lux_err_truncation)"
               if np.any(res.lux_tail > 0) else "")
        return (f"bounce: {res.samples} paths per target, unbiased: each followed for at "
                f"least {MIN_BOUNCES} bounces and until what is left is below "
                f"{_pct(ROULETTE_SHARE)} of the light, then ended by Russian roulette (the "
                f"longest: {count(res.bounces, 'bounce')}; {q_text}){cap}")
    if bounces == 0:
        return ("bounce: 0 bounces (as asked): no indirect light is gathered, and lux_err does "
                "not bound it (ask for 1 or more, or auto)")
    return (f"bounce: {count(res.bounces, 'bounce')} (as asked), {count(res.samples, 'path')} per "
            "target; the "
            f"light of later bounces is not gathered: up to {left} of a target's light "
            f"({q_text}), in lux_err_truncation")


def _bounce_pilot(st: _Setup, occ, every, direct: np.ndarray, q: np.ndarray, q_text: str,
                  ) -> tuple[np.ndarray, str]:
    """The chooser's pilot: which targets can indirect light reach ε of the direct light
    of? (T,) bool and a line. Two bounces (a receiver that sees only unlit surfaces gets its
    light at the second), the series bounded per RGB channel by (E₂ + 4σ₂)/(1 − q_c);
    decided per target, so a target's answer does not depend on the others in the call."""
    pilot = indirect(st.pts, st.nrm, st.pack, st.mesh, every, occ, st.eps, PILOT_SAMPLES, 2,
                     0.0, st.seed + 11, keys=st.keys)
    upper = luminance((pilot.rgb + 4.0 * pilot.rgb_err) / (1.0 - q))
    lit = direct > 0
    ratio = _pct(float(np.max(upper[lit] / direct[lit]))) if lit.any() else "-"
    need = upper > st.tolerance * direct
    if not need.any():
        return need, (f"bounce: skipped — a {PILOT_SAMPLES}-path pilot bounds indirect light "
                      f"by {ratio} of direct ({q_text}), below the tolerance")
    dark = int(np.sum(~lit & (upper > 0)))
    only = (f"; {count(dark, 'target')} {'gets' if dark == 1 else 'get'} light only by bounce"
            if dark else "")
    some = (f"; {int((~need).sum())} of {count(len(need), 'target')} skip it (below the "
            "tolerance)" if not need.all() else "")
    return need, (f"bounce: needed — a {PILOT_SAMPLES}-path pilot bounds indirect light by up "
                  f"to {ratio} of direct ({q_text}){only}{some}")


def _bounce_to_tolerance(st: _Setup, occ, every, direct: np.ndarray,
                         bounce_samples: int | None, text: str, sel: np.ndarray):
    """Two unbiased gathers at the targets ``sel``: a first one, then as many more paths
    per target as its own errors ask (each target for itself)."""
    tol = st.tolerance
    args = (st.pts[sel], st.nrm[sel], st.pack, st.mesh, every, occ, st.eps)
    keys, d = sel if st.keys is None else st.keys[sel], direct[sel]
    share = min(ROULETTE_SHARE, TAIL_SHARE * tol)  # roulette's noise: a small part of σ
    s1 = int(bounce_samples or FIRST_BOUNCE_SAMPLES)
    res = indirect(*args, s1, None, share, st.seed, d, keys=keys)
    goal = SIGMA_SHARE * tol * np.maximum(d + res.lux, 1e-300)
    want = np.ceil(s1 * np.minimum((res.lux_err / goal) ** 2, 1e12))
    cap = max(MAX_BOUNCE_SAMPLES, MAX_BOUNCE_PATHS // max(1, st.population))
    capped = ""
    if bounce_samples is None and np.any(want > s1):
        s2 = (np.minimum(cap, want) - s1).clip(0).astype(np.int64)
        if np.any(want > cap):
            capped = (f"; capped at {cap} paths ({int(want.max())} asked): lux_err may "
                      f"exceed the tolerance's share")
        res = _pool(res, indirect(*args, s2, None, share, st.seed + 1, d, keys=keys))
    light = np.maximum(d + res.lux, 1e-300)
    if np.any(res.lux_tail > TAIL_SHARE * tol * light):
        capped += (f"; paths cut at {MAX_BOUNCES} bounces leave up to "
                   f"{_pct(float(np.max(res.lux_tail / light)))} of a target's light "
                   f"(lux_err_truncation)")
    return res, [f"{text}; {res.samples} paths per target at most, unbiased (Russian "
                 f"roulette, the longest path {count(res.bounces, 'bounce')}){capped}"]


def _expand(res: BounceResult, sel: np.ndarray, n: int) -> BounceResult:
    """``res`` of the targets ``sel`` as a result for all n targets (0 elsewhere)."""
    def put(a: np.ndarray) -> np.ndarray:
        out = np.zeros((n, *a.shape[1:]), a.dtype)
        out[sel] = a
        return out

    return BounceResult(put(res.rgb), put(res.rgb_err), put(res.lux), put(res.lux_err),
                        res.bounces, res.samples, put(res.rgb_tail), res.roulette,
                        put(res.paths))


def _pool(a: BounceResult, b: BounceResult) -> BounceResult:
    """Two independent bounce estimates pooled per receiver by their path counts."""
    na, nb = a.paths.astype(float), b.paths.astype(float)
    n = na + nb
    wa = np.where(n > 0, na / np.where(n > 0, n, 1.0), 1.0)  # (N,): 1 where b has no paths
    wb = 1.0 - wa
    ca, cb = wa[:, None], wb[:, None]
    return BounceResult(ca * a.rgb + cb * b.rgb, np.hypot(ca * a.rgb_err, cb * b.rgb_err),
                        wa * a.lux + wb * b.lux, np.hypot(wa * a.lux_err, wb * b.lux_err),
                        max(a.bounces, b.bounces), int(n.max(initial=0)),
                        ca * a.rgb_tail + cb * b.rgb_tail, a.roulette or b.roulette,
                        (na + nb).astype(np.int64))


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


def lamp_visibility_lux(scene: Scene, geometry: SetGeometry | Mesh | None, level: str,
                        samples: int = 64, *, seed: int = 0, caster: str = "auto",
                        method: str = "sobol") -> tuple[np.ndarray, np.ndarray]:
    """(T, L) luminous visibility [1] of each lamp of ``scene`` from each of its targets at
    the fidelity ``level`` — the factor by which that level's occlusion scales the direct
    model's illuminance, (rgb_l ⊙ V_tl)·LUMA with rgb_l the lamp's colour at unit luminance
    (1 direct, 0/1 for hard shadows, k_t products through gels, the disc's visible fraction
    for soft; "bounce" gives the soft visibility of the direct light) — and its standard
    error (T, L) [1] (0 except for sampled disc pairs).

    The pairs the lamps do not light in their present state get 1 (nothing to scale): a
    caller that wants the visibility for any state passes the lamps at full with their
    cone, doors and flaps open. The same stage as :func:`predict_at_fidelity` without a
    tolerance (every lit pair gets its rays and, at soft, ``samples`` disc samples)."""
    _check_arguments(level, samples, None)
    st = _setup(scene, geometry, level, samples, None, seed, caster, method)
    vis, vis_se, _, _ = _visibility(st, [], {})
    rgb = st.pack.rgb[None]
    return (rgb * vis) @ LUMA, (rgb * vis_se) @ LUMA
