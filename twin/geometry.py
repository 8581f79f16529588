"""Set geometry: frozen triangle meshes with per-face surface materials, primitives, transforms.

Lengths in metres [m]. A :class:`Mesh` holds float64 vertices (V, 3), int64 faces (F, 3), a
per-face index into its ``materials`` and a per-face index into its ``parts`` (the named
objects it was combined from, e.g. "flag", "desk"). Arrays are read-only.

Notes
-----
A :class:`SurfaceMaterial` has diffuse reflectance ρ = k_d (RGB) [1], specular k_s [1] and
n_s [1] (for the renderer), transmittance k_t (RGB) [1] — the fraction of light passing
straight through one crossing of the surface (a gel, a diffusion frame, an ND filter, a
glass sheet) — and a refractive index η [1] (Snell refraction is the renderer's; shadow rays
pass straight through thin sheets). Energy conservation requires ρ + k_t ≤ 1 per channel.
``two_sided`` surfaces reflect from both sides; a one-sided surface reflects only on the side
its normal (right-handed winding) points to and is black behind. Every surface occludes
from both sides.

Primitives come from :mod:`trimesh.creation` where it has them (box, icosphere, cylinder);
the quad and the disc are built here (trimesh has neither as a flat surface).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from twin.tolerances import DEGENERATE_AREA_REL

if TYPE_CHECKING:
    import trimesh

Vec3 = tuple[float, float, float]


@dataclass(frozen=True)
class SurfaceMaterial:
    """How a set surface reflects and transmits light.

    ``reflectance`` diffuse k_d = ρ per RGB channel [1]; ``k_s`` specular coefficient [1];
    ``n_s`` specular exponent [1]; ``transmittance`` k_t per RGB channel [1];
    ``refractive_index`` η [1]; ``two_sided`` reflects on both sides; ``name`` for messages.
    """

    reflectance: Vec3 = (0.5, 0.5, 0.5)
    k_s: float = 0.0
    n_s: float = 10.0
    transmittance: Vec3 = (0.0, 0.0, 0.0)
    refractive_index: float = 1.0
    two_sided: bool = True
    name: str = ""

    def __post_init__(self) -> None:
        rho = np.asarray(self.reflectance, float)
        kt = np.asarray(self.transmittance, float)
        if rho.shape != (3,) or kt.shape != (3,):
            raise ValueError("reflectance and transmittance are RGB triples")
        for label, a in (("reflectance", rho), ("transmittance", kt)):
            if not np.all(np.isfinite(a)) or np.any(a < 0) or np.any(a > 1):
                raise ValueError(f"{label} must lie in [0, 1], got {tuple(a)}")
        if np.any(rho + kt > 1.0 + 1e-12):
            raise ValueError(f"reflectance + transmittance must be <= 1 per channel, got "
                             f"{tuple(rho)} + {tuple(kt)}")
        if not (0.0 <= self.k_s <= 1.0) or not self.n_s >= 0.0:
            raise ValueError("k_s must lie in [0, 1] and n_s >= 0")
        if not (np.isfinite(self.refractive_index) and self.refractive_index > 0):
            raise ValueError("refractive_index must be > 0")

    @property
    def transmissive(self) -> bool:
        return bool(np.any(np.asarray(self.transmittance) > 0))


def _ro(a: np.ndarray) -> np.ndarray:
    a = np.ascontiguousarray(a)
    a.setflags(write=False)
    return a


@dataclass(frozen=True, eq=False)
class Mesh:
    """A triangle mesh with materials: ``vertices`` (V, 3) [m], ``faces`` (F, 3),
    ``face_material`` (F,) into ``materials``, ``face_part`` (F,) into ``parts`` (names)."""

    vertices: np.ndarray
    faces: np.ndarray
    face_material: np.ndarray
    materials: tuple[SurfaceMaterial, ...]
    face_part: np.ndarray
    parts: tuple[str, ...]
    _cache: dict = field(default_factory=dict, compare=False, repr=False)

    def __post_init__(self) -> None:
        v = np.asarray(self.vertices, np.float64).reshape(-1, 3)
        f = np.asarray(self.faces, np.int64).reshape(-1, 3)
        fm = np.asarray(self.face_material, np.int64).reshape(-1)
        fp = np.asarray(self.face_part, np.int64).reshape(-1)
        if len(fm) != len(f) or len(fp) != len(f):
            raise ValueError("face_material and face_part need one entry per face")
        if len(f) and (f.min() < 0 or f.max() >= len(v)):
            raise ValueError("faces index vertices that do not exist")
        if len(fm) and (fm.min() < 0 or fm.max() >= len(self.materials)):
            raise ValueError("face_material indexes a material that does not exist")
        if not np.all(np.isfinite(v)):
            raise ValueError("vertices must be finite")
        for name, a in (("vertices", v), ("faces", f), ("face_material", fm), ("face_part", fp)):
            object.__setattr__(self, name, _ro(a))

    # -- sizes ---------------------------------------------------------------------------
    @property
    def n_faces(self) -> int:
        return len(self.faces)

    @property
    def triangles(self) -> np.ndarray:
        """(F, 3, 3) corner coordinates [m]."""
        if "tri" not in self._cache:
            self._cache["tri"] = _ro(self.vertices[self.faces])
        return self._cache["tri"]

    @property
    def face_normals(self) -> np.ndarray:
        """(F, 3) unit normals by right-handed winding (zero rows for degenerate faces)."""
        if "nrm" not in self._cache:
            t = self.triangles
            c = np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0])
            n = np.linalg.norm(c, axis=1, keepdims=True)
            self._cache["nrm"] = _ro(np.where(n > 0, c / np.where(n > 0, n, 1.0), 0.0))
        return self._cache["nrm"]

    @property
    def face_areas(self) -> np.ndarray:
        """(F,) triangle areas [m²]."""
        t = self.triangles
        return 0.5 * np.linalg.norm(np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]), axis=1)

    @property
    def bounds(self) -> np.ndarray:
        """(2, 3) lower and upper corner [m] (zeros for an empty mesh)."""
        if len(self.vertices) == 0:
            return np.zeros((2, 3))
        return np.stack([self.vertices.min(0), self.vertices.max(0)])

    def part_bounds(self) -> np.ndarray:
        """(P, 2, 3) bounding box of each part [m] (NaN for a part without faces)."""
        out = np.full((len(self.parts), 2, 3), np.nan)
        t = self.triangles
        for i in range(len(self.parts)):
            sel = self.face_part == i
            if sel.any():
                pts = t[sel].reshape(-1, 3)
                out[i] = (pts.min(0), pts.max(0))
        return out

    # -- per-face material arrays ----------------------------------------------------------
    def _mat_array(self, attr: str) -> np.ndarray:
        key = "m_" + attr
        if key not in self._cache:
            table = np.array([np.broadcast_to(np.asarray(getattr(m, attr), float), (3,))
                              for m in self.materials]).reshape(-1, 3)
            self._cache[key] = _ro(table[self.face_material] if len(self.faces)
                                   else np.zeros((0, 3)))
        return self._cache[key]

    @property
    def face_reflectance(self) -> np.ndarray:
        """(F, 3) diffuse reflectance ρ [1]."""
        return self._mat_array("reflectance")

    @property
    def face_transmittance(self) -> np.ndarray:
        """(F, 3) transmittance k_t [1]."""
        return self._mat_array("transmittance")

    @property
    def face_two_sided(self) -> np.ndarray:
        """(F,) True where the surface reflects from both sides."""
        table = np.array([m.two_sided for m in self.materials], bool)
        return table[self.face_material] if len(self.faces) else np.zeros(0, bool)

    @property
    def transmissive_faces(self) -> np.ndarray:
        """(F,) True where k_t > 0 in any channel."""
        return np.any(self.face_transmittance > 0, axis=1)

    def submesh(self, face_mask: np.ndarray) -> tuple[Mesh, np.ndarray]:
        """The faces where ``face_mask`` holds, and their indices in this mesh."""
        idx = np.flatnonzero(face_mask)
        return Mesh(self.vertices, self.faces[idx], self.face_material[idx], self.materials,
                    self.face_part[idx], self.parts), idx


# -- building --------------------------------------------------------------------------------
def from_arrays(vertices: np.ndarray, faces: np.ndarray,
                material: SurfaceMaterial | None = None, name: str = "mesh") -> Mesh:
    """One part with one material."""
    f = np.asarray(faces, np.int64).reshape(-1, 3)
    return Mesh(np.asarray(vertices, float), f, np.zeros(len(f), np.int64),
                (material or SurfaceMaterial(),), np.zeros(len(f), np.int64), (name,))


def from_trimesh(tm: trimesh.Trimesh, material: SurfaceMaterial | None = None,
                 name: str = "mesh") -> Mesh:
    return from_arrays(np.asarray(tm.vertices, float), np.asarray(tm.faces), material, name)


def box(extents: Vec3, material: SurfaceMaterial | None = None, name: str = "box") -> Mesh:
    """Axis-aligned box of ``extents`` [m] centred on the origin (12 triangles)."""
    import trimesh  # here, not at import: trimesh costs ~0.3 s

    return from_trimesh(trimesh.creation.box(extents=extents), material, name)


def sphere(radius: float, subdivisions: int = 3, material: SurfaceMaterial | None = None,
           name: str = "sphere") -> Mesh:
    """Icosphere of vertex radius ``radius`` [m] centred on the origin (20·4^s triangles)."""
    import trimesh  # here, not at import: trimesh costs ~0.3 s

    return from_trimesh(trimesh.creation.icosphere(subdivisions=subdivisions, radius=radius),
                        material, name)


def cylinder(radius: float, height: float, sections: int = 32,
             material: SurfaceMaterial | None = None, name: str = "cylinder") -> Mesh:
    """Closed cylinder of ``radius`` and ``height`` [m] along z, centred on the origin."""
    import trimesh  # here, not at import: trimesh costs ~0.3 s

    return from_trimesh(trimesh.creation.cylinder(radius=radius, height=height,
                                                  sections=sections), material, name)


def quad(size: tuple[float, float], material: SurfaceMaterial | None = None,
         name: str = "quad") -> Mesh:
    """Rectangle ``size`` = (width along x, depth along y) [m] in z = 0, normal +z."""
    w, d = 0.5 * float(size[0]), 0.5 * float(size[1])
    v = np.array([[-w, -d, 0], [w, -d, 0], [w, d, 0], [-w, d, 0]], float)
    return from_arrays(v, np.array([[0, 1, 2], [0, 2, 3]]), material, name)


def disc(radius: float, sections: int = 64, material: SurfaceMaterial | None = None,
         name: str = "disc") -> Mesh:
    """Flat disc of ``radius`` [m] in z = 0, normal +z: a fan of ``sections`` triangles whose
    rim vertices lie on the circle (the polygon's area is slightly less than πr²)."""
    a = np.linspace(0.0, 2 * np.pi, sections, endpoint=False)
    v = np.vstack([[0.0, 0.0, 0.0], np.column_stack([radius * np.cos(a), radius * np.sin(a),
                                                     np.zeros(sections)])])
    i = np.arange(sections)
    f = np.column_stack([np.zeros(sections, int), 1 + i, 1 + (i + 1) % sections])
    return from_arrays(v, f, material, name)


def transform_matrix(translate: Vec3 = (0.0, 0.0, 0.0), rotate_deg: Vec3 = (0.0, 0.0, 0.0),
                     scale: float | Vec3 = 1.0) -> np.ndarray:
    """4×4 matrix: scale, then rotate about x, y, z (extrinsic, [°]), then translate [m]."""
    s = np.broadcast_to(np.asarray(scale, float), (3,))
    rx, ry, rz = np.radians(np.asarray(rotate_deg, float))
    import trimesh  # here, not at import: trimesh costs ~0.3 s

    r = trimesh.transformations.euler_matrix(rx, ry, rz, axes="sxyz")
    m = r @ np.diag([s[0], s[1], s[2], 1.0])
    m[:3, 3] = translate
    return m


def transformed(mesh: Mesh, matrix: np.ndarray) -> Mesh:
    """The mesh with its vertices mapped by the 4×4 ``matrix``; a mirroring matrix
    (negative determinant) reverses the winding so normals stay outward."""
    m = np.asarray(matrix, float)
    v = mesh.vertices @ m[:3, :3].T + m[:3, 3]
    f = mesh.faces[:, ::-1] if np.linalg.det(m[:3, :3]) < 0 else mesh.faces
    return Mesh(v, f, mesh.face_material, mesh.materials, mesh.face_part, mesh.parts)


def combine(meshes: list[Mesh] | tuple[Mesh, ...]) -> Mesh:
    """One mesh holding every part and material of ``meshes``."""
    vs, fs, fms, fps, mats, parts = [], [], [], [], [], []
    nv = 0
    for m in meshes:
        vs.append(m.vertices)
        fs.append(m.faces + nv)
        fms.append(m.face_material + len(mats))
        fps.append(m.face_part + len(parts))
        mats.extend(m.materials)
        parts.extend(m.parts)
        nv += len(m.vertices)
    if not vs:
        return empty()
    return Mesh(np.vstack(vs), np.vstack(fs), np.concatenate(fms), tuple(mats),
                np.concatenate(fps), tuple(parts))


def empty() -> Mesh:
    return Mesh(np.zeros((0, 3)), np.zeros((0, 3), np.int64), np.zeros(0, np.int64),
                (SurfaceMaterial(),), np.zeros(0, np.int64), ())


@dataclass(frozen=True)
class CleanReport:
    """What :func:`clean_arrays` dropped: faces touching non-finite vertices, degenerate faces
    (zero area or repeated corners), and faces indexing missing vertices."""

    nonfinite: int = 0
    degenerate: int = 0
    bad_index: int = 0

    @property
    def dropped(self) -> int:
        return self.nonfinite + self.degenerate + self.bad_index


def clean_arrays(vertices: np.ndarray, faces: np.ndarray,
                 ) -> tuple[np.ndarray, np.ndarray, CleanReport]:
    """Vertices and the faces that are usable, and a report of what was dropped."""
    v = np.asarray(vertices, float).reshape(-1, 3)
    f = np.asarray(faces, np.int64).reshape(-1, 3)
    bad_index = np.any((f < 0) | (f >= len(v)), axis=1)
    f = f[~bad_index]
    finite_v = np.all(np.isfinite(v), axis=1)
    nonfinite = ~np.all(finite_v[f], axis=1) if len(f) else np.zeros(0, bool)
    f = f[~nonfinite]
    vv = np.where(finite_v[:, None], v, 0.0)
    size = float(np.ptp(vv[finite_v], axis=0).max()) if finite_v.any() else 0.0
    t = vv[f]
    area = 0.5 * np.linalg.norm(np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]), axis=1)
    degenerate = (area <= DEGENERATE_AREA_REL * size * size) | (f[:, 0] == f[:, 1]) | \
        (f[:, 1] == f[:, 2]) | (f[:, 0] == f[:, 2])
    f = f[~degenerate]
    return vv, f, CleanReport(int(nonfinite.sum()), int(degenerate.sum()), int(bad_index.sum()))
