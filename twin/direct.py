"""Illuminance [lx] at targets from many Warn lamps, vectorised over targets × lamps.

Notes
-----
From a lamp at distance d in direction L (target → lamp, unit), on a surface of unit
normal N:

    E = I0 · output · cos^c γ · max(N·L, 0) · f(d) · cone · flaps · doors

with γ the angle between the aim and the lamp → target direction, f(d) = 1/(d² + r²)
(physical inverse square, regularised by the lamp radius r) or the Hearn–Baker
min(1, 1/(a0 + a1 d + a2 d²)). Illuminance is summed over lamps, plus the ambient term.
Colour: each lamp's RGB tint is divided by its luminance Y = 0.2126 R + 0.7152 G + 0.0722 B
(Rec. 709), so ``intensity_cd`` stays the luminous intensity and lux = Y(rgb).

The work is done in chunks of targets (cache-sized), on the shared worker threads of
:mod:`twin.executor` (numpy and the C kernel release the GIL); each lamp feature
(concentration, cone, flaps, doors, attenuation) is computed only for the lamps that have it.

Two kernels compute a chunk, with the same semantics: the compiled one (twin/_native/warn.c
over the per-pair model of twin/_native/warn_kernel.h: one fused pass per target–lamp pair,
targets outer, lamps inner, cheap culls first, feature flags per lamp in
``LampPack.packed``) when it was built, else the multi-pass numpy one (:func:`_numpy_kernel`,
the reference path; ``LAMPRIG_NATIVE=off`` forces it). benchmarks/illuminance.py measures
both against the same floor; tests/twin runs every test on both.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from twin import executor, native
from twin import lamp as warn
from twin.scene import Lamp, Scene, Target
from twin.vec import lamp_frame, unit

#: Rec. 709 luminance weights of linear RGB
LUMA = np.array([0.2126, 0.7152, 0.0722])
#: squared distances [m²] below this are floored (a target at a point lamp stays finite)
D2_FLOOR = 1e-24
#: [m] while every offset component is below this, dx² + dy² + dz² cannot overflow
#: (√(DBL_MAX / 3)); a chunk beyond it takes the scale-aware form of :func:`squared_distance`
D_SAFE = float(np.sqrt(np.finfo(float).max / 3.0))
#: [m] the largest distance whose square is finite (with a margin for rounding)
D_FINITE = 0.999 * float(np.sqrt(np.finfo(float).max))
#: lamp–target pairs per chunk: keeps the (chunk × lamps) temporaries near the cache while
#: each numpy call still works on enough elements to hide its overhead
CHUNK_PAIRS = 4096 * 24
#: targets per chunk for a rig of 24 lamps (the benchmark's)
CHUNK = CHUNK_PAIRS // 24

#: columns of LampPack.packed, the lamp rows of the C kernel (twin/_native/warn_kernel.h)
PACKED_COLUMNS = ("pos", 3), ("fx", 3), ("fy", 3), ("fz", 3), ("i0", 1), ("c", 1), \
    ("cone_cos", 1), ("cone", 1), ("cone_soft", 1), ("cone_in", 1), ("flaps", 6), \
    ("flap_soft", 1), ("doors", 4), ("door_soft", 1), ("door_tan", 8), ("atten", 3), \
    ("r2", 1), ("flags", 1), ("table", 1)
PACKED_K = sum(k for _, k in PACKED_COLUMNS)
#: feature bits of the packed flags column (TWIN_WARN_* in warn_kernel.h)
FLAG_WARN, FLAG_CONE, FLAG_SOFT_CONE, FLAG_FLAPS, FLAG_FLAPS_Z, FLAG_SOFT_FLAPS, FLAG_DOORS, \
    FLAG_DOOR_TAN, FLAG_SOFT_DOORS, FLAG_HB, FLAG_TABLE, FLAG_FRONT = (1 << k for k in range(12))


def _load_native():
    """The compiled Warn kernel, or None (numpy); a build whose row layout is not this
    module's is stale (twin/native.py: an error under LAMPRIG_NATIVE=require, numpy and a
    warning otherwise)."""
    return native.load("warn", packed_k=PACKED_K)


#: the C kernel (twin/_native/warn.c) or None for the numpy kernel (tests set it to None)
_C = _load_native()


def luminance(rgb: np.ndarray) -> np.ndarray:
    """Photometric value [lx or cd/m²] of linear RGB (last axis).

    Written out per channel, not as a matrix product: BLAS picks its kernel by the array's
    size, so ``x @ LUMA`` of a row can differ in the last bit between a batch of one and a
    batch of many; this does not (a map's numbers must not depend on its chunks)."""
    x = np.asarray(rgb, float)
    return x[..., 0] * LUMA[0] + x[..., 1] * LUMA[1] + x[..., 2] * LUMA[2]


@dataclass(frozen=True)
class LampPack:
    """The lamps of a scene as arrays (L lamps), built once per evaluation."""

    pos: np.ndarray  # (L, 3) [m]
    frame: np.ndarray  # (L, 3, 3) rows x, y, z
    i0: np.ndarray  # (L,) [cd] at full output
    output: np.ndarray  # (L,) relative output at the current level [1]
    rgb: np.ndarray  # (L, 3) colour with unit luminance
    c: np.ndarray
    cone_cos: np.ndarray
    cone: np.ndarray
    cone_soft: np.ndarray
    flap_soft: np.ndarray
    door_soft: np.ndarray
    atten: np.ndarray  # (L, 3), NaN row for the physical law
    r2: np.ndarray
    pos_c: np.ndarray  # (3, L) positions by component [m]
    fz: np.ndarray  # (3, L) lamp +z (aim) by component
    fx: np.ndarray  # (3, L) lamp +x in world coordinates, by component
    fy: np.ndarray  # (3, L) lamp +y
    door_tan: np.ndarray | None  # (8, L) door_tangents, None if a door opens past 90°
    flaps_t: np.ndarray  # (6, L) flap limits [m] by component
    doors_t: np.ndarray  # (4, L) door limits [rad] by component
    z_min: np.ndarray  # (L,) 0 for c > 0 or a forward table (nothing behind), else -inf
    is_hb: np.ndarray  # (L,) bool: Hearn–Baker attenuation
    has_flaps: np.ndarray  # (L,) bool
    has_doors: np.ndarray  # (L,) bool
    # whether any lamp has a feature: a feature no lamp has costs no work
    any_warn: bool  # a concentration c > 0
    any_front: bool  # a lamp that emits nothing behind it (c > 0, or a forward table)
    tables: tuple  # (L,) each lamp's PhotometricTable or None
    any_table: bool
    any_cone: bool
    any_soft_cone: bool
    any_hb: bool  # Hearn–Baker attenuation
    #: (L + extra, PACKED_K) C-contiguous rows of the C kernel's lamp parameters
    #: (PACKED_COLUMNS); the rows past L hold the lamps' tables (column "table" their offset)
    packed: np.ndarray

    @property
    def n(self) -> int:
        return len(self.i0)


def pack_lamps(lamps: tuple[Lamp, ...] | list[Lamp]) -> LampPack:
    """Arrays of the lamps' parameters, and which features any lamp has."""
    n = len(lamps)
    f64 = np.float64
    pos = np.array([lp.position for lp in lamps], f64).reshape(n, 3)
    frame = (lamp_frame(np.array([lp.aim for lp in lamps], f64).reshape(n, 3),
                        np.array([lp.up for lp in lamps], f64).reshape(n, 3))
             if n else np.zeros((0, 3, 3)))
    color = np.array([lp.color for lp in lamps], f64).reshape(n, 3)
    y = color @ LUMA
    rgb = color / np.where(y > 0, y, 1.0)[:, None]
    tables = tuple(lp.photometry for lp in lamps)
    has_table = np.array([t is not None for t in tables], bool)
    c = np.array([0.0 if lp.photometry is not None else lp.concentration for lp in lamps], float)
    front = (c > 0) | np.array([t is not None and t.forward_only() for t in tables], bool)
    cone = np.array([np.pi if lp.cone is None else lp.cone for lp in lamps], float)
    cone_soft = np.array([lp.cone_soft if lp.cone is not None else 0.0 for lp in lamps], float)
    inf = np.inf
    flaps = np.array([lp.flaps.limits() if lp.flaps else (-inf, inf) * 3 for lp in lamps],
                     f64).reshape(n, 6)
    flap_soft = np.array([lp.flaps.soft_m if lp.flaps else 0.0 for lp in lamps], float)
    doors = np.array([lp.doors.limits() if lp.doors else (-np.pi, np.pi) * 2 for lp in lamps],
                     f64).reshape(n, 4)
    door_soft = np.array([lp.doors.soft if lp.doors else 0.0 for lp in lamps], float)
    atten = np.array([lp.attenuation if lp.attenuation else (np.nan,) * 3 for lp in lamps],
                     f64).reshape(n, 3)
    has_cone = np.array([lp.cone is not None and lp.cone < np.pi for lp in lamps], bool)
    # a feature cuts unless every limit is open: flaps' x/y at ∓inf (z is tested only with
    # a finite z limit, as lamp.flap_factor does), doors at ∓π (lamp.open_doors)
    has_flaps = ((flaps[:, 0:4:2] > -inf) | (flaps[:, 1:4:2] < inf)).any(axis=1) \
        | np.isfinite(flaps[:, 4:6]).any(axis=1)
    has_doors = ((doors[:, 0::2] > -np.pi) | (doors[:, 1::2] < np.pi)).any(axis=1)
    hb = ~np.isnan(atten[:, 0])
    i0 = np.array([lp.intensity_cd for lp in lamps], f64) * _tilt_multipliers(lamps)
    r2 = np.array([lp.radius_m for lp in lamps], f64) ** 2
    packed = _packed(pos, frame, i0, c, cone, cone_soft, flaps, flap_soft, doors, door_soft,
                     atten, r2, has_cone, has_flaps, has_doors, hb, front)
    packed = _with_tables(packed, tables)
    return LampPack(
        pos=pos, frame=frame,
        i0=i0,
        output=np.array([lp.output for lp in lamps], f64),
        rgb=rgb, c=c, cone_cos=np.cos(cone), cone=cone, cone_soft=cone_soft,
        flap_soft=flap_soft, door_soft=door_soft, atten=atten,
        r2=r2,
        pos_c=np.ascontiguousarray(pos.T), fz=np.ascontiguousarray(frame[:, 2, :].T),
        fx=np.ascontiguousarray(frame[:, 0, :].T), fy=np.ascontiguousarray(frame[:, 1, :].T),
        door_tan=_door_tan(doors, door_soft, has_doors),
        flaps_t=np.ascontiguousarray(flaps.T), doors_t=np.ascontiguousarray(doors.T),
        z_min=np.where(front, 0.0, -np.inf), is_hb=hb,
        has_flaps=has_flaps, has_doors=has_doors,
        any_warn=bool(np.any(c > 0)), any_front=bool(front.any()), tables=tables,
        any_table=bool(has_table.any()), any_cone=bool(has_cone.any()),
        any_soft_cone=bool(np.any(cone_soft > 0)), any_hb=bool(hb.any()),
        packed=packed,
    )


def _tilt_multipliers(lamps) -> np.ndarray:
    """Each lamp's IES tilt factor [1] at the aim it has now (1 without tilt data)."""
    if all(lp.tilt_factors is None for lp in lamps):
        return np.ones(len(lamps))
    from twin.photometry.tilt import tilt_multiplier

    return np.array([tilt_multiplier(lp.tilt_factors, lp.aim) for lp in lamps], float)


def _packed(pos, frame, i0, c, cone, cone_soft, flaps, flap_soft, doors, door_soft, atten,
            r2, has_cone, has_flaps, has_doors, hb, front) -> np.ndarray:
    """The lamps' rows for the C kernel, (L, PACKED_K), with each lamp's feature flags: the
    tangent test for doors is chosen per lamp (every limit inside ±90°)."""
    n = len(i0)
    tan_ok = has_doors & np.all(np.abs(doors) < 0.5 * np.pi, axis=1)
    door_tan = np.zeros((n, 8))
    if tan_ok.any():
        door_tan[tan_ok] = warn.door_tangents(doors[tan_ok], door_soft[tan_ok])
    flags = ((c > 0) * FLAG_WARN | has_cone * FLAG_CONE
             | (cone_soft > 0) * FLAG_SOFT_CONE
             | has_flaps * FLAG_FLAPS | np.isfinite(flaps[:, 4:6]).any(axis=1) * FLAG_FLAPS_Z
             | (has_flaps & (flap_soft > 0)) * FLAG_SOFT_FLAPS
             | has_doors * FLAG_DOORS | tan_ok * FLAG_DOOR_TAN
             | (has_doors & (door_soft > 0)) * FLAG_SOFT_DOORS | hb * FLAG_HB
             | (front & ~(c > 0)) * FLAG_FRONT)
    cols = {"pos": pos, "fx": frame[:, 0], "fy": frame[:, 1], "fz": frame[:, 2], "i0": i0,
            "c": c, "cone_cos": np.cos(cone), "cone": cone, "cone_soft": cone_soft,
            "cone_in": np.cos(np.maximum(cone - cone_soft, 0.0)), "flaps": flaps,
            "flap_soft": flap_soft, "doors": warn.open_doors(doors), "door_soft": door_soft,
            "door_tan": door_tan, "atten": atten, "r2": r2, "flags": flags,
            "table": np.full(n, -1.0)}
    out = np.empty((n, PACKED_K))
    k = 0
    for name, width in PACKED_COLUMNS:
        out[:, k:k + width] = np.asarray(cols[name], np.float64).reshape(n, width)
        k += width
    return out


def _with_tables(rows: np.ndarray, tables: tuple) -> np.ndarray:
    """The lamp rows with each table lamp's packed table (twin/_native/table_kernel.h)
    appended as further rows, its offset in the "table" column and FLAG_TABLE set. A table
    shared by several lamps is stored once."""
    if not any(t is not None for t in tables):
        return rows
    from twin.photometry.table import pack_table

    col = dict(_columns())
    k_tab, k_flags = col["table"], col["flags"]
    blocks, at, seen = [], rows.size, {}
    rows = rows.copy()
    for i, t in enumerate(tables):
        if t is None:
            continue
        if id(t) not in seen:
            block = pack_table(t)
            seen[id(t)] = at
            blocks.append(block)
            at += len(block)
        rows[i, k_tab] = seen[id(t)]
        rows[i, k_flags] += FLAG_TABLE
    flat = np.concatenate([rows.ravel(), *blocks])
    pad = (-len(flat)) % PACKED_K
    return np.ascontiguousarray(np.concatenate([flat, np.zeros(pad)]).reshape(-1, PACKED_K))


def _columns() -> list[tuple[str, int]]:
    """(name, first column) of PACKED_COLUMNS."""
    out, k = [], 0
    for name, width in PACKED_COLUMNS:
        out.append((name, k))
        k += width
    return out


def _door_tan(doors: np.ndarray, soft: np.ndarray, has: np.ndarray) -> np.ndarray | None:
    """Door tangents per lamp (rows of lamps without doors unused), or None when a door lamp
    has a limit past ±90°."""
    tan = warn.door_tangents(doors[has], soft[has])
    if tan is None:
        return None
    out = np.zeros((8, len(doors)))
    out[:, has] = tan.T
    return out


def unit_contributions(points: np.ndarray, normals: np.ndarray | None, pack: LampPack,
                       ) -> np.ndarray:
    """Illuminance [lx] per unit output of each lamp: (T, L) for T points.

    ``points`` (T, 3) [m]; ``normals`` (T, 3) unit vectors, or None for normal incidence
    (the illuminance on a surface facing the lamp, E⊥ = I f(d)).
    """
    out = np.zeros((len(points), pack.n))

    def store(s: int, e: int, block: np.ndarray) -> None:
        out[s:e] = block

    _over_chunks(points, normals, pack, store)
    return out


def illuminance(points: np.ndarray, normals: np.ndarray | None, pack: LampPack,
                weights: np.ndarray | None = None) -> np.ndarray:
    """Total illuminance [lx] at T points from all lamps at their outputs, (T,), without
    holding the (T, L) matrix: for maps and renders of many points. ``weights`` (L,) or
    (L, k) replace the lamps' outputs (e.g. RGB per lamp, giving (T, k))."""
    w = pack.output if weights is None else np.asarray(weights, float)
    out = np.zeros((len(points),) + w.shape[1:])

    def store(s: int, e: int, block: np.ndarray) -> None:
        out[s:e] = block @ w

    _over_chunks(points, normals, pack, store)
    return out


def _over_chunks(points: np.ndarray, normals: np.ndarray | None, pack: LampPack,
                 store) -> None:
    """Run the kernel over cache-sized chunks of points on the shared threads (numpy
    releases the GIL), handing each (chunk, L) block to ``store(start, end, block)``."""
    p = np.asarray(points, float)
    n_t = len(p)
    if n_t == 0 or pack.n == 0:
        return
    nrm = None if normals is None else np.asarray(normals, float)
    step = int(np.clip(CHUNK_PAIRS // pack.n, 256, 65536))
    starts = range(0, n_t, step)

    def work(s: int) -> None:
        e = min(s + step, n_t)
        store(s, e, _kernel(p[s:e], None if nrm is None else nrm[s:e], pack))

    # a caller already on a worker thread (the renderer's chunks, the planner's lamps) keeps
    # the cores busy itself: its chunks run inline there (twin.executor)
    for _ in executor.map_ordered(work, starts):
        pass


def _kernel(p: np.ndarray, nrm: np.ndarray | None, pk: LampPack) -> np.ndarray:
    """(t, L) illuminance per unit output for one chunk of targets: the C kernel (one fused
    pass per pair, twin/_native/warn_kernel.h) when it was built, else :func:`_numpy_kernel`
    (the reference path; same semantics)."""
    if _C is None:
        return _numpy_kernel(p, nrm, pk)
    p = np.ascontiguousarray(p, np.float64)
    if p.ndim != 2 or p.shape[1] != 3:
        raise ValueError(f"points must be (T, 3), got {p.shape}")
    if nrm is not None:
        nrm = np.ascontiguousarray(nrm, np.float64)
        if nrm.shape != p.shape:
            raise ValueError(f"normals must be (T, 3) like the points, got {nrm.shape}")
    out = np.empty((len(p), pk.n))
    _C.unit(p, nrm, pk.packed, out, len(p), pk.n)
    return out


def squared_distance(dx: np.ndarray, dy: np.ndarray, dz: np.ndarray) -> np.ndarray:
    """|d|² [m²] of lamp → target offsets [m], without overflow at any scale.

    Notes
    -----
    While every component is below ``D_SAFE`` it is dx² + dy² + dz², as the C kernel forms it
    (bit for bit). Beyond, per pair: s = max |component|, q = Σ (component / s)² ∈ [1, 3],
    |d| = s √q; |d|² = s² q where |d| < ``D_FINITE`` (≈ 1.3e154 m), else +inf — the true
    square is past the float range there, and every factor of the kernel then sends the
    pair's light to 0 (E ≤ I / 1.8e308: below the smallest float for any sane I), as the
    C kernel's IEEE products do, but without numpy's overflow warning.
    """
    if max(float(np.abs(a).max(initial=0.0)) for a in (dx, dy, dz)) <= D_SAFE:
        return dx * dx + dy * dy + dz * dz
    ax, ay, az = np.broadcast_arrays(np.abs(dx), np.abs(dy), np.abs(dz))
    s = np.maximum(np.maximum(ax, ay), az)
    scale = np.where(s > 0.0, s, 1.0)
    q = (ax / scale) ** 2 + (ay / scale) ** 2 + (az / scale) ** 2
    out = np.full(s.shape, np.inf)
    fin = s * np.sqrt(q) < D_FINITE
    out[fin] = s[fin] * s[fin] * q[fin]
    return out


def _numpy_kernel(p: np.ndarray, nrm: np.ndarray | None, pk: LampPack) -> np.ndarray:
    """(t, L) illuminance per unit output for one chunk of targets, in numpy.

    Cheap dense tests over all pairs (surface facing the lamp, in front of a lamp with c > 0,
    inside its cone) cull the pairs a lamp cannot reach; the costly terms (cos^c, doors,
    flaps, soft edges, attenuation) are then evaluated on the surviving pairs only, each
    only for the lamps that have it."""
    # contiguous components: broadcasting over strided views costs twice as much
    px, py, pz = (np.ascontiguousarray(p[:, k])[:, None] for k in range(3))
    dx = px - pk.pos_c[0]
    dy = py - pk.pos_c[1]
    dz = pz - pk.pos_c[2]
    d2 = squared_distance(dx, dy, dz)
    if d2.min(initial=np.inf) < D2_FLOOR:  # coincident with a lamp: look along its aim
        near = d2 < D2_FLOOR
        aim = pk.frame[:, 2, :] * np.sqrt(D2_FLOOR)
        dx = np.where(near, aim[:, 0], dx)
        dy = np.where(near, aim[:, 1], dy)
        dz = np.where(near, aim[:, 2], dz)
        d2 = np.maximum(d2, D2_FLOOR)
    fz = pk.fz
    z = dx * fz[0] + dy * fz[1] + dz * fz[2]  # distance along the aim [m]
    facing = None
    if nrm is not None:  # the surface faces the lamp: N·(lamp − p) > 0
        nx, ny, nz = (np.ascontiguousarray(nrm[:, k])[:, None] for k in range(3))
        facing = nx * dx + ny * dy + nz * dz
        keep = facing < 0.0
    else:
        keep = np.ones(d2.shape, bool)
    if pk.any_front:  # c > 0 (or a forward table) emits nothing behind the lamp
        keep &= z > pk.z_min
    if pk.any_cone:  # inside the cone: z ≥ d cos δ
        keep &= z >= np.sqrt(d2) * pk.cone_cos
    e = np.zeros(d2.shape)
    flat = np.flatnonzero(keep)
    if len(flat):
        e.ravel()[flat] = _pair_terms(pk, flat, flat % pk.n, dx, dy, dz, d2, z, facing)
    return e


def _pair_terms(pk: LampPack, flat: np.ndarray, li: np.ndarray, dx: np.ndarray,
                dy: np.ndarray, dz: np.ndarray, d2: np.ndarray, z: np.ndarray,
                facing: np.ndarray | None) -> np.ndarray:
    """Illuminance per unit output of the surviving pairs: ``flat`` indices into the
    (targets × lamps) arrays, ``li`` their lamps."""
    r2 = np.take(d2, flat)
    inv_d = 1.0 / np.sqrt(r2)
    val = pk.i0[li] if facing is None else \
        pk.i0[li] * np.minimum(-np.take(facing, flat) * inv_d, 1.0)
    if not pk.any_hb:
        val /= r2 + pk.r2[li]
    else:
        hb = pk.is_hb[li]
        val[~hb] /= r2[~hb] + pk.r2[li[~hb]]
        val[hb] *= warn.attenuation_factor(r2[hb], pk.atten[li[hb]])
    zl = np.take(z, flat)
    if pk.any_warn or pk.any_soft_cone:
        cos_g = np.minimum(zl * inv_d, 1.0)
        if pk.any_warn:  # one c for the rig (the common case): no per-pair exponents
            one_c = np.all(pk.c == pk.c[0])
            val *= warn.warn_factor(cos_g, pk.c[0] if one_c else pk.c[li])
        if pk.any_soft_cone:
            val *= warn.cone_factor(cos_g, pk.cone[li], pk.cone_soft[li])
    if pk.any_table:
        val *= _table_terms(pk, flat, li, dx, dy, dz, zl)
    for has, fn, lim_t, soft in ((pk.has_flaps, warn.flap_factor, pk.flaps_t, pk.flap_soft),
                                 (pk.has_doors, warn.door_factor, pk.doors_t, pk.door_soft)):
        if not has.any():
            continue
        sub = np.flatnonzero(has[li])
        if not len(sub):
            continue
        fs, ls = flat[sub], li[sub]
        gx, gy, gz = np.take(dx, fs), np.take(dy, fs), np.take(dz, fs)
        xl = gx * pk.fx[0][ls] + gy * pk.fx[1][ls] + gz * pk.fx[2][ls]
        yl = gx * pk.fy[0][ls] + gy * pk.fy[1][ls] + gz * pk.fy[2][ls]
        # per-pair parameters gathered component-major (contiguous), viewed as (n, k)
        lim = np.take(lim_t, ls, axis=1).T
        if fn is warn.door_factor and pk.door_tan is not None:
            tan = np.take(pk.door_tan, ls, axis=1).T
            val[sub] *= fn(xl, yl, zl[sub], lim, soft[ls], tangents=tan)
        else:
            val[sub] *= fn(xl, yl, zl[sub], lim, soft[ls])
    return val


def _table_terms(pk: LampPack, flat: np.ndarray, li: np.ndarray, dx: np.ndarray,
                 dy: np.ndarray, dz: np.ndarray, zl: np.ndarray) -> np.ndarray:
    """The table lamps' I / I_peak toward the surviving pairs (1 for the other lamps)."""
    from twin.photometry.table import relative_intensity

    out = np.ones(len(flat))
    for k, t in enumerate(pk.tables):
        if t is None:
            continue
        sub = np.flatnonzero(li == k)
        if not len(sub):
            continue
        fs = flat[sub]
        gx, gy, gz = np.take(dx, fs), np.take(dy, fs), np.take(dz, fs)
        xl = gx * pk.fx[0][k] + gy * pk.fx[1][k] + gz * pk.fx[2][k]
        yl = gx * pk.fy[0][k] + gy * pk.fy[1][k] + gz * pk.fy[2][k]
        out[sub] = relative_intensity(t, xl, yl, zl[sub])
    return out


def target_arrays(targets: tuple[Target, ...] | list[Target]) -> tuple[np.ndarray, np.ndarray]:
    """Positions (T, 3) [m] and unit normals (T, 3) of targets."""
    n = len(targets)
    pts = np.array([t.position for t in targets], float).reshape(n, 3)
    nrm = unit(np.array([t.normal for t in targets], float).reshape(n, 3))
    return pts, nrm


def ambient_rgb(scene: Scene) -> np.ndarray:
    """Ambient illuminance per RGB channel [lx], with luminance ``scene.ambient_lux``."""
    col = np.asarray(scene.ambient_color, float)
    y = float(col @ LUMA)
    return scene.ambient_lux * col / (y if y > 0 else 1.0)
