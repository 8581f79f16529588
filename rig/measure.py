"""Measuring through the rig: set a state, let the fades settle, read every light sensor.

:func:`measure_sequence` runs the calibration sequence (twin/sequence.py: dark, each lamp
alone at three levels, the config's own cue) through the rig and its ``[[rig.sensors]]``
(`rig calibrate --measure`). A sensor that does not answer, reads an impossible value or
saturates is reported and left out; one that stops answering is not asked again in the same
run (it is never chased). The whole run holds every bus of the rig, and the sensors are read
through the lamps' handles (:func:`rig_session`, :mod:`rig.bussession`).
:func:`simulated_truth` makes the in-process simulated rig's
sensors read a truth config (`--truth`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from rig.apply import Options, apply_settings
from rig.backends import bus_url, patch_buses
from rig.errors import ApplyError, ConfigError
from rig.patch import rig_patch
from rig.sensors import Sensor, SensorBuses, SensorReading, need_sensors, sensor_place
from twin.calibration import Measurement, Readings


def simulated_truth(cfg: Any, truth_path: str | None, backends: tuple[str, ...],
                    seed: int = 0, bias: float = 0.0) -> Any:
    """On the in-process simulated rig: a fresh one whose sensors read the truth at
    ``truth_path`` (default: the config itself), its :class:`rig.sim.world.World` (``bias``:
    each sensor's seeded calibration error, relative 1σ); on any
    other backend None (a truth is refused there: it stands in for the real rig)."""
    if not 0.0 <= bias < 1.0:  # NaN too: a relative 1σ; at 1 a factor 1 + bias·N is often < 0
        raise ConfigError(f"must lie in [0, 1) (a relative 1 sigma), got {bias:g}",
                          key="--sensor-bias")
    buses = patch_buses(cfg.patch) if getattr(cfg, "patch", None) is not None else {}
    sim = bool(backends) and (all(bus_url(b, k, backends).startswith("sim")
                                  for b, k in buses.items()) if buses else
                              all(b.startswith("sim") for b in backends))
    if not sim:
        if truth_path is not None:
            raise ConfigError("needs the simulated rig (--backend sim): a truth file stands "
                              "in for the real rig", key="--truth")
        return None
    from rig.devices.sim import reset_sim
    from rig.sensors import sensors_of
    from rig.sim.world import World, load_truth

    if truth_path is None and not sensors_of(cfg):
        return None
    if truth_path is not None:
        reset_sim()  # a fresh simulated rig for the truth
    truth = load_truth(truth_path, cfg) if truth_path is not None else cfg
    return World(cfg, truth, seed, bias).install_in_process()


@dataclass
class SensorLog:
    """What went wrong with sensors during a run: one sentence per sensor and problem."""

    notes: list[str] = field(default_factory=list)
    silent: set[str] = field(default_factory=set)
    _seen: set[tuple[str, str]] = field(default_factory=set)

    def add(self, r: SensorReading, when: str) -> None:
        kind = (r.problem or "").split(" (")[0]
        if (r.sensor.name, kind) not in self._seen:
            self._seen.add((r.sensor.name, kind))
            self.notes.append(f"sensor '{r.sensor.name}' {r.problem} {when}: left out")
        if r.problem and r.problem.startswith(("did not answer", "refused")):
            self.silent.add(r.sensor.name)


def read_all(buses: SensorBuses, sensors: tuple[Sensor, ...], log: SensorLog, when: str,
             retries: int) -> list[SensorReading]:
    """One reading of every sensor not yet found silent; problems go to ``log``."""
    out = []
    for s in sensors:
        if s.name in log.silent:
            continue
        r = buses.read(s, retries)
        if not r.ok:
            log.add(r, when)
        out.append(r)
    return out


def apply_state(patch: Any, scene: Any, settings: dict, backends: tuple[str, ...]) -> Any:
    """Apply ``settings`` and wait for the fades; a failed apply is an ApplyError."""
    res = apply_settings(patch, scene, settings, Options(backends=backends))
    if not res.success:
        raise ApplyError(res.message, result=res)
    return res


def rig_session(patch: Any, sensors: tuple[Sensor, ...], backends: tuple[str, ...],
                what: str) -> Any:
    """The bus session (:class:`rig.bussession.BusSession`) of a run that applies cues and
    reads sensors in turns: every lamp's and sensor's bus locked for the whole run, one
    handle per line."""
    from rig.apply import effective_url
    from rig.bussession import BusSession
    from rig.sensors import sensor_url

    urls = [effective_url(lp, backends) for lp in patch.lamps.values()]
    return BusSession(urls + [sensor_url(s, backends) for s in sensors], what)


def measure_sequence(cfg: Any, backends: tuple[str, ...]
                     ) -> tuple[Readings, dict[str, Any], tuple[str, ...]]:
    """Run the calibration sequence through the rig: (readings, meter description, notes)."""
    from twin.sequence import design_sequence

    sensors = need_sensors(cfg, "--measure")
    patch = rig_patch(cfg)
    steps = design_sequence(cfg.scene)
    log = SensorLog()
    states, ms = [], []
    with rig_session(patch, sensors, backends, "rig calibrate --measure"), \
            SensorBuses(sensors, backends) as buses:
        for k, st in enumerate(steps):
            apply_state(patch, cfg.scene, st.settings, backends)
            states.append(st.settings)
            for r in read_all(buses, sensors, log, f"in reading #{k + 1} ({st.title})",
                              patch.retries):
                if r.ok:
                    pos, nrm = sensor_place(r.sensor, cfg.scene)
                    ms.append(Measurement(k, r.sensor.name, pos, nrm, float(r.lux),
                                          r.sensor.uncertainty, r.sensor.systematic,
                                          r.sensor.name))
    meter = {"sensors": {s.name: {"class": s.klass, "uncertainty": s.uncertainty,
                                  "systematic": s.systematic} for s in sensors}}
    return Readings(tuple(states), tuple(ms)), meter, tuple(log.notes)


def sensor_lux(cfg: Any, backends: tuple[str, ...]) -> tuple[dict[str, float | None],
                                                            list[str]]:
    """One reading of every sensor that sits at a target, by target name [lx] (None when
    left out), and the sentences about the sensors left out; empty without sensors."""
    from rig.sensors import sensors_of

    sensors = tuple(s for s in sensors_of(cfg) if s.target)
    if not sensors:
        return {}, []
    log = SensorLog()
    with SensorBuses(sensors, backends) as buses:
        got = read_all(buses, sensors, log, "after the cue", rig_patch(cfg).retries)
    return {r.sensor.target: r.lux for r in got}, log.notes
