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

The work is done in chunks of targets (cache-sized), on a thread pool (numpy releases the
GIL); each lamp feature (concentration, cone, flaps, doors, attenuation) is computed only
for the lamps that have it.
"""

from __future__ import annotations

import os
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np

from twin import lamp as warn
from twin.scene import Lamp, Scene, Target
from twin.vec import lamp_frame, unit

#: Rec. 709 luminance weights of linear RGB
LUMA = np.array([0.2126, 0.7152, 0.0722])
#: squared distances [m²] below this are floored (a target at a point lamp stays finite)
D2_FLOOR = 1e-24
#: targets per chunk: keeps the (chunk × lamps) temporaries in cache
CHUNK = 4096


def luminance(rgb: np.ndarray) -> np.ndarray:
    """Photometric value [lx or cd/m²] of linear RGB (last axis)."""
    return np.asarray(rgb, float) @ LUMA


def _cols(mask: np.ndarray) -> slice | np.ndarray | None:
    if not mask.any():
        return None
    if mask.all():
        return slice(None)
    return np.flatnonzero(mask)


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
    flaps: np.ndarray  # (L, 6) [m]
    flap_soft: np.ndarray
    doors: np.ndarray  # (L, 4) [rad]
    door_soft: np.ndarray
    atten: np.ndarray  # (L, 3), NaN row for the physical law
    r2: np.ndarray
    # column selections (None = no lamp has the feature)
    warn_cols: object
    cone_cols: object
    flap_cols: object
    door_cols: object
    phys_cols: object
    hb_cols: object

    @property
    def n(self) -> int:
        return len(self.i0)


def pack_lamps(lamps: tuple[Lamp, ...] | list[Lamp]) -> LampPack:
    """Arrays of the lamps' parameters, with the feature column selections."""
    n = len(lamps)
    f64 = np.float64
    pos = np.array([lp.position for lp in lamps], f64).reshape(n, 3)
    frame = (lamp_frame(np.array([lp.aim for lp in lamps], f64).reshape(n, 3),
                        np.array([lp.up for lp in lamps], f64).reshape(n, 3))
             if n else np.zeros((0, 3, 3)))
    color = np.array([lp.color for lp in lamps], f64).reshape(n, 3)
    y = color @ LUMA
    rgb = color / np.where(y > 0, y, 1.0)[:, None]
    c = np.array([lp.concentration for lp in lamps], f64)
    cone = np.array([np.pi if lp.cone is None else lp.cone for lp in lamps], f64)
    cone_soft = np.array([lp.cone_soft if lp.cone is not None else 0.0 for lp in lamps], f64)
    inf = np.inf
    flaps = np.array([lp.flaps.limits() if lp.flaps else (-inf, inf) * 3 for lp in lamps],
                     f64).reshape(n, 6)
    flap_soft = np.array([lp.flaps.soft_m if lp.flaps else 0.0 for lp in lamps], f64)
    doors = np.array([lp.doors.limits() if lp.doors else (-np.pi, np.pi) * 2 for lp in lamps],
                     f64).reshape(n, 4)
    door_soft = np.array([lp.doors.soft if lp.doors else 0.0 for lp in lamps], f64)
    atten = np.array([lp.attenuation if lp.attenuation else (np.nan,) * 3 for lp in lamps],
                     f64).reshape(n, 3)
    has_cone = np.array([lp.cone is not None and lp.cone < np.pi for lp in lamps], bool)
    has_flaps = np.array([lp.flaps is not None and bool(np.isfinite(lp.flaps.limits()).any())
                          for lp in lamps], bool)
    has_doors = np.array([lp.doors is not None and bool((np.abs(lp.doors.limits()) < np.pi).any())
                          for lp in lamps], bool)
    hb = ~np.isnan(atten[:, 0])
    return LampPack(
        pos=pos, frame=frame,
        i0=np.array([lp.intensity_cd for lp in lamps], f64),
        output=np.array([lp.output for lp in lamps], f64),
        rgb=rgb, c=c, cone_cos=np.cos(cone), cone=cone, cone_soft=cone_soft,
        flaps=flaps, flap_soft=flap_soft, doors=doors, door_soft=door_soft, atten=atten,
        r2=np.array([lp.radius_m for lp in lamps], f64) ** 2,
        warn_cols=_cols(c > 0), cone_cols=_cols(has_cone), flap_cols=_cols(has_flaps),
        door_cols=_cols(has_doors), phys_cols=_cols(~hb), hb_cols=_cols(hb),
    )


def _sel(a: np.ndarray, cols: object) -> np.ndarray:
    return a if isinstance(cols, slice) else a[:, cols]


def unit_contributions(points: np.ndarray, normals: np.ndarray | None, pack: LampPack,
                       ) -> np.ndarray:
    """Illuminance [lx] per unit output of each lamp: (T, L) for T points.

    ``points`` (T, 3) [m]; ``normals`` (T, 3) unit vectors, or None for normal incidence
    (the illuminance on a surface facing the lamp, E⊥ = I f(d)).
    """
    p = np.asarray(points, float)
    n_t, n_l = len(p), pack.n
    out = np.empty((n_t, n_l))
    if n_t == 0 or n_l == 0:
        return out
    nrm = None if normals is None else np.asarray(normals, float)
    chunks = [(s, min(s + CHUNK, n_t)) for s in range(0, n_t, CHUNK)]

    def work(bounds: tuple[int, int]) -> None:
        s, e = bounds
        out[s:e] = _kernel(p[s:e], None if nrm is None else nrm[s:e], pack)

    workers = min(len(chunks), os.cpu_count() or 1)
    if workers > 1:
        with ThreadPoolExecutor(workers) as ex:
            list(ex.map(work, chunks))
    else:
        for b in chunks:
            work(b)
    return out


def _kernel(p: np.ndarray, nrm: np.ndarray | None, pk: LampPack) -> np.ndarray:
    dx = p[:, 0:1] - pk.pos[None, :, 0]
    dy = p[:, 1:2] - pk.pos[None, :, 1]
    dz = p[:, 2:3] - pk.pos[None, :, 2]
    d2 = dx * dx + dy * dy + dz * dz
    near = d2 < D2_FLOOR
    if near.any():  # coincident with a lamp: take the direction along its aim
        aim = pk.frame[:, 2, :]
        step = np.sqrt(D2_FLOOR)
        dx = np.where(near, aim[None, :, 0] * step, dx)
        dy = np.where(near, aim[None, :, 1] * step, dy)
        dz = np.where(near, aim[None, :, 2] * step, dz)
        d2 = np.maximum(d2, D2_FLOOR)
    inv_d = 1.0 / np.sqrt(d2)
    if nrm is None:
        e = np.broadcast_to(pk.i0, d2.shape).copy()
    else:
        cos_i = -(nrm[:, 0:1] * dx + nrm[:, 1:2] * dy + nrm[:, 2:3] * dz) * inv_d
        e = np.clip(cos_i, 0.0, 1.0) * pk.i0
    if pk.phys_cols is not None:
        cols = pk.phys_cols
        f = 1.0 / (_sel(d2, cols) + pk.r2[cols])
        if isinstance(cols, slice):
            e *= f
        else:
            e[:, cols] *= f
    if pk.hb_cols is not None:
        cols = pk.hb_cols
        e[:, cols] *= warn.attenuation_factor(_sel(d2, cols), pk.atten[cols])
    fz = pk.frame[:, 2, :]
    z = dx * fz[:, 0] + dy * fz[:, 1] + dz * fz[:, 2]  # distance along the aim [m]
    need_angle = pk.warn_cols is not None or pk.cone_cols is not None
    if need_angle:
        cos_g = z * inv_d
        if pk.warn_cols is not None:
            cols = pk.warn_cols
            e[:, cols] *= warn.warn_factor(_sel(cos_g, cols), pk.c[cols])
        if pk.cone_cols is not None:
            cols = pk.cone_cols
            e[:, cols] *= warn.cone_factor(_sel(cos_g, cols), pk.cone[cols], pk.cone_soft[cols])
    if pk.flap_cols is not None or pk.door_cols is not None:
        fx, fy = pk.frame[:, 0, :], pk.frame[:, 1, :]
        x = dx * fx[:, 0] + dy * fx[:, 1] + dz * fx[:, 2]
        y = dx * fy[:, 0] + dy * fy[:, 1] + dz * fy[:, 2]
        for cols, fn, lim, soft in ((pk.flap_cols, warn.flap_factor, pk.flaps, pk.flap_soft),
                                    (pk.door_cols, warn.door_factor, pk.doors, pk.door_soft)):
            if cols is not None:
                e[:, cols] *= fn(_sel(x, cols), _sel(y, cols), _sel(z, cols), lim[cols],
                                 soft[cols])
    return e


@dataclass(frozen=True)
class Prediction:
    """What the rig produces at the targets.

    ``lux`` (T,) illuminance [lx]; ``rgb`` (T, 3) illuminance per linear RGB channel [lx];
    ``per_lamp`` (T, L) each lamp's illuminance [lx] at its current output;
    ``ambient_lux`` [lx]; ``luminance`` (T, 3) reflected luminance [cd/m²] seen from each
    target's viewer (NaN rows for targets without one); ``lux_err`` (T,) standard error [lx]
    of sampled estimates (0 for the deterministic direct model).
    """

    target_names: tuple[str, ...]
    lamp_names: tuple[str, ...]
    lux: np.ndarray
    rgb: np.ndarray
    per_lamp: np.ndarray
    ambient_lux: float
    luminance: np.ndarray
    lux_err: np.ndarray
    fidelity: str = "direct"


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


def predict(scene: Scene) -> Prediction:
    """Illuminance [lx] at every target of ``scene`` from the direct Warn model (no occlusion)."""
    from twin.reflect import target_luminance

    pack = pack_lamps(scene.lamps)
    pts, nrm = target_arrays(scene.targets)
    unit_e = unit_contributions(pts, nrm, pack)
    per_lamp = unit_e * pack.output
    amb = ambient_rgb(scene)
    rgb = per_lamp @ pack.rgb + amb
    lux = per_lamp.sum(axis=1) + scene.ambient_lux
    lum = target_luminance(scene, pack, per_lamp, amb)
    return Prediction(
        target_names=tuple(t.name for t in scene.targets),
        lamp_names=tuple(lp.name for lp in scene.lamps),
        lux=lux, rgb=rgb, per_lamp=per_lamp, ambient_lux=scene.ambient_lux,
        luminance=lum, lux_err=np.zeros(len(scene.targets)),
    )
