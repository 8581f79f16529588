"""The physical truth behind the simulated rig: what its light sensors see.

A truth is a config of the same rig (same lamp names) with whatever differs in reality:
intensities, dimmer curves, positions and aims, ambient, set pieces (``truth.toml``,
e.g. configs/studio-truth.toml). A :class:`World` holds it with the twin's config and, at
each sensor read, takes every patched lamp's state as its simulated device reports it (a
lamp node's measured level — mid-fade included — and motor positions; a DMX dimmer's
received channels), sets the truth's lamps to that state, and computes the illuminance at
the sensor's place at the fidelity level of the config (or of the truth, if higher), through
the truth's set geometry; then adds the sensor's noise: Gaussian, relative, its 1σ
uncertainty, from a generator seeded by (seed, sensor name), so runs are reproducible; and,
with a ``bias``, each sensor's own calibration error: a factor 1 + bias·N(0, 1) drawn once
per sensor from (seed, sensor name), the same at every read (a meter's error is mostly
systematic, GUIDE §7).
A lamp whose device does not exist yet keeps the truth's configured state.
"""

from __future__ import annotations

import zlib
from collections.abc import Callable
from dataclasses import replace
from typing import Any

import numpy as np

from rig.apply import setting_from_twin
from rig.config import Config, load_config
from rig.errors import ConfigError
from rig.patch import MOTORS, LampPatch, rig_patch
from rig.sensors import Sensor, sensor_place, sensors_of
from rig.sim.sensor import SensorNode
from twin.scene import LampSetting, Target

LEVELS = ("direct", "shadows", "soft", "bounce")


def load_truth(path: str, cfg: Config) -> Config:
    """The truth config at ``path``, checked against the twin's ``cfg``: the same lamps."""
    truth = load_config(path)
    have, want = {lp.name for lp in truth.scene.lamps}, {lp.name for lp in cfg.scene.lamps}
    if have != want:
        parts = []
        if want - have:
            parts.append(f"lacks lamps {', '.join(sorted(want - have))}")
        if have - want:
            parts.append(f"has lamps {', '.join(sorted(have - want))} that {cfg.path} has not")
        raise ConfigError(f"is not a truth of the same rig: it {'; it '.join(parts)}",
                          file=path)
    return truth


class World:
    """The truth of a simulated rig and its sensors (see the module docstring)."""

    def __init__(self, cfg: Config, truth: Config, seed: int = 0, bias: float = 0.0) -> None:
        self.cfg, self.truth = cfg, truth
        self.patch = rig_patch(cfg)
        self.geometry = truth.geometry
        levels = (cfg.geometry.fidelity, self.geometry.fidelity)
        self.level = max(levels, key=LEVELS.index)
        self.sensors = {s.name: s for s in sensors_of(cfg)}
        self.rng = {n: np.random.default_rng([seed, zlib.crc32(n.encode())])
                    for n in self.sensors}
        #: each sensor's calibration factor: 1 + bias·N(0, 1), drawn once (seeded)
        self.factor = {n: max(1.0 + bias * float(np.random.default_rng(
            [seed, zlib.crc32(n.encode()), 1]).standard_normal()), 0.0) for n in self.sensors}
        self.lamp_node: Callable[[LampPatch], Any] = lambda lp: None
        self.universe: Callable[[LampPatch], Any] = lambda lp: None
        self.dead_sensors: set[str] = set()

    def bind(self, lamp_node: Callable[[LampPatch], Any],
             universe: Callable[[LampPatch], Any]) -> World:
        """Where the simulated devices are: ``lamp_node(patch)`` → a LampNode or None,
        ``universe(patch)`` → the received DMX universe (bytes) or None."""
        self.lamp_node, self.universe = lamp_node, universe
        return self

    def settings(self) -> dict[str, LampSetting]:
        """Every patched lamp's state as its simulated device reports it, in twin units."""
        out: dict[str, LampSetting] = {}
        for name, lp in self.patch.lamps.items():
            values = self._device_values(lp)
            if values is not None:
                out[name] = setting_from_twin(self.truth.scene.lamp(name),
                                              lp.twin_values(values))
        return out

    def _device_values(self, lp: LampPatch) -> dict[str, int] | None:
        if lp.kind == "modbus":
            node = self.lamp_node(lp)
            if node is None or not hasattr(node, "state"):
                return None
            st = node.state()
            return {"level": st["level_out"], **{m: st[f"{m}_pos"] for m in MOTORS}}
        uni = self.universe(lp)
        if uni is None:
            return None
        w = lp.width
        raw = bytes(uni[lp.dmx - 1:lp.dmx - 1 + lp.footprint])
        vals = [int.from_bytes(raw[i:i + w], "big") for i in range(0, len(raw), w)]
        return dict(zip(("level", "zoom"), vals, strict=False))

    def true_lux(self, places: list[tuple[str, tuple, tuple]]) -> np.ndarray:
        """The truth's illuminance [lx] at ``places`` (name, position, normal) now."""
        from twin.fidelity import predict_at_fidelity

        scene = self.truth.scene.with_settings(self.settings())
        scene = replace(scene, targets=tuple(Target(n, tuple(p), tuple(nm))
                                             for n, p, nm in places))
        geo = self.geometry
        return predict_at_fidelity(scene, geo, self.level, samples=geo.samples, seed=0).lux

    def place(self, sensor: Sensor) -> tuple[tuple, tuple]:
        """Where the sensor really is: its target in the truth (when the truth has it)."""
        if sensor.target and any(t.name == sensor.target for t in self.truth.scene.targets):
            return sensor_place(sensor, self.truth.scene)
        return sensor_place(sensor, self.cfg.scene)

    def sensor_lux(self, name: str) -> float:
        """What sensor ``name`` shows now [lx]: the truth plus its seeded noise."""
        s = self.sensors[name]
        pos, nrm = self.place(s)
        e = float(self.true_lux([(name, pos, nrm)])[0]) * self.factor[name]
        return max(e * (1.0 + s.uncertainty * float(self.rng[name].standard_normal())), 0.0)

    def sensor_node(self, name: str) -> SensorNode:
        s = self.sensors[name]
        return SensorNode(s.unit, lambda: self.sensor_lux(name), s.max_lux)

    def install_in_process(self) -> World:
        """Bind to the in-process simulated rig (rig.devices.sim) and put the sensor nodes
        on its lines: what `rig run --truth` and `rig calibrate --measure --truth` use."""
        from rig.devices.sim import SIM_LINES, SIM_UNIVERSES

        self.bind(lambda lp: SIM_LINES.get(lp.bus, {}).get(lp.unit),
                  lambda lp: getattr(SIM_UNIVERSES.get(lp.bus), "channels", None))
        for name, s in self.sensors.items():
            SIM_LINES.setdefault(s.bus, {})[s.unit] = self.sensor_node(name)
        return self

    def sensor_nodes(self) -> dict[int, SensorNode]:
        """The sensors as nodes by unit id (for the pty and TCP servers of `rig sim`)."""
        return {s.unit: self.sensor_node(n) for n, s in self.sensors.items()}
