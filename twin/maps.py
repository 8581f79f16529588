"""Calculation grids on surfaces and the illuminance [lx] on them: min, average, max, U0.

Notes
-----
A grid is a rectangle in a plane — corner c, unit in-plane axes u and v, lengths a × b [m] —
divided into n_u × n_v equal cells with one calculation point at each cell's centre,
c + (i + ½)(a/n_u) u + (j + ½)(b/n_v) v (CIE / EN 12464-1 practice). Three ways to place it:

- a *rectangle* given by a corner and two edge vectors;
- a *plane* (a point and a normal) over the part of the set's bounding box it cuts;
- a *face group*: the faces of one set part that face a normal (default: up, else the part's
  largest face) in the plane of the largest of them; points off the faces are masked out.

With no spacing given it follows EN 12464-1:2011 (4.4): p = 0.2 · 5^log10(d) [m] for the
longer side d [m] (p ≤ 10 m), so n = ⌈d/p⌉ cells. The illuminance at the points comes from
:func:`twin.fidelity.predict_at_fidelity` at the chosen level (points as targets facing the
grid's normal). The statistics are over the points on the surface: E_min, E_avg (the mean,
equal to the area average since the cells are equal), E_max, the uniformity U0 = E_min/E_avg
and E_min/E_max.

References
----------
EN 12464-1:2011, Light and lighting — Lighting of work places — Part 1: Indoor work places,
4.4 (uniformity) and annex on grid sizes (formula from ISO/CIE 8995-1 / CIE x005).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from twin.geometry import Mesh
from twin.scene import Scene, Target
from twin.vec import unit

#: faces within this angle [°] of a face group's normal belong to it
GROUP_ANGLE_DEG = 10.0
#: most points per side of a grid (a mistyped spacing must not run for hours)
MAX_POINTS_SIDE = 2000


def default_spacing(d: float) -> float:
    """EN 12464-1 grid spacing p = 0.2 · 5^log10(d) [m] for a side of ``d`` [m], p ≤ 10 m."""
    if d <= 0:
        return 1.0
    return min(10.0, 0.2 * 5.0 ** math.log10(d))


@dataclass(frozen=True, eq=False)
class Grid:
    """Calculation points on a rectangle: ``corner`` [m], unit axes ``u``, ``v`` (in the plane)
    and ``normal``; ``size`` (a, b) [m]; ``shape`` (n_v, n_u); ``points`` (n_v·n_u, 3) [m]
    row-major (v slow, u fast); ``inside`` (n_v·n_u,) the points on the surface."""

    name: str
    corner: np.ndarray
    u: np.ndarray
    v: np.ndarray
    normal: np.ndarray
    size: tuple[float, float]
    shape: tuple[int, int]
    points: np.ndarray
    inside: np.ndarray

    @property
    def spacing(self) -> tuple[float, float]:
        """Cell size along u and v [m]."""
        return self.size[0] / self.shape[1], self.size[1] / self.shape[0]

    @property
    def uv(self) -> tuple[np.ndarray, np.ndarray]:
        """In-plane coordinates [m] of the cell centres along u (n_u,) and v (n_v,)."""
        su, sv = self.spacing
        return (np.arange(self.shape[1]) + 0.5) * su, (np.arange(self.shape[0]) + 0.5) * sv


def _cells(length: float, spacing: float | None, longer: float) -> int:
    p = default_spacing(longer) if spacing is None else float(spacing)
    if not p > 0:
        raise ValueError("spacing must be > 0")
    n = max(1, math.ceil(length / p - 1e-9))
    if n > MAX_POINTS_SIDE:
        raise ValueError(f"spacing {p:g} m gives {n} points along a {length:g} m side "
                         f"(at most {MAX_POINTS_SIDE})")
    return n


def rectangle_grid(name: str, corner, u_edge, v_edge, spacing: float | None = None,
                   normal=None, offset: float = 0.0) -> Grid:
    """A grid on the rectangle corner + s·u_edge + t·v_edge, s, t ∈ [0, 1] [m].

    ``normal`` the direction the points face (default unit(u_edge × v_edge)); ``offset`` [m]
    moves the points along it; ``spacing`` [m] (None: EN 12464-1)."""
    c = np.asarray(corner, float)
    ue, ve = np.asarray(u_edge, float), np.asarray(v_edge, float)
    a, b = float(np.linalg.norm(ue)), float(np.linalg.norm(ve))
    if a <= 0 or b <= 0:
        raise ValueError("rectangle edges must have non-zero length")
    cr = np.cross(ue, ve)
    if np.linalg.norm(cr) <= 1e-12 * a * b:
        raise ValueError("rectangle edges must not be parallel")
    nrm = unit(cr) if normal is None else unit(np.asarray(normal, float))
    return _build(name, c, ue / a, ve / b, nrm, a, b, spacing, offset, None)


def _build(name, c, u, v, nrm, a, b, spacing, offset, inside_fn) -> Grid:
    longer = max(a, b)
    nu, nv = _cells(a, spacing, longer), _cells(b, spacing, longer)
    su, sv = a / nu, b / nv
    gu = (np.arange(nu) + 0.5) * su
    gv = (np.arange(nv) + 0.5) * sv
    uu, vv = np.meshgrid(gu, gv)
    pts = c + uu.reshape(-1, 1) * u + vv.reshape(-1, 1) * v + offset * nrm
    inside = np.ones(len(pts), bool) if inside_fn is None else inside_fn(uu.ravel(), vv.ravel())
    for arr in (pts, inside):
        arr.setflags(write=False)
    return Grid(name, c, u, v, nrm, (a, b), (nv, nu), pts, inside)


def _plane_axes(n: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """In-plane unit axes: world x projected onto the plane (world y if x is normal to it)."""
    for cand in (np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0])):
        p = cand - np.dot(cand, n) * n
        if np.linalg.norm(p) > 1e-6:
            u = unit(p)
            return u, np.cross(n, u)
    raise ValueError("degenerate normal")


def plane_grid(name: str, point, normal, bounds: np.ndarray, spacing: float | None = None,
               margin: float = 0.0, offset: float = 0.0) -> Grid:
    """A grid on the plane through ``point`` [m] of ``normal``, over the rectangle of the plane
    that covers the box ``bounds`` (2, 3) [m] projected onto it, shrunk by ``margin`` [m] on
    every side (EN 12464-1's border zone)."""
    n = unit(np.asarray(normal, float))
    p0 = np.asarray(point, float)
    u, v = _plane_axes(n)
    lo, hi = np.asarray(bounds, float)
    corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1])
                        for z in (lo[2], hi[2])])
    cu, cv = (corners - p0) @ u, (corners - p0) @ v
    u0, u1 = cu.min() + margin, cu.max() - margin
    v0, v1 = cv.min() + margin, cv.max() - margin
    if u1 <= u0 or v1 <= v0:
        raise ValueError("the plane covers nothing of the set (or the margin is too wide)")
    c = p0 + u0 * u + v0 * v
    return _build(name, c, u, v, n, u1 - u0, v1 - v0, spacing, offset, None)


def face_group_grid(name: str, mesh: Mesh, part: str, spacing: float | None = None,
                    normal=None, offset: float = 0.0, inside: bool = False) -> Grid:
    """A grid on the faces of ``part`` that face ``normal`` (default: world up if any face
    does, else the part's largest face) in the plane of the largest of them; points off the
    faces are outside (masked). ``inside``: the part is a room seen from within — take the
    faces whose outward normal points *against* ``normal`` (a box room's floor for the
    default up) and measure facing ``normal``."""
    if part not in mesh.parts:
        raise KeyError(part)
    sel = np.flatnonzero(mesh.face_part == mesh.parts.index(part))
    fn, area = mesh.face_normals[sel], mesh.face_areas[sel]
    if len(sel) == 0 or area.max() <= 0:
        raise ValueError(f"part '{part}' has no faces")
    cos_tol = math.cos(math.radians(GROUP_ANGLE_DEG))
    sgn = -1.0 if inside else 1.0
    fn = sgn * fn  # the normals of the sides to measure on
    if normal is None:
        up = fn @ np.array([0.0, 0.0, 1.0]) >= cos_tol
        n = np.array([0.0, 0.0, 1.0]) if up.any() else fn[np.argmax(area)]
    else:
        n = unit(np.asarray(normal, float))
    facing = fn @ n >= cos_tol
    if not facing.any():
        raise ValueError(f"no face of part '{part}' faces {tuple(np.round(n, 3))}"
                         + (" from inside" if inside else ""))
    tri = mesh.triangles[sel[facing]]
    a_f = area[facing]
    # the plane of the largest face; its coplanar neighbours
    big = np.argmax(a_f)
    p0 = tri[big, 0]
    size = float(np.linalg.norm(np.ptp(tri.reshape(-1, 3), axis=0))) or 1.0
    dist = np.abs((tri.mean(axis=1) - p0) @ n)
    tri = tri[dist <= 1e-6 * size]
    u, v = _plane_axes(n)
    tu, tv = (tri - p0) @ u, (tri - p0) @ v  # (F, 3) each
    u0, v0 = tu.min(), tv.min()
    c = p0 + u0 * u + v0 * v
    a, b = tu.max() - u0, tv.max() - v0

    def inside_fn(gu: np.ndarray, gv: np.ndarray) -> np.ndarray:
        return _in_triangles(gu + u0, gv + v0, tu, tv)

    return _build(name, c, u, v, n, float(a), float(b), spacing, offset, inside_fn)


def _in_triangles(pu: np.ndarray, pv: np.ndarray, tu: np.ndarray, tv: np.ndarray,
                  ) -> np.ndarray:
    """(N,) True where a 2D point lies in any of the triangles (F, 3) (edges included)."""
    out = np.zeros(len(pu), bool)
    step = max(1, (1 << 20) // max(1, len(tu)))
    for s in range(0, len(pu), step):
        x, y = pu[s:s + step, None], pv[s:s + step, None]
        ax, ay, bx, by, cx, cy = tu[:, 0], tv[:, 0], tu[:, 1], tv[:, 1], tu[:, 2], tv[:, 2]
        d1 = (x - bx) * (ay - by) - (ax - bx) * (y - by)
        d2 = (x - cx) * (by - cy) - (bx - cx) * (y - cy)
        d3 = (x - ax) * (cy - ay) - (cx - ax) * (y - ay)
        tol = 1e-12 * (np.abs(ax - bx) + np.abs(ay - by) + 1.0) ** 2
        neg = (d1 < -tol) | (d2 < -tol) | (d3 < -tol)
        pos = (d1 > tol) | (d2 > tol) | (d3 > tol)
        out[s:s + step] = np.any(~(neg & pos), axis=1)
    return out


@dataclass(frozen=True, eq=False)
class MapResult:
    """The illuminance on a grid: ``lux`` (N,) [lx], ``rgb`` (N, 3) [lx], ``lux_err`` (N,)
    standard errors [lx] of sampled levels (0 otherwise); NaN at points off the surface;
    ``fidelity`` the level used and ``explanation`` what was modelled."""

    grid: Grid
    lux: np.ndarray
    rgb: np.ndarray
    lux_err: np.ndarray
    fidelity: str = "direct"
    explanation: tuple[str, ...] = ()
    stats: dict = field(default_factory=dict)

    @property
    def lux_2d(self) -> np.ndarray:
        """(n_v, n_u) [lx], NaN off the surface."""
        return self.lux.reshape(self.grid.shape)


def grid_stats(lux: np.ndarray) -> dict:
    """E_min, E_avg, E_max [lx], U0 = E_min/E_avg and Ud = E_min/E_max [1] of the finite
    values of ``lux``, and their count ``n``. U0 and Ud are 0 for an unlit grid."""
    e = np.asarray(lux, float)
    e = e[np.isfinite(e)]
    if len(e) == 0:
        raise ValueError("no calculation point lies on the surface")
    mn, avg, mx = float(e.min()), float(e.mean()), float(e.max())
    return {"n": int(len(e)), "e_min": mn, "e_avg": avg, "e_max": mx,
            "u0": mn / avg if avg > 0 else 0.0, "ud": mn / mx if mx > 0 else 0.0}


@dataclass(frozen=True, eq=False)
class MapJob:
    """What every chunk of a map shares: the ``scene``'s lamps and ambient, the set
    ``geometry``, the fidelity ``level`` and its sampling choices, the points' ``normal``
    and the ``population`` of points in the whole map (:func:`predict_chunk`)."""

    scene: Scene
    geometry: object
    level: str
    normal: tuple[float, float, float]
    population: int
    samples: int = 64
    bounces: int | None = None
    tolerance: float | None = None
    seed: int = 0
    caster: str = "auto"


@dataclass(frozen=True, eq=False)
class ChunkResult:
    """The illuminance at a chunk's points: ``lux``, ``lux_err`` (n,) and ``rgb`` (n, 3)
    [lx], the ``fidelity`` used and the ``explanation``."""

    lux: np.ndarray
    rgb: np.ndarray
    lux_err: np.ndarray
    fidelity: str
    explanation: tuple[str, ...]


def predict_chunk(job: MapJob, points: np.ndarray, keys: np.ndarray) -> ChunkResult:
    """The illuminance at ``points`` (n, 3) [m], the map's points ``keys`` (n,): a pure
    function of its arguments (each point's random numbers come from ``job.seed`` and its
    key, :mod:`twin.streams`), so any split of a map into chunks, run anywhere and re-run,
    gives the same numbers."""
    from twin.fidelity import predict_at_fidelity

    targets = tuple(Target(name=f"p{int(i)}", position=tuple(map(float, x)), normal=job.normal)
                    for i, x in zip(keys, points, strict=True))
    sub = Scene(lamps=job.scene.lamps, targets=targets, ambient_lux=job.scene.ambient_lux,
                ambient_color=job.scene.ambient_color)
    pred = predict_at_fidelity(sub, job.geometry, job.level, samples=job.samples,
                               bounces=job.bounces, tolerance=job.tolerance, seed=job.seed,
                               caster=job.caster, keys=keys, population=job.population)
    return ChunkResult(np.asarray(pred.lux), np.asarray(pred.rgb), np.asarray(pred.lux_err),
                       pred.fidelity, tuple(pred.explanation))


def chunks_of(idx: np.ndarray, chunk: int) -> list[np.ndarray]:
    """The map's point indices ``idx`` in consecutive chunks of at most ``chunk`` points."""
    c = max(1, int(chunk))
    return [idx[a:a + c] for a in range(0, len(idx), c)]


def run_in_process(job: MapJob, points: np.ndarray, parts: list[np.ndarray], progress=None):
    """The chunks ``parts`` (point indices) of ``job`` one after the other in this process,
    yielding (indices, ChunkResult); ``progress(done, total)`` in points after each."""
    total, done = sum(len(p) for p in parts), 0
    for part in parts:
        res = predict_chunk(job, points[part], part)
        done += len(part)
        if progress is not None:
            progress(done, total)
        yield part, res


def grid_illuminance(scene: Scene, grid: Grid, geometry=None, level: str = "direct",
                     samples: int = 64, bounces: int | None = None, seed: int = 0,
                     caster: str = "auto", progress=None, chunk: int = 2048,
                     tolerance: float | None = None, runner=None) -> MapResult:
    """The illuminance [lx] of ``scene``'s lamps (and ambient) at the grid's points on the
    surface, at a fidelity ``level`` (with ``tolerance`` ε [1]: the chooser's) among the set
    ``geometry`` (Mesh or SetGeometry).

    The points go through :func:`predict_chunk` in chunks of ``chunk``, by ``runner(job,
    points, parts, progress)`` (default :func:`run_in_process`; on Dask
    :func:`twin.cluster.dask_runner`), ``progress(done, total)`` called as points finish.
    Every point's random numbers come from ``seed`` and its index in the grid: the result
    does not depend on ``chunk``, the threads or the workers."""
    idx = np.flatnonzero(grid.inside)
    job = MapJob(scene, geometry, level, tuple(float(x) for x in grid.normal), len(idx),
                 samples, bounces, tolerance, seed, caster)
    n = len(grid.points)
    lux = np.full(n, np.nan)
    rgb = np.full((n, 3), np.nan)
    err = np.full(n, np.nan)
    fidelity, why = level, ()
    run = runner or run_in_process
    for part, res in run(job, np.asarray(grid.points), chunks_of(idx, chunk), progress):
        lux[part], rgb[part], err[part] = res.lux, res.rgb, res.lux_err
        if not why or _rank(res.fidelity) > _rank(fidelity):  # the highest level any chunk used
            fidelity, why = res.fidelity, res.explanation
    return MapResult(grid, lux, rgb, err, fidelity, why, grid_stats(lux))


def _rank(level: str) -> int:
    from twin.fidelity import LEVELS

    return LEVELS.index(level) if level in LEVELS else -1
