"""Frozen, typed data describing a rig and the places that matter.

Angles are stored in radians here (configs use degrees); lengths in metres [m],
intensities in candela [cd], illuminance in lux [lx]. Every field that is optional
uses ``None`` (or ±inf for flap/door limits) for "not present", so a lamp without cone,
flaps or doors costs no work for them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Literal

import numpy as np

from twin.dimmer import DimmerCurve  # noqa: F401 (a lamp field's type, re-exported)
from twin.vec import lamp_frame

if TYPE_CHECKING:
    from twin.photometry.table import PhotometricTable

Vec3 = tuple[float, float, float]
INF = math.inf


@dataclass(frozen=True)
class Flaps:
    """Warn flaps: limits on the lamp-frame coordinates of a lit point [m].

    A point outside any limit gets no light from the lamp (Warn 1983). ``soft_m`` [m] is the
    width of a smooth edge inside each limit (0 = Warn's hard cut).
    """

    x_min: float = -INF
    x_max: float = INF
    y_min: float = -INF
    y_max: float = INF
    z_min: float = -INF
    z_max: float = INF
    soft_m: float = 0.0

    def limits(self) -> tuple[float, float, float, float, float, float]:
        return (self.x_min, self.x_max, self.y_min, self.y_max, self.z_min, self.z_max)


@dataclass(frozen=True)
class Doors:
    """Barn doors: limits on atan2(x, z) and atan2(y, z) in the lamp frame [rad].

    ``soft`` [rad] is the width of a smooth edge inside each limit (0 = hard cut).
    """

    x_min: float = -math.pi
    x_max: float = math.pi
    y_min: float = -math.pi
    y_max: float = math.pi
    soft: float = 0.0

    def limits(self) -> tuple[float, float, float, float]:
        return (self.x_min, self.x_max, self.y_min, self.y_max)


@dataclass(frozen=True)
class Lamp:
    """A Warn lamp.

    Fields: ``position`` [m]; ``aim`` unit direction of the beam axis; ``up`` the vector that
    fixes the lamp frame's +y; ``intensity_cd`` I0 [cd] on the axis at full output;
    ``concentration`` Warn exponent c [1]; ``color`` linear RGB tint (its luminance is
    normalised away, so ``intensity_cd`` stays the luminous intensity); ``cone`` half-angle
    δ [rad] or None; ``cone_soft`` edge width w [rad]; ``flaps``/``doors`` or None;
    ``attenuation`` (a0 [1], a1 [1/m], a2 [1/m²]) for Hearn–Baker f(d) = min(1, 1/(a0+a1 d+a2 d²)),
    or None for the physical 1/d²; ``radius_m`` emitting-disc radius [m]; ``level`` [0..1];
    ``photometry`` a measured distribution (:class:`twin.photometry.PhotometricTable`) that
    replaces cos^c γ: I = ``intensity_cd`` × the table's I / I_peak in the lamp frame (so
    ``intensity_cd`` is the peak, and ``concentration`` is unused); ``photometry_model`` what
    the config asked for ("table", "warn" or "auto": :mod:`twin.photometry.models`);
    ``tilt_factors`` an IES file's tilt data (angles [°] of the aim from straight down,
    factors [1]) or None: the intensity is multiplied by the factor at the lamp's current
    aim (:mod:`twin.photometry.tilt`).
    """

    name: str
    position: Vec3
    aim: Vec3
    intensity_cd: float
    up: Vec3 = (0.0, 0.0, 1.0)
    concentration: float = 1.0
    color: Vec3 = (1.0, 1.0, 1.0)
    dimmer: DimmerCurve = field(default_factory=DimmerCurve)
    cone: float | None = None
    cone_soft: float = 0.0
    flaps: Flaps | None = None
    doors: Doors | None = None
    attenuation: tuple[float, float, float] | None = None
    radius_m: float = 0.0
    level: float = 1.0
    photometry: PhotometricTable | None = None
    photometry_model: str = "table"
    tilt_factors: tuple[tuple[float, ...], tuple[float, ...]] | None = None

    @property
    def output(self) -> float:
        """Relative light output [1] at the current level, through the dimmer curve."""
        return float(self.dimmer.output(self.level))

    def frame(self) -> np.ndarray:
        """Rows x, y, z of the lamp frame in world coordinates (3×3)."""
        return lamp_frame(np.asarray(self.aim, float), np.asarray(self.up, float))


@dataclass(frozen=True)
class Material:
    """Surface reflection for the Hearn & Baker model.

    ``k_a`` ambient and ``k_d`` diffuse reflectance (RGB) [1]; ``k_s`` specular coefficient [1];
    ``n_s`` specular exponent [1] (inf = mirror); ``specular`` "blinn" (N·H) or "phong" (V·R).
    """

    k_a: Vec3 = (0.8, 0.8, 0.8)
    k_d: Vec3 = (0.8, 0.8, 0.8)
    k_s: float = 0.0
    n_s: float = 10.0
    specular: Literal["blinn", "phong"] = "blinn"


@dataclass(frozen=True)
class Target:
    """A place that matters: ``position`` [m], unit ``normal``, the wished illuminance
    ``lux`` [lx] (for the planner) and an optional ``viewer`` position [m] for reflected light."""

    name: str
    position: Vec3
    normal: Vec3 = (0.0, 0.0, 1.0)
    lux: float | None = None
    viewer: Vec3 | None = None
    material: Material = field(default_factory=Material)


@dataclass(frozen=True)
class LampSetting:
    """What the rig can change on one lamp; None leaves a field as it is.

    ``level`` [0..1], ``cone`` [rad], ``flaps`` [m], ``doors`` [rad]; ``aim`` the beam
    direction (unit) of a moving light (pan/tilt, :mod:`twin.yoke`).
    """

    level: float | None = None
    cone: float | None = None
    flaps: Flaps | None = None
    doors: Doors | None = None
    aim: Vec3 | None = None


@dataclass(frozen=True)
class Scene:
    """Lamps, targets, and the ambient illuminance ``ambient_lux`` [lx] of ``ambient_color``."""

    lamps: tuple[Lamp, ...]
    targets: tuple[Target, ...]
    ambient_lux: float = 0.0
    ambient_color: Vec3 = (1.0, 1.0, 1.0)

    def lamp(self, name: str) -> Lamp:
        for lamp in self.lamps:
            if lamp.name == name:
                return lamp
        raise KeyError(name)

    def with_settings(self, settings: dict[str, LampSetting]) -> Scene:
        """A copy of the scene with ``settings`` (lamp name → LampSetting) applied."""
        names = {lamp.name for lamp in self.lamps}
        unknown = sorted(set(settings) - names)
        if unknown:
            raise KeyError(f"settings name unknown lamps: {', '.join(unknown)}")
        lamps = []
        for lamp in self.lamps:
            s = settings.get(lamp.name)
            if s is not None:
                changes = {k: getattr(s, k) for k in ("level", "cone", "flaps", "doors",
                                                      "aim") if getattr(s, k) is not None}
                lamp = replace(lamp, **changes)
            lamps.append(lamp)
        return replace(self, lamps=tuple(lamps))

    def settings(self) -> dict[str, LampSetting]:
        """The rig-changeable state of every lamp now."""
        return {lp.name: LampSetting(level=lp.level, cone=lp.cone, flaps=lp.flaps, doors=lp.doors)
                for lp in self.lamps}
