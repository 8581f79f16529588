"""Motor dynamics of a DMX fixture: slew rates, the travel time of a move, and the simulated
fixture that follows its DMX slots at those rates.

DMX has no read-back, so a controller cannot ask a moving head where it is: `rig apply`
waits the travel time estimated from the fixture's :class:`Slew` (:func:`travel_time`),
and the simulated receivers (the in-process ``sim`` universes and `rig sim --listen`'s
network receivers) move their :class:`SimFixture` at the same rates and report the
position they reached. Pan and tilt slew at constant angular rates [°/s]; the zoom crosses
its whole range in ``zoom_s`` [s]; the axes move at the same time (the move takes as long
as its slowest axis); intensity and colour follow at once.

Notes
-----
Open Fixture Library profiles (schema 12.x) carry no motor speed: a ``PanTiltSpeed``
capability gives the speed or duration a DMX value *asks for* relative to the fixture's
own maximum, not that maximum. The rates therefore come from the patch (``slew`` in
``[[rig.lamps]]``), defaulting to :data:`DEFAULT` (the values the simulator uses).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any

AXES = ("pan_deg", "tilt_deg", "cone_deg")


@dataclass(frozen=True)
class Slew:
    """``pan_deg_s``, ``tilt_deg_s`` [°/s]; ``zoom_s`` [s] for the whole zoom range."""

    pan_deg_s: float = 180.0
    tilt_deg_s: float = 120.0
    zoom_s: float = 1.5

    def rates(self, zoom_range: tuple[float, float] | None) -> dict[str, float]:
        """Rate per axis [°/s]; the zoom's in cone half-angle degrees per second."""
        zoom = (zoom_range[1] - zoom_range[0]) / self.zoom_s if zoom_range else math.inf
        return {"pan_deg": self.pan_deg_s, "tilt_deg": self.tilt_deg_s, "cone_deg": zoom}


DEFAULT = Slew()


def travel_time(slew: Slew, zoom_range: tuple[float, float] | None,
                start: dict[str, float] | None, end: dict[str, float],
                span: dict[str, float] | None = None) -> float:
    """Time [s] for the motors to go from ``start`` to ``end`` (twin units: pan_deg,
    tilt_deg, cone_deg); ``start`` None (position unknown: DMX has no read-back) takes the
    whole travel ``span`` of each axis that ``end`` sets (the worst case)."""
    rates = slew.rates(zoom_range)
    t = 0.0
    for k in AXES:
        if k not in end:
            continue
        if start is not None and k in start:
            d = abs(end[k] - start[k])
        else:
            d = (span or {}).get(k, 0.0)
        t = max(t, d / rates[k] if rates[k] > 0 else 0.0)
    return t


@dataclass
class SimFixture:
    """One patched fixture lamp fed from a universe, with motor dynamics (``speed`` ×)."""

    patch: Any  # rig.patch.LampPatch with a fixture
    speed: float = 1.0
    target: dict[str, Any] = field(default_factory=dict)
    now: dict[str, float] = field(default_factory=dict)
    t_last: float = field(default_factory=time.monotonic)

    def _decode(self, universe: bytes) -> dict[str, Any]:
        fm = self.patch.fixture
        first = self.patch.first_channel - 1
        return fm.decode(fm.values(universe[first:first + fm.span]))

    def place(self, universe: bytes) -> None:
        """Put the fixture where ``universe`` says at once (its state at power-on)."""
        self.target = self._decode(universe)
        self.now = {k: self.target[k] for k in AXES if k in self.target}
        self.t_last = time.monotonic()

    def receive(self, universe: bytes) -> None:
        """A frame: the motors head for its slots from where they are."""
        tw = self._decode(universe)
        self.advance()
        self.target = tw
        for k in AXES:
            if k in tw:
                self.now.setdefault(k, tw[k])

    def advance(self) -> None:
        """Move the motors towards their targets for the time since the last call."""
        t = time.monotonic()
        dt, self.t_last = (t - self.t_last) * self.speed, t
        fm = self.patch.fixture
        for k, rate in fm.slew.rates(fm.zoom_range()).items():
            if k in self.target and k in self.now:
                d = self.target[k] - self.now[k]
                step = rate * dt
                self.now[k] = self.target[k] if abs(d) <= step else self.now[k] + math.copysign(
                    step, d)

    @property
    def moving(self) -> bool:
        self.advance()
        return any(abs(self.now[k] - self.target[k]) > 1e-9 for k in self.now)

    def reached(self) -> dict[str, float]:
        """Where the motors are now: pan_deg, tilt_deg, cone_deg [°]."""
        self.advance()
        return dict(self.now)

    def report(self) -> str:
        self.advance()
        t = self.target
        parts = [f"level {t['level']:.4f}"] if "level" in t else []
        for k, name in (("cone_deg", "cone"), ("pan_deg", "pan"), ("tilt_deg", "tilt")):
            if k in t:
                parts.append(f"{name} {self.now[k]:.2f}°" + (
                    f" (→ {t[k]:.2f}°)" if abs(self.now[k] - t[k]) > 1e-9 else ""))
        if "color" in t:
            parts.append("color " + "/".join(f"{c:.3f}" for c in t["color"]))
        return f"{self.patch.lamp}: " + ", ".join(parts)
