"""The calibration model: readings, parameters, and the twin's prediction of every reading
under them — the design (each lamp's illuminance per unit output at every measured place,
grouped by the lamp's beam-shaping state) and the parameter vector's residuals and Jacobian.
Pure functions and data; the fit that uses them is :mod:`twin.calibration` (the model's
equation is in its Notes).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, replace
from functools import lru_cache
from typing import Any

import numpy as np

from twin.direct import pack_lamps, unit_contributions
from twin.scene import Lamp, LampSetting, Scene, Target, Vec3
from twin.vec import lamp_frame, unit

#: parameter names per lamp, and the ambient's
LAMP_PARAMS = ("gain", "dimmer_exponent", "aim_x_deg", "aim_y_deg")
AMBIENT = "ambient_lux"
NOMINAL = {"gain": 1.0, "dimmer_exponent": 1.0, "aim_x_deg": 0.0, "aim_y_deg": 0.0}
#: σ floor: a reading of less than this is weighted as if it were this [lx]
LUX_FLOOR = 1.0
#: aim derivative step [°]
AIM_STEP_DEG = 1e-3

@dataclass(frozen=True)
class Measurement:
    """One meter value: ``reading`` (index of the rig state it was taken in), ``place`` (a
    target name or "point N"), ``position`` [m], unit ``normal``, ``lux`` [lx] measured,
    ``uncertainty`` relative standard uncertainty (1σ) [1] read to read; ``systematic`` the
    relative 1σ of the calibration error of the ``meter`` that took it [1], one error shared
    by every reading of that meter (a handheld meter, or one sensor)."""

    reading: int
    place: str
    position: Vec3
    normal: Vec3
    lux: float
    uncertainty: float
    systematic: float = 0.0
    meter: str = ""


@dataclass(frozen=True)
class Readings:
    """What was measured: ``states`` the rig settings of each reading (lamp name →
    LampSetting; lamps not named keep the scene's state) and every ``measurements`` value."""

    states: tuple[Mapping[str, LampSetting], ...]
    measurements: tuple[Measurement, ...]


@dataclass(frozen=True)
class Parameter:
    """One calibration parameter: ``lamp`` (None for the ambient), ``name``, ``value``,
    ``std`` (NaN when not fitted), ``nominal``, ``fitted``, and ``reason`` it was not."""

    lamp: str | None
    name: str
    value: float
    std: float
    nominal: float
    fitted: bool
    reason: str = ""


# -- applying parameters to a scene ----------------------------------------------------------
def tilted_aim(lamp: Lamp, ax_deg: float, ay_deg: float) -> Vec3:
    """The lamp's aim turned by ``ax_deg`` toward its own +x and ``ay_deg`` toward +y [°]:
    unit(z + tan(a_x) x + tan(a_y) y) in the lamp frame (x, y, z)."""
    if ax_deg == 0.0 and ay_deg == 0.0:
        return lamp.aim
    f = _frame(lamp.aim, lamp.up)
    d = f[2] + math.tan(math.radians(ax_deg)) * f[0] + math.tan(math.radians(ay_deg)) * f[1]
    return tuple(float(v) for v in unit(d))  # type: ignore[return-value]


@lru_cache(maxsize=1024)
def _frame(aim: Vec3, up: Vec3) -> np.ndarray:
    return lamp_frame(np.asarray(aim, float), np.asarray(up, float))


def calibrated_lamp(lamp: Lamp, values: Mapping[str, float]) -> Lamp:
    """``lamp`` with a gain, a dimmer-exponent correction and an aim tilt [°] applied
    (missing names: nominal)."""
    g = values.get("gain", 1.0)
    gamma = values.get("dimmer_exponent", 1.0)
    aim = tilted_aim(lamp, values.get("aim_x_deg", 0.0), values.get("aim_y_deg", 0.0))
    return replace(lamp, intensity_cd=lamp.intensity_cd * g, aim=aim,
                   dimmer=replace(lamp.dimmer, exponent=lamp.dimmer.exponent * gamma))


def calibrated_scene(scene: Scene, parameters: tuple[Parameter, ...] | list[Parameter]
                     ) -> Scene:
    """``scene`` with every parameter's value applied (lamps by name; the ambient's
    luminance replaced, its colour kept)."""
    per: dict[str, dict[str, float]] = {}
    ambient = scene.ambient_lux
    for p in parameters:
        if p.lamp is None:
            ambient = p.value
        else:
            per.setdefault(p.lamp, {})[p.name] = p.value
    lamps = tuple(calibrated_lamp(lp, per[lp.name]) if lp.name in per else lp
                  for lp in scene.lamps)
    return replace(scene, lamps=lamps, ambient_lux=float(ambient))


# -- shadows -------------------------------------------------------------------------------
def open_lamp(lamp: Lamp) -> Lamp:
    """``lamp`` at full with its cone, doors and flaps open: it lights every place any of
    its states could (visibility is geometric; the beam shaping acts through U)."""
    return replace(lamp, level=1.0, cone=None, cone_soft=0.0, doors=None, flaps=None)


def reading_visibility(scene: Scene, pts: np.ndarray, nrm: np.ndarray, geometry: Any
                       ) -> tuple[np.ndarray, np.ndarray, str]:
    """(V, σ_V, level): each lamp's luminous visibility (N, L) [1] from the places ``pts``
    (N, 3) [m] with unit normals ``nrm`` at the fidelity of ``geometry`` (its ``fidelity``,
    ``samples``, seed 0: what the predictor uses; "bounce" gives the soft visibility of the
    direct light), its standard error (N, L) [1], and the level. Computed once per distinct
    place and lamp, with the lamps at their nominal aims, opened (:func:`open_lamp`).

    Notes
    -----
    The occlusion is geometric: a hard shadow ray runs from the place to the lamp's centre
    whatever the lamp's cone, doors, level or aim; a disc lamp's soft visibility weighs its
    disc points by their emission angle, so it turns with the aim, by a few tenths of the
    fitted tilt's share of the disc's solid angle — neglected (aims are fitted within a few
    degrees).
    """
    from twin.fidelity import lamp_visibility_lux

    n, n_l = len(pts), len(scene.lamps)
    level = getattr(geometry, "fidelity", "direct")
    mesh = getattr(geometry, "mesh", None)
    if level == "direct" or mesh is None or not mesh.n_faces or n == 0:
        return np.ones((n, n_l)), np.zeros((n, n_l)), "direct"
    places, inv = np.unique(np.round(np.hstack([pts, nrm]), 12), axis=0,
                            return_inverse=True)
    targets = tuple(Target(f"place {k}", tuple(p[:3]), tuple(p[3:]))
                    for k, p in enumerate(places))
    wide = replace(scene, lamps=tuple(open_lamp(lp) for lp in scene.lamps), targets=targets)
    vis, se = lamp_visibility_lux(wide, geometry, level, samples=geometry.samples, seed=0)
    inv = np.asarray(inv).reshape(-1)
    return vis[inv], se[inv], level


# -- the model --------------------------------------------------------------------------------
def _state_key(lamp: Lamp) -> tuple:
    return (lamp.cone, lamp.flaps, lamp.doors)


class Design:
    """The readings against a scene: nominal outputs O (N, L) [1] and, per lamp, the places
    it lights grouped by its beam-shaping state, so U can be recomputed for a new aim; with
    a set ``geometry`` (:class:`twin.fidelity.SetGeometry`) at a fidelity above direct, each
    lamp's visibility V (N, L) [1] from every measured place at that level (hard or soft
    shadows, through gels), which scales U, and the sampling error of the soft level's V
    added to each reading's σ (:func:`reading_visibility`)."""

    def __init__(self, scene: Scene, readings: Readings, geometry: Any = None) -> None:
        self.scene = scene
        self.lamps = scene.lamps
        ms = readings.measurements
        self.n, self.n_l = len(ms), len(scene.lamps)
        self.pts = np.array([m.position for m in ms], float).reshape(self.n, 3)
        self.nrm = unit(np.array([m.normal for m in ms], float).reshape(self.n, 3))
        self.lux = np.array([m.lux for m in ms], float)
        self.places = [(m.reading, m.place) for m in ms]
        self.u = np.array([m.uncertainty for m in ms], float)
        self.systematic = np.array([m.systematic for m in ms], float)
        self.meter = [m.meter for m in ms]
        self.model_se = np.zeros(self.n)
        self.weigh(self.lux)
        self.V = np.ones((self.n, self.n_l))
        self.level = "direct"
        states = [scene.with_settings(dict(s)) for s in readings.states]
        rows = np.array([m.reading for m in ms], int)
        # per state, not per reading: the outputs and the beam-shaping key of every lamp
        out_k = np.array([[lp.output for lp in st.lamps] for st in states]).reshape(
            len(states), self.n_l)
        self.O = out_k[rows] if self.n else np.zeros((0, self.n_l))
        self.levels = np.array([[lp.level for lp in st.lamps] for st in states]).reshape(
            len(states), self.n_l)[rows] if self.n else np.zeros((0, self.n_l))
        #: per lamp: list of (row indices, lamp state) groups where its output is > 0
        self.groups: list[list[tuple[np.ndarray, Lamp]]] = []
        for li in range(self.n_l):
            by_key: dict[tuple, tuple[list[int], Lamp]] = {}
            for k, st in enumerate(states):
                if out_k[k, li] > 0:
                    lamp = st.lamps[li]
                    by_key.setdefault(_state_key(lamp), ([], lamp))[0].append(k)
            self.groups.append([(np.flatnonzero(np.isin(rows, ks)), lp)
                                for ks, lp in by_key.values()])
        with np.errstate(divide="ignore"):
            self.logO = np.where(self.O > 0, np.log(np.where(self.O > 0, self.O, 1.0)), 0.0)
        cols = self.columns({li: [(0.0, 0.0)] for li in range(self.n_l)})
        self.U0 = np.column_stack([cols[li][:, 0] for li in range(self.n_l)]) \
            if self.n_l else np.zeros((self.n, 0))
        if self.n and self.n_l and geometry is not None:
            self.V, se, self.level = reading_visibility(scene, self.pts, self.nrm, geometry)
            # the soft level's sampled V is known to its standard error only: the model's
            # own error, lamps independent, joins the meter's in each reading's σ
            self.model_se = np.sqrt(np.sum((self.O * self.U0 * se) ** 2, axis=1))
            self.weigh(self.lux)
            self.U0 = self.U0 * self.V

    def weigh(self, scale: np.ndarray) -> None:
        """σ [lx] of every reading: u·max(scale, 1 lx), with ``scale`` the measured values
        (the start) or the model's predictions (the refit), and the model's own sampling
        error in quadrature."""
        self.sigma = np.hypot(self.u * np.maximum(scale, LUX_FLOOR), self.model_se)

    def unit_column(self, li: int, ax: float, ay: float) -> np.ndarray:
        """U_l [lx per unit output] at every reading (0 where the lamp is off), aim tilted
        by (ax, ay) [°]."""
        return self.unit_columns(li, [(ax, ay)])[:, 0]

    def columns(self, wanted: dict[int, list[tuple[float, float]]]
                ) -> dict[int, np.ndarray]:
        """:meth:`unit_columns` for several lamps at once: every (lamp, state, aim) variant in
        one pack and one kernel call over all readings (each kept on its own rows)."""
        variants, where = [], []
        for li, aims in wanted.items():
            for g, (_rows, lamp) in enumerate(self.groups[li]):
                for a, (ax, ay) in enumerate(aims):
                    variants.append(replace(lamp, aim=tilted_aim(lamp, ax, ay)))
                    where.append((li, g, a))
        out = {li: np.zeros((self.n, len(aims))) for li, aims in wanted.items()}
        if not variants:
            return out
        rows = np.unique(np.concatenate([self.groups[li][g][0] for li, g, _ in where]))
        block = unit_contributions(self.pts[rows], self.nrm[rows], pack_lamps(variants))
        pos = np.full(self.n, -1)
        pos[rows] = np.arange(len(rows))
        for v, (li, g, a) in enumerate(where):
            ix = self.groups[li][g][0]
            out[li][ix, a] = block[pos[ix], v] * self.V[ix, li]
        return out

    def unit_columns(self, li: int, aims: list[tuple[float, float]]) -> np.ndarray:
        """(N, k): :meth:`unit_column` for each of k aim tilts [°], in one kernel call per
        beam-shaping state."""
        out = np.zeros((self.n, len(aims)))
        for ix, lamp in self.groups[li]:
            variants = [replace(lamp, aim=tilted_aim(lamp, ax, ay)) for ax, ay in aims]
            out[ix] = unit_contributions(self.pts[ix], self.nrm[ix], pack_lamps(variants)) \
                * self.V[ix, li][:, None]
        return out


class Model:
    """The free parameters of a fit over a :class:`Design`: packs and unpacks the vector,
    evaluates the weighted residuals and their Jacobian."""

    def __init__(self, design: Design, free: list[tuple[int | None, str]],
                 fixed: dict[tuple[int | None, str], float]) -> None:
        self.d, self.free = design, free
        self.values = dict(fixed)
        self.aim_lamps = sorted({li for li, n in free if n.startswith("aim")})
        self._cache: dict[int, tuple] = {}
        self._dcache: dict[int, tuple] = {}

    def set(self, x: np.ndarray) -> None:
        for k, v in zip(self.free, x, strict=True):
            self.values[k] = float(v)

    def get(self, li: int | None, name: str) -> float:
        return self.values.get((li, name), NOMINAL.get(name, 0.0))

    def _aims(self) -> tuple:
        return tuple((li, self.get(li, "aim_x_deg"), self.get(li, "aim_y_deg"))
                     for li in self.aim_lamps)

    def U(self, li: int) -> np.ndarray:
        ax, ay = self.get(li, "aim_x_deg"), self.get(li, "aim_y_deg")
        if ax == 0.0 and ay == 0.0:
            return self.d.U0[:, li]
        key = self._aims()
        hit = self._cache.get(0)
        if hit is None or hit[0] != key:  # every tilted lamp in one kernel call
            cols = self.d.columns({a[0]: [(a[1], a[2])] for a in key
                                   if (a[1], a[2]) != (0.0, 0.0)})
            hit = (key, {k: v[:, 0] for k, v in cols.items()})
            self._cache[0] = hit
        return hit[1][li]

    def _arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Gains g (L,), exponents γ (L,), O^γ (N, L) and U (N, L) at the current values."""
        d = self.d
        g = np.array([self.get(li, "gain") for li in range(d.n_l)])
        gamma = np.array([self.get(li, "dimmer_exponent") for li in range(d.n_l)])
        with np.errstate(divide="ignore", invalid="ignore"):
            opow = np.where(d.O > 0, np.power(np.where(d.O > 0, d.O, 1.0), gamma), 0.0)
        U = d.U0.copy()
        for li in self.aim_lamps:
            U[:, li] = self.U(li)
        return g, gamma, opow, U

    def terms(self) -> np.ndarray:
        """(N, L) each lamp's illuminance [lx] at every reading."""
        g, _, opow, U = self._arrays()
        return g * opow * U

    def predicted(self, x: np.ndarray | None = None) -> np.ndarray:
        if x is not None:
            self.set(x)
        return self.get(None, AMBIENT) + self.terms().sum(axis=1)

    def residuals(self, x: np.ndarray) -> np.ndarray:
        return (self.predicted(x) - self.d.lux) / self.d.sigma

    def jacobian(self, x: np.ndarray) -> np.ndarray:
        self.set(x)
        d = self.d
        g, _, opow, U = self._arrays()
        J = np.zeros((d.n, len(self.free)))
        for j, (li, name) in enumerate(self.free):
            if li is None:
                J[:, j] = 1.0
            elif name == "gain":
                J[:, j] = opow[:, li] * U[:, li]
            elif name == "dimmer_exponent":
                J[:, j] = g[li] * opow[:, li] * d.logO[:, li] * U[:, li]
            else:
                J[:, j] = g[li] * opow[:, li] * self._aim_derivative(li, name)
        return J / d.sigma[:, None]

    def _aim_derivative(self, li: int, name: str) -> np.ndarray:
        """∂U_l/∂a [lx per unit output per °] by central differences, both angles of the
        lamp from one kernel call (cached for the current aim)."""
        key = self._aims()
        hit = self._dcache.get(0)
        if hit is None or hit[0] != key:  # every aim lamp's four variants in one call
            h = AIM_STEP_DEG
            cols = self.d.columns({a[0]: [(a[1] + h, a[2]), (a[1] - h, a[2]), (a[1], a[2] + h),
                                          (a[1], a[2] - h)] for a in key})
            hit = (key, {k: ((c[:, 0] - c[:, 1]) / (2 * h), (c[:, 2] - c[:, 3]) / (2 * h))
                         for k, c in cols.items()})
            self._dcache[0] = hit
        return hit[1][li][0] if name == "aim_x_deg" else hit[1][li][1]
