"""What both paths of the renderer share while tracing: the one interface they implement
(:class:`Tracer`), what tracing gives (:class:`Traced`, the :class:`Layer` kept for the bounce
pass, the :class:`Onward` rays), and the continuation of rays through glass and gels (Snell,
total internal reflection, the k_t weights)."""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, field

import numpy as np

from twin.reflect import refract
from twin.render.context import Context

#: per-face flags of the compiled path (shade.c F_*) and per-hit flags (H_*)
F_SMOOTH, F_TWO, F_CLEAR, F_SHINY, H_FRONT, H_OK = 1, 2, 4, 8, 16, 32
#: transparent surfaces followed per camera ray
MAX_DEPTH = 8
#: a ray whose remaining weight is below this stops [1]
WEIGHT_CUTOFF = 1e-4


@dataclass
class Layer:
    """Surfaces met by a chunk's rays: ray index, hit point, viewer-side normal, the
    weight ⊙ ρ that multiplies light arriving there, depth (first layer only)."""

    ray: np.ndarray
    x: np.ndarray
    n: np.ndarray
    w_rho: np.ndarray
    depth: np.ndarray
    first: np.ndarray


def continued(ctx: Context, go: np.ndarray, r: np.ndarray, face: np.ndarray, x: np.ndarray,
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


def scatter_add(a: np.ndarray, rows: np.ndarray, v: np.ndarray) -> None:
    """a[rows] += v for unique ``rows`` of (N, 3) arrays, column by column: numpy holds the
    GIL through 2-D fancy assignment but not through 1-D, and the tiles run on threads."""
    for k in range(a.shape[1]):
        col = a[:, k]
        col[rows] += v[:, k]


def scatter_set(a: np.ndarray, rows: np.ndarray, v: np.ndarray) -> None:
    """a[rows] = v, column by column (see :func:`scatter_add`)."""
    for k in range(a.shape[1]):
        a[:, k][rows] = v[:, k]


def split_grey(vis: np.ndarray, rows: np.ndarray) -> tuple[np.ndarray, tuple | None]:
    """RGB visibilities ``vis`` (m, 3) [1] of pairs ``rows`` as (m,) where the channels
    agree (0 elsewhere) and (rows, vis) of the others (None: all agree)."""
    same = (vis[:, 0] == vis[:, 1]) & (vis[:, 1] == vis[:, 2])
    if same.all():
        return vis[:, 0].copy(), None
    c = np.flatnonzero(~same)
    return np.where(same, vis[:, 0], 0.0), (rows[c], vis[c])


def new_counts() -> dict[str, int]:
    """Ray counts by kind, all 0."""
    return {"camera": 0, "transmitted": 0, "shadow": 0}


@dataclass
class Onward:
    """Rays that go on past transmissive surfaces: their pixel ``rows`` (n,), origins ``o``
    and directions ``d`` (n, 3) [m, 1], and RGB ``weight`` (n, 3) [1]."""

    rows: np.ndarray
    o: np.ndarray
    d: np.ndarray
    weight: np.ndarray

    @staticmethod
    def joined(parts: list[Onward]) -> Onward:
        """One batch of several, in pixel order of their first rows."""
        parts = sorted(parts, key=lambda g: g.rows[0])
        return Onward(*(np.concatenate([getattr(g, k) for g in parts])
                        for k in ("rows", "o", "d", "weight")))


@dataclass
class Traced:
    """What tracing a batch of rays gave: ray ``counts`` by kind, the ``layers`` kept for
    the bounce pass, and the rays that go on (``onward``, None: none)."""

    counts: dict[str, int] = field(default_factory=new_counts)
    layers: list[Layer] = field(default_factory=list)
    onward: Onward | None = None


class Tracer(ABC):
    """One path of the renderer: it traces the camera's rays and the rays that go on through
    glass and gels, shading every surface met into the image. The compiled passes
    (:mod:`twin.render.native_path`) and the numpy reference (:mod:`twin.render.numpy_path`)
    implement it; :func:`twin.render.preview.render` drives either.

    ``out`` (N, 3) is the image's luminance [cd/m²] by ray row, ``depth`` (N,) the distance
    [m] to each camera ray's first surface (inf: none); ``ctx`` the render's
    :class:`twin.render.context.Context`; ``name`` is one of
    :data:`twin.render.options.PATHS`, ``chunk`` the camera rays per work item, and
    ``guided`` whether the items shrink toward the end so that threads finish together."""

    ctx: Context
    name: str
    chunk: int
    guided: bool

    @abstractmethod
    def new_depth(self, n: int) -> np.ndarray:
        """The depth array [m] of n camera rays, as :meth:`camera` expects it."""

    @abstractmethod
    def camera(self, a: int, b: int, out: np.ndarray, depth: np.ndarray) -> Traced:
        """Trace and shade the camera rays a..b (row-major pixels of the camera). The rays
        that go on past transmissive surfaces come back as ``onward`` for :meth:`onward`,
        or None where the path followed them itself."""

    @abstractmethod
    def onward(self, rays: Onward, out: np.ndarray, depth: np.ndarray) -> Traced:
        """Trace and shade rays that go on past the camera rays' first surfaces."""
