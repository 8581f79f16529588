"""Hard shadows: visibility [1] per RGB channel along lamp–target segments, through gels.

Notes
-----
A segment from a receiver point p to a lamp point q carries the product of the
transmittances k_t (per RGB channel) of every surface it crosses; an opaque surface
(k_t = 0 in every channel) blocks it, 0. Opaque faces are tested first with one Embree
occlusion query per segment; only segments that are clear of opaque faces are stepped
through the transmissive faces by repeated first-hit queries, each restarted just past the
previous hit. A closed glass solid is crossed twice (k_t per crossing). Refraction does not
displace a shadow ray (thin sheets); Fresnel reflection is part of 1 − ρ − k_t.

Offsets scale with the scene (see :mod:`twin.tolerances`): with s the scene size and
ε = RAY_OFFSET_REL · s, a ray starts at p + ε n_side — off the
receiver's surface on the lamp's side (or along the ray for receivers without a normal) —
and stops ε short of q.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from twin.geometry import Mesh
from twin.raycast import RayCaster, make_caster
from twin.raycast.base import segment_rays
from twin.setcache import for_set
from twin.tolerances import MAX_TRANSMISSIVE_HITS, RAY_OFFSET_REL


@dataclass
class Occluders:
    """A set prepared for shadow queries: a caster over its opaque faces, one over its
    transmissive faces (None when there are none), their per-face k_t (F_t, 3) [1], and
    boxes (B, 2, 3) [m] that hold every face (:func:`occluder_boxes`)."""

    mesh: Mesh
    opaque: RayCaster | None
    clear: RayCaster | None
    clear_kt: np.ndarray
    part_bounds: np.ndarray

    @property
    def empty(self) -> bool:
        return self.opaque is None and self.clear is None


def prepare(mesh: Mesh, kind: str = "auto") -> Occluders:
    """The casters for ``mesh`` ("embree", "numpy" or "auto"), built once per set and kept
    for the next calls on the same mesh (:func:`twin.setcache.for_set`)."""
    return for_set(mesh, ("occluders", kind), lambda: build_occluders(mesh, kind))


def build_occluders(mesh: Mesh, kind: str = "auto") -> Occluders:
    """Build the casters for ``mesh`` ("embree", "numpy" or "auto"), uncached."""
    tr = mesh.transmissive_faces
    opaque = clear = None
    kt = np.zeros((0, 3))
    if (~tr).any():
        sub, _ = mesh.submesh(~tr)
        opaque = make_caster(sub, kind)
    if tr.any():
        sub, idx = mesh.submesh(tr)
        clear = make_caster(sub, kind)
        kt = mesh.face_transmittance[idx]
    return Occluders(mesh, opaque, clear, kt, occluder_boxes(mesh))


#: parts with at most this many faces are bounded face by face (a room's walls), not as a whole
FACE_BOXES_MAX = 64


def occluder_boxes(mesh: Mesh, max_faces: int = FACE_BOXES_MAX) -> np.ndarray:
    """(B, 2, 3) boxes [m] that hold every face: one per part, or one per face for parts of
    at most ``max_faces`` faces (so a segment inside a box-shaped room meets none)."""
    boxes = []
    pb = mesh.part_bounds()
    tri = mesh.triangles
    for i in range(len(mesh.parts)):
        sel = mesh.face_part == i
        if not sel.any():
            continue
        if sel.sum() <= max_faces:
            t = tri[sel]
            boxes.append(np.stack([t.min(axis=1), t.max(axis=1)], axis=1))
        else:
            boxes.append(pb[i:i + 1])
    return np.concatenate(boxes) if boxes else np.zeros((0, 2, 3))


def scene_size(*point_sets: np.ndarray) -> float:
    """Diagonal [m] of the box holding every point given (mesh vertices, targets, lamps)."""
    pts = [np.asarray(p, float).reshape(-1, 3) for p in point_sets]
    pts = np.vstack([p for p in pts if len(p)]) if any(len(p) for p in pts) else np.zeros((1, 3))
    d = float(np.linalg.norm(pts.max(0) - pts.min(0)))
    return d if d > 0 else 1.0


def ray_offset(size: float) -> float:
    """Scale-aware ray offset ε [m] for a scene of diagonal ``size`` [m]."""
    return RAY_OFFSET_REL * size


def segments(points: np.ndarray, normals: np.ndarray | None, ends: np.ndarray, eps: float,
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Offset shadow rays (:func:`twin.raycast.base.segment_rays`)."""
    return segment_rays(points, normals, ends, eps)


def transmission(occ: Occluders, origins: np.ndarray, dirs: np.ndarray, tfar: np.ndarray,
                 eps: float) -> np.ndarray:
    """(P, 3) RGB fraction [1] of light passing each ray segment 0 < t < tfar."""
    n = len(origins)
    out = np.ones((n, 3))
    live = tfar > 0
    if occ.opaque is not None and live.any():
        idx = np.flatnonzero(live)
        blocked = occ.opaque.occluded(origins[idx], dirs[idx], tfar[idx])
        out[idx[blocked]] = 0.0
        live[idx[blocked]] = False
    if occ.clear is None or not live.any():
        return out
    idx = np.flatnonzero(live)
    o, d, tf = origins[idx].copy(), dirs[idx], tfar[idx].copy()
    acc = np.ones((len(idx), 3))
    active = np.arange(len(idx))
    for _ in range(MAX_TRANSMISSIVE_HITS):
        h = occ.clear.intersect(o[active], d[active], tf[active])
        hit = h.hit
        if not hit.any():
            break
        a = active[hit]
        acc[a] *= occ.clear_kt[h.face[hit]]
        step = h.t[hit] + eps
        o[a] += step[:, None] * d[a]
        tf[a] -= step
        keep = (tf[a] > 0) & np.any(acc[a] > 0, axis=1)
        active = a[keep]
        if len(active) == 0:
            break
    else:
        acc[active] = 0.0  # more crossings than we follow: treat as blocked
    out[idx] = acc
    return out


def pair_transmission(occ: Occluders, points: np.ndarray, normals: np.ndarray | None,
                      lamp_points: np.ndarray, eps: float) -> np.ndarray:
    """(P, 3) RGB visibility [1] of ``lamp_points`` (P, 3) from ``points`` (P, 3) [m]."""
    if occ.empty or len(points) == 0:
        return np.ones((len(points), 3))
    fused = getattr(occ.opaque, "occluded_segments", None)
    if occ.clear is None and fused is not None:  # opaque set on Embree: rays built in threads
        blocked = fused(points, normals, lamp_points, eps)
        return np.repeat(np.where(blocked, 0.0, 1.0)[:, None], 3, axis=1)
    o, d, tf = segments(points, normals, lamp_points, eps)
    return transmission(occ, o, d, tf, eps)


def lamp_visibility(occ: Occluders, points: np.ndarray, normals: np.ndarray,
                    lamp_pos: np.ndarray, lamp_aim: np.ndarray, ti: np.ndarray, li: np.ndarray,
                    eps: float) -> np.ndarray:
    """(P, 3) RGB visibility [1] of lamp centres from targets, for the pairs (ti, li) that
    the lamp lights (so n·(q − p) > 0: each target's lit side is its normal's side).

    Each segment joins the lamp, offset ε along its aim, and the target, offset ε along its
    normal: both offsets are per lamp / per target, so the per-pair work is a gather and a
    difference. The result may be a read-only view (copy it to write into it). Opaque sets
    on Embree take the threaded fast path; sets with gels step through their transmissive
    faces (:func:`transmission`).
    """
    if occ.empty or len(ti) == 0:
        return np.ones((len(ti), 3))
    fast = getattr(occ.opaque, "pair_visibility", None)
    if occ.clear is None and fast is not None:
        # the caster offsets each lamp and target once (float64), not each pair
        clear = fast(lamp_pos, points, li, ti, eps, lamp_aim, normals)
        return np.broadcast_to(clear[:, None], (len(ti), 3))  # read-only view, no copy
    p_off = np.asarray(points, float) + eps * np.asarray(normals, float)
    l_off = np.asarray(lamp_pos, float) + eps * np.asarray(lamp_aim, float)
    return pair_transmission(occ, p_off[ti], None, l_off[li], eps)


def segment_hits_boxes(a: np.ndarray, b: np.ndarray, boxes: np.ndarray,
                       pad: np.ndarray | float = 0.0,
                       behind: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
                       ) -> np.ndarray:
    """(P,) True where the segment a→b (P, 3) [m] meets any box (B, 2, 3) [m] grown by
    ``pad`` [m] (scalar or (P,)): the slab test, float64. NaN boxes never meet.

    ``behind`` = (points p, unit normals n, slack s) (P, 3), (P, 3), (P,) [m]: a box whose
    corners all lie within s of the half-space n·(x − p) ≤ 0 is skipped for that pair (the
    receiver's own floor: nothing behind a surface can block light arriving in front of it;
    the caller makes sure the whole lamp is in front)."""
    a = np.asarray(a, float)
    d = np.asarray(b, float) - a
    out = np.zeros(len(a), bool)
    pad = np.broadcast_to(np.asarray(pad, float), (len(a),))[:, None]
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / d
        for lo, hi in boxes:
            if not np.all(np.isfinite(lo)):
                continue
            if behind is not None:
                bp, bn, slack = behind
                # the largest n·(corner − p) over the 8 corners, per pair
                far = np.where(bn > 0, hi, lo)
                top = np.einsum("ij,ij->i", bn, far - bp)
                live = top > slack
                if not live.any():
                    continue
            else:
                live = None
            t1 = (lo - pad - a) * inv
            t2 = (hi + pad - a) * inv
            # a zero direction component: inside the slab for all t, or never
            inside = (a >= lo - pad) & (a <= hi + pad)
            tmin = np.where(d == 0, np.where(inside, -np.inf, np.inf), np.minimum(t1, t2))
            tmax = np.where(d == 0, np.where(inside, np.inf, -np.inf), np.maximum(t1, t2))
            t0 = np.maximum(tmin.max(axis=1), 0.0)
            t_1 = np.minimum(tmax.min(axis=1), 1.0)
            out |= (t0 <= t_1) if live is None else ((t0 <= t_1) & live)
    return out


#: parts of a receiver–lamp segment tested against the boxes by :func:`cone_may_block`
CONE_PIECES = 4


def cone_may_block(p: np.ndarray, n: np.ndarray | None, b: np.ndarray, r: np.ndarray,
                   eps: float, boxes: np.ndarray, pieces: int = CONE_PIECES) -> np.ndarray:
    """(P,) True where some box (B, 2, 3) [m] may cut the cone from receivers ``p`` (P, 3)
    [m] (unit normals ``n`` or None) to discs of radius ``r`` (P,) [m] centred at ``b``
    (P, 3) [m]; False proves every ray from p to the disc clear of the boxes.

    Notes
    -----
    The segment p→b in ``pieces`` parts, part k grown by ε + r·(k+1)/pieces: a ray to a disc
    point lies within r·t of the axis at the fraction t of the way, and a box grown by a pad
    in every axis holds the ball of that radius. Boxes behind the receiver's own surface
    (within 2ε) are skipped where the whole disc is in front of it (n·(b − p) > r): a
    target's floor is not between it and the lamp.
    """
    p, b = np.asarray(p, float), np.asarray(b, float)
    r = np.broadcast_to(np.asarray(r, float), (len(p),))
    out = np.zeros(len(p), bool)
    behind = None
    if n is not None:
        front = np.einsum("ij,ij->i", n, b - p) > r + 2.0 * eps
        behind = (p, n, np.where(front, 2.0 * eps, -np.inf))
    v = b - p
    for k in range(pieces):
        t0, t1 = k / pieces, (k + 1) / pieces
        out |= segment_hits_boxes(p + t0 * v, p + t1 * v, boxes, eps + r * t1, behind)
    return out
