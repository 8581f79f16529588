"""What every chunk of a render needs, made once per render (:class:`Context`), and what is
kept between renders: per set (a mesh's arrays are read-only) its casters, corner normals and
other tables (:func:`twin.setcache.for_set`), per rig the lamp pack (:func:`lamp_pack`)."""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np

from twin.direct import LampPack, ambient_rgb, pack_lamps
from twin.geometry import Mesh
from twin.raycast import make_caster
from twin.render.camera import Camera
from twin.render.options import LEVELS, RenderOptions
from twin.scene import Lamp, Scene
from twin.setcache import for_set
from twin.shadows import prepare, ray_offset, scene_size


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


def smooth_normals(mesh: Mesh, crease_deg: float) -> tuple[np.ndarray, np.ndarray]:
    """Corner normals (:func:`corner_normals`) and which faces need them: those whose corner
    normals differ from the face normal (by 1e-12); flat shading is exact on the others."""
    corners = corner_normals(mesh, crease_deg)
    smooth = (np.einsum("fkj,fj->fk", corners, np.asarray(mesh.face_normals))
              .min(axis=1, initial=1.0) < 1.0 - 1e-12) if mesh.n_faces else np.zeros(0, bool)
    return corners, smooth


@lru_cache(maxsize=8)
def _lamp_pack_of(lamps: tuple[Lamp, ...]) -> LampPack:
    return pack_lamps(lamps)


def lamp_pack(lamps: tuple[Lamp, ...] | list[Lamp]) -> LampPack:
    """pack_lamps, kept for the last few rigs (lamps are frozen dataclasses: equal lamps pack
    to equal arrays, which nobody writes to), so re-renders of a rig skip it."""
    try:
        return _lamp_pack_of(tuple(lamps))
    except TypeError:  # an unhashable field
        return pack_lamps(lamps)


class Context:
    """What every chunk needs: the scene packed, the casters, the per-face tables."""

    def __init__(self, scene: Scene, mesh: Mesh, cam: Camera, opt: RenderOptions) -> None:
        self.scene, self.mesh, self.opt = scene, mesh, opt
        self.pack = lamp_pack(scene.lamps)
        self.amb = ambient_rgb(scene)
        self.caster = for_set(mesh, ("caster", opt.caster), lambda: make_caster(mesh, opt.caster))
        self.occ = prepare(mesh, opt.caster) if LEVELS.index(opt.level) >= 1 else None
        self.eps = ray_offset(scene_size(mesh.vertices, self.pack.pos,
                                         np.asarray(cam.position, float)))
        self.fn = np.asarray(mesh.face_normals)
        self.corners, self.smooth = for_set(mesh, ("normals", opt.crease_deg),
                                            lambda: smooth_normals(mesh, opt.crease_deg))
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

    @property
    def shadows(self) -> bool:
        """Whether shadow rays are cast: a shadow level and a set that can block."""
        return self.occ is not None and not self.occ.empty

    @property
    def soft(self) -> bool:
        """Whether disc lamps are sampled (the soft and bounce levels)."""
        return LEVELS.index(self.opt.level) >= 2
