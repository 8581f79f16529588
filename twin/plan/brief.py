"""The lighting brief: what the planner is asked for, as frozen data.

Every wish names targets of the scene by name and says how the illuminance there is measured:
``measure = "normal"`` is the illuminance on the target's own surface (a target whose normal
faces the camera gives vertical illuminance), ``"cylindrical"`` the mean vertical illuminance
over all horizontal directions at the target point [lx]. Each wish has a ``weight`` [1] and a
``hard`` flag: hard wishes are limits met exactly when they can be met at all; soft wishes are
traded against each other in a weighted least-squares sense (relative errors).

Angles here are radians [rad], like the rest of :mod:`twin`; levels [0..1]; illuminance [lx].
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Literal

Measure = Literal["normal", "cylindrical"]
Range = tuple[float, float]

#: the door limits a planner can move, in :class:`twin.scene.Doors` order
DOOR_FIELDS = ("x_min", "x_max", "y_min", "y_max")
#: the flap limits a planner can move, in :class:`twin.scene.Flaps` order
FLAP_FIELDS = ("x_min", "x_max", "y_min", "y_max", "z_min", "z_max")


@dataclass(frozen=True)
class LuxWish:
    """Illuminance ``lux`` [lx] wished at ``target`` (soft by default)."""

    target: str
    lux: float
    measure: Measure = "normal"
    weight: float = 1.0
    hard: bool = False


@dataclass(frozen=True)
class Band:
    """Keep the illuminance at ``target`` within [``lux_min``, ``lux_max``] [lx] (None = open).

    A band with only ``lux_max`` is a spill limit on one target. Hard by default."""

    target: str
    lux_min: float | None = None
    lux_max: float | None = None
    measure: Measure = "normal"
    weight: float = 1.0
    hard: bool = True


@dataclass(frozen=True)
class Ratio:
    """E(``a``) = ``ratio`` · E(``b``) [1], e.g. key side : fill side = 2 : 1 (soft by default)."""

    a: str
    b: str
    ratio: float
    measure: Measure = "normal"
    weight: float = 1.0
    hard: bool = False


@dataclass(frozen=True)
class Uniformity:
    """Emin / Eavg ≥ ``u0`` [1] over the ``targets`` of a group (the planning programs' U0).

    Linear in the outputs: E_i − u0 · mean(E) ≥ 0 for every target i of the group."""

    name: str
    targets: tuple[str, ...]
    u0: float
    measure: Measure = "normal"
    weight: float = 1.0
    hard: bool = True


@dataclass(frozen=True)
class Spill:
    """Every one of ``targets`` stays at or below ``lux_max`` [lx] (the cyc, the audience)."""

    name: str
    targets: tuple[str, ...]
    lux_max: float
    measure: Measure = "normal"
    weight: float = 1.0
    hard: bool = True


@dataclass(frozen=True)
class Budget:
    """Σ watts_l · output_l ≤ ``max_power_w`` [W] and Σ output_l ≤ ``max_output`` [1]
    (relative outputs summed: 2.0 = two lamps at full). Always hard."""

    max_output: float | None = None
    max_power_w: float | None = None


@dataclass(frozen=True)
class LampFreedom:
    """What the planner may change on one lamp, within which range, in which steps.

    ``level`` range [0..1] (None = the level stays); ``cone`` half-angle range [rad] or None
    (fixed); ``doors`` per door limit (x_min, x_max, y_min, y_max) a range [rad] or None (that
    door stays); ``flaps`` likewise per flap limit [m]; ``level_step`` [1], ``cone_step`` [rad],
    ``door_step`` [rad], ``flap_step`` [m] the device resolution (0 = continuous);
    ``watts`` [W] electrical power at full output for the power budget.
    """

    lamp: str
    level: Range | None = (0.0, 1.0)
    cone: Range | None = None
    doors: tuple[Range | None, ...] | None = None
    flaps: tuple[Range | None, ...] | None = None
    level_step: float = 1.0 / 65535.0
    cone_step: float = 0.0
    door_step: float = 0.0
    flap_step: float = 0.0
    watts: float = 1.0
    aim: Any = None  # a moving light's twin.yoke.Yoke: pan and tilt are knobs
    pan_step: float = 0.0  # [rad]
    tilt_step: float = 0.0  # [rad]


@dataclass(frozen=True)
class Brief:
    """The whole brief.

    ``wishes`` LuxWish / Band / Ratio / Uniformity / Spill; ``lamps`` one LampFreedom per lamp
    the planner may touch (lamps not listed stay as they are); ``least_change`` [1] weight on
    output changes from the current settings (relative output, squared); ``least_motion``
    [1/rad²] weight on squared door/cone moves [rad]; ``tolerance`` [1] relative error within
    which a wish counts as met; ``plan_soft`` [rad] edge width used while searching geometry of
    lamps whose doors/cone are hard-edged (the final numbers use the real edges); ``starts``
    number of deterministic starts of the geometric search; ``max_iter`` per start.
    """

    wishes: tuple[LuxWish | Band | Ratio | Uniformity | Spill, ...] = ()
    lamps: tuple[LampFreedom, ...] = ()
    budget: Budget = field(default_factory=Budget)
    least_change: float = 0.0
    least_motion: float = 0.0
    tolerance: float = 0.01
    plan_soft: float = math.radians(2.0)
    starts: int = 3
    max_iter: int = 200

    def freedom(self, lamp: str) -> LampFreedom | None:
        for f in self.lamps:
            if f.lamp == lamp:
                return f
        return None
