"""The linear map the planner works with: illuminance [lx] at probes per unit lamp output.

A *probe* is a target measured one way: on its own surface ("normal") or cylindrically
("cylindrical": the mean vertical illuminance over all horizontal directions). Illuminance is
linear in each lamp's relative output o_l, E = A(θ) o + E_ambient, with A (P, L) [lx] per unit
output depending on the lamps' geometry θ (cone, doors, flaps). All of the planner's light
calculation goes through :func:`contribution_matrix`.

Fidelity levels (``shadows``, ``soft``; see :mod:`twin.fidelity`): whether a probe sees a lamp
does not depend on the lamp's cone, doors, flaps or level, only on where the lamp is, so for a
fixed rig the visibility is computed once per plan (:func:`with_visibility`) and every column
is the direct one times it: A_fid[p, l] = A_direct[p, l] · v[p, l], with the luminous
visibility v = LUMA·(rgb_l ⊙ V_rgb[p, l]) [1] (rgb_l the lamp's tint at unit luminance, V_rgb
the RGB visibility through opaque faces and gels of :mod:`twin.shadows`, or the disc lamp's
weighted visible fraction of :func:`twin.sampling.soft_transmission` at ``soft``). This is
exactly how :func:`twin.fidelity.predict_at_fidelity` forms its per-lamp lux. Indirect
(bounce) light depends on where the doors and cones send light, so it is not planned.

Notes
-----
Cylindrical illuminance of a point lit by a point lamp at elevation α and distance d:
the vertical illuminance on a plane of horizontal normal n(φ) is E⊥ cos α max(0, cos(φ − φ_l)),
whose mean over φ is E⊥ cos α / π. It equals (1/π) × the vertical illuminance on the plane
facing the lamp horizontally, which is what is computed here, exactly (no quadrature in φ).
Reference: EN 12464-1 (cylindrical illuminance E_z); CIE S 008.
A cylindrical probe has no surface: its visibility is that of the lamp from the probe point
lifted by the scene-aware ray offset ε along +z (hard), or from that point with no receiver
cosine in the disc kernel (soft). A cylinder of finite size could see a lamp that its centre
does not; that is not modelled.
"""

from __future__ import annotations

import hashlib
import threading
from collections import OrderedDict
from dataclasses import dataclass, replace
from functools import cached_property

import numpy as np

from twin.direct import LUMA, pack_lamps, unit_contributions
from twin.geometry import Mesh
from twin.scene import Lamp, Scene
from twin.setcache import for_set
from twin.vec import unit

#: the levels the planner plans at (bounce is predicted, not planned: see the module notes)
PLAN_LEVELS = ("direct", "shadows", "soft")


@dataclass(frozen=True)
class Probes:
    """Where illuminance is wished: ``points`` (P, 3) [m], ``normals`` (P, 3) unit (used for
    "normal" probes), ``cylindrical`` (P,) bool, ``ambient`` (P,) [lx], ``keys`` (P,) of
    (target name, measure); with a fidelity level (:func:`with_visibility`) also
    ``visibility`` (P, L) luminous visibility [1] of each lamp of ``lamp_names`` from each
    probe, and that ``fidelity`` level."""

    points: np.ndarray
    normals: np.ndarray
    cylindrical: np.ndarray
    ambient: np.ndarray
    keys: tuple[tuple[str, str], ...]
    visibility: np.ndarray | None = None
    lamp_names: tuple[str, ...] = ()
    fidelity: str = "direct"

    @property
    def n(self) -> int:
        return len(self.keys)

    def index(self, target: str, measure: str) -> int:
        """The row of probe (target, measure); ValueError if there is none."""
        try:
            return self.rows_of[(target, measure)]
        except KeyError:
            raise ValueError(f"no probe {(target, measure)!r}") from None

    @cached_property
    def rows_of(self) -> dict[tuple[str, str], int]:
        """(target, measure) → row, made once."""
        return {k: i for i, k in enumerate(self.keys)}


def lamp_columns(variants: list[Lamp], probes: Probes, fidelity: str | None = None,
                 ) -> np.ndarray:
    """Illuminance [lx] per unit output at every probe of each of ``variants`` (P, V).

    ``variants`` are versions of one lamp (same name and position, other cone/doors/flaps),
    e.g. for finite differences. ``fidelity`` "direct" (unoccluded), "shadows" or "soft"
    (the direct light times the probes' cached visibility of the lamp, looked up by its
    name); None: the level the probes were prepared for (:func:`with_visibility`).
    """
    return contribution_matrix(variants, probes, fidelity)


def contribution_matrix(lamps: list[Lamp] | tuple[Lamp, ...], probes: Probes,
                        fidelity: str | None = None) -> np.ndarray:
    """A (P, L): illuminance [lx] at each probe per unit output of each lamp (at the
    ``fidelity`` level as in :func:`lamp_columns`). One kernel call for the normal probes of
    every lamp; the cylindrical probes once per lamp position (their plane faces the lamp)."""
    lamps = list(lamps)
    vis = _visibility(probes, lamps, fidelity)
    out = np.zeros((probes.n, len(lamps)))
    if not lamps or probes.n == 0:
        return out
    pack = pack_lamps(lamps)
    cyl = probes.cylindrical
    flat = ~cyl
    if flat.any():
        out[flat] = unit_contributions(probes.points[flat], probes.normals[flat], pack)
    if cyl.any():
        pts = probes.points[cyl]
        at = np.array([lp.position for lp in lamps], float)
        for pos in np.unique(at, axis=0):
            same = np.flatnonzero(np.all(at == pos, axis=1))
            toward = pos - pts
            toward[:, 2] = 0.0
            sub = pack_lamps([lamps[j] for j in same])
            out[np.ix_(cyl, same)] = unit_contributions(pts, unit(toward), sub) / np.pi
    if vis is not None:
        out *= vis
    return out


def _visibility(probes: Probes, lamps: list[Lamp], fidelity: str | None,
                ) -> np.ndarray | None:
    """(P, len(lamps)) the probes' cached visibility of each lamp at the level (None for
    "direct"); ValueError for a level the probes were not prepared for."""
    level = probes.fidelity if fidelity is None else fidelity
    if level not in PLAN_LEVELS:
        raise ValueError(f"planner fidelity '{level}' is not available "
                         f"({', '.join(PLAN_LEVELS)})")
    if level == "direct":
        return None
    if probes.visibility is None or probes.fidelity != level:
        raise ValueError(f"the probes carry no visibility at the '{level}' level "
                         f"(prepare them with twin.plan.matrix.with_visibility)")
    cols = []
    for lp in lamps:
        if lp.name not in probes.lamp_names:
            raise ValueError(f"no visibility of lamp '{lp.name}' at the probes")
        cols.append(probes.lamp_names.index(lp.name))
    return probes.visibility[:, cols]


def with_visibility(probes: Probes, scene: Scene, mesh: Mesh, level: str, samples: int = 64,
                    seed: int = 0, caster: str = "auto") -> Probes:
    """``probes`` carrying the visibility (P, L) [1] of every lamp of ``scene`` through the set
    ``mesh`` at ``level`` ("direct": none; "shadows": one ray from each probe to each lamp's
    centre; "soft": lamps of radius_m > 0 sampled as discs with ``samples`` points per pair,
    seeded by ``seed``, the rest one ray). Computed for every probe–lamp pair, lit now or
    not, since the planner may open a door or a cone toward any of them."""
    if level not in PLAN_LEVELS:
        raise ValueError(f"planner fidelity '{level}' is not available "
                         f"({', '.join(PLAN_LEVELS)})")
    names = tuple(lp.name for lp in scene.lamps)
    if level == "direct":
        return replace(probes, visibility=None, lamp_names=names, fidelity="direct")
    vis = kept_visibility(probes, scene, mesh, level, samples, seed, caster)
    return replace(probes, visibility=vis, lamp_names=names, fidelity=level)


#: visibility tables kept per set for re-plans (the most recent ones)
VISIBILITY_KEPT = 8


def kept_visibility(probes: Probes, scene: Scene, mesh: Mesh, level: str, samples: int = 64,
                    seed: int = 0, caster: str = "auto") -> np.ndarray:
    """:func:`probe_visibility`, kept per set (:func:`twin.setcache.for_set`) for the next
    plans of the same probes and lamp placements: it depends only on where the probes, the
    targets and the lamps are (positions, aims, radii, tints), the set and the sampling, not
    on levels, cones, doors or flaps, so a console that re-plans after a settings change
    does not cast its rays again. A read-only array."""
    if mesh.n_faces == 0:
        return probe_visibility(probes, scene, mesh, level, samples, seed, caster)
    pack = pack_lamps(scene.lamps)
    tpts = np.array([t.position for t in scene.targets], float)
    parts = (probes.points, probes.normals, probes.cylindrical, pack.pos, pack.frame, pack.r2,
             pack.rgb, tpts)
    digest = hashlib.blake2b(b"".join(np.ascontiguousarray(a).tobytes() for a in parts) +
                             repr((len(probes.keys), pack.n, level, int(samples), int(seed),
                                   caster)).encode(), digest_size=16).digest()
    table: OrderedDict = for_set(mesh, ("plan-visibility",), OrderedDict)
    with _KEPT_LOCK:
        vis = table.get(digest)
        if vis is not None:
            table.move_to_end(digest)
            return vis
    vis = probe_visibility(probes, scene, mesh, level, samples, seed, caster)
    vis.setflags(write=False)
    with _KEPT_LOCK:
        table[digest] = vis
        while len(table) > VISIBILITY_KEPT:
            table.popitem(last=False)
    return vis


_KEPT_LOCK = threading.Lock()


def probe_visibility(probes: Probes, scene: Scene, mesh: Mesh, level: str, samples: int = 64,
                     seed: int = 0, caster: str = "auto") -> np.ndarray:
    """(P, L) luminous visibility v = LUMA·(rgb_l ⊙ V_rgb) [1] of the lamps of ``scene`` from
    ``probes`` through ``mesh`` at "shadows" or "soft" (see :func:`with_visibility`).

    The ray offset ε [m] is :func:`twin.shadows.ray_offset` of the scene holding the set, all
    of the scene's targets and the lamps, as :func:`twin.fidelity.predict_at_fidelity` has it,
    so a normal probe gets the same hard-shadow visibility there as here.
    """
    from twin.sampling import soft_transmission
    from twin.shadows import lamp_visibility, prepare, ray_offset, scene_size

    pack = pack_lamps(scene.lamps)
    n_p, n_l = probes.n, pack.n
    out = np.ones((n_p, n_l))
    if mesh.n_faces == 0 or n_p == 0 or n_l == 0:
        return out
    occ = prepare(mesh, caster)
    tpts = np.array([t.position for t in scene.targets], float).reshape(-1, 3)
    eps = ray_offset(scene_size(mesh.vertices, tpts, probes.points, pack.pos))
    up = np.array([0.0, 0.0, 1.0])
    cyl = probes.cylindrical
    # normal probes: off their surface along the normal; cylindrical ones: lifted along +z
    nrm = np.where(cyl[:, None], up, probes.normals)
    ti, li = (a.ravel() for a in np.meshgrid(np.arange(n_p), np.arange(n_l), indexing="ij"))
    radius = np.sqrt(pack.r2)
    disc = radius[li] > 0 if level == "soft" else np.zeros(len(ti), bool)
    rgb = np.ones((len(ti), 3))
    hard = ~disc
    if hard.any():
        rgb[hard] = lamp_visibility(occ, probes.points, nrm, pack.pos, pack.frame[:, 2, :],
                                    ti[hard], li[hard], eps)
    if disc.any():
        st, sl = ti[disc], li[disc]
        c = cyl[st]
        pts = probes.points[st] + np.where(c, eps, 0.0)[:, None] * up
        m = np.empty((len(st), 3))
        for sel, normals in ((~c, probes.normals[st[~c]]), (c, None)):
            if sel.any():
                m[sel], _ = soft_transmission(occ, pts[sel], normals, pack.pos[sl[sel]],
                                              pack.frame[sl[sel]], radius[sl[sel]],
                                              int(samples), eps, "sobol", seed)
        rgb[disc] = m
    out[ti, li] = (pack.rgb[li] * rgb) @ LUMA
    return np.clip(out, 0.0, 1.0)
