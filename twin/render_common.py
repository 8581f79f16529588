"""What both paths of the renderer (:mod:`twin.render`) share: the fidelity levels and ray
limits, the per-set tables kept between renders (casters, corner normals), the layers kept for
the bounce pass, and the continuation of rays through glass and gels (Snell, total internal
reflection, the k_t weights)."""

from __future__ import annotations

import math
import threading
import weakref
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from twin.geometry import Mesh
from twin.reflect import refract

if TYPE_CHECKING:
    from twin.render import _Context


LEVELS = ("direct", "shadows", "soft", "bounce")
#: per-face flags of the compiled path (shade.c F_*) and per-hit flags (H_*)
F_SMOOTH, F_TWO, F_CLEAR, F_SHINY, H_FRONT, H_OK = 1, 2, 4, 8, 16, 32
#: transparent surfaces followed per camera ray
MAX_DEPTH = 8
#: a ray whose remaining weight is below this stops [1]
WEIGHT_CUTOFF = 1e-4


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


def _split_grey(vis: np.ndarray, rows: np.ndarray) -> tuple[np.ndarray, tuple | None]:
    """RGB visibilities ``vis`` (m, 3) [1] of pairs ``rows`` as (m,) where the channels
    agree (0 elsewhere) and (rows, vis) of the others (None: all agree)."""
    same = (vis[:, 0] == vis[:, 1]) & (vis[:, 1] == vis[:, 2])
    if same.all():
        return vis[:, 0].copy(), None
    c = np.flatnonzero(~same)
    return np.where(same, vis[:, 0], 0.0), (rows[c], vis[c])
