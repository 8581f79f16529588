"""The console: the fader state, the cues, the bus workers and the twin, tied together.

Every public method is safe from any thread (one lock); each change bumps the state
``version``, sends the new output to the bus workers (:mod:`.buses`: coalesced, newest
wins) and wakes the twin (:mod:`.twinview`); ``on_change`` is called after anything the
page shows has changed (the WebSocket pushes). Bad input raises
:class:`rig.errors.ConfigError` with the CLI's one-line message, before anything changes.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import replace
from typing import Any

from rig.apply import effective_url, setting_from_twin
from rig.config import Config
from rig.console import model
from rig.console.buses import BusWorker, group_by_bus
from rig.console.cues import Cue, CueStore, check_fade, check_id, check_name
from rig.console.events import EventLog
from rig.console.twinview import TwinView, View, Wanted, check_view, first_camera
from rig.errors import ConfigError
from rig.patch import device_limits
from twin.scene import Scene

FADE_TICK_S = 0.04  # [s] between the steps of a cue's fade (25 per second)


class UnknownCue(ConfigError):
    """A request names a cue the cue file does not have (HTTP 404)."""


class Console:
    """See the module. ``cfg`` the loaded config, ``cue_file`` its cue file, ``backends``
    the --backend URLs (as `rig apply`)."""

    def __init__(self, cfg: Config, cue_file: str, backends: tuple[str, ...]) -> None:
        self.cfg, self.patch, self.backends = cfg, cfg.patch, backends
        self.base = cfg.scene
        self.lock = threading.RLock()
        self.log = EventLog()
        self.log.on_entry = self._changed
        self.cues = CueStore(cue_file, cfg.scene)
        self.faders: Scene = cfg.scene
        self.grand_master, self.blackout = 1.0, False
        self.parks: dict[str, float] = {}
        self.cue: str | None = None
        self.blind: str | None = None
        self.fade: dict[str, Any] | None = None
        self.version, self.changed_at, self.stamp = 0, 0.0, 0
        self.devices: dict[str, dict[str, Any]] = {lp.name: {"reported": None, "online": None}
                                                   for lp in cfg.scene.lamps}
        self.measured: dict[str, float | None] = {}
        self.view = View()
        self.camera, self.grid = first_camera(cfg), next(iter(cfg.grids), None)
        self.on_change: Callable[[], None] | None = None
        self.tolerance = cfg.brief.tolerance
        self.limits = device_limits(cfg)
        self.bus_of = {} if self.patch is None else {  # each lamp's bus after --backend
            n: effective_url(lp, backends) for n, lp in self.patch.lamps.items()}
        self.workers = self._workers()
        self.twin = TwinView(cfg, self._wanted, self._published)
        self._fade_wake = threading.Event()
        self._stopping = False
        self._fader = threading.Thread(target=self._fade_loop, name="rig-serve fades",
                                       daemon=True)

    # -- life ---------------------------------------------------------------------------
    def _workers(self) -> list[BusWorker]:
        if self.patch is None:
            return []
        from rig.sensors import sensors_of

        groups = group_by_bus(self.patch, sensors_of(self.cfg), self.backends)
        return [BusWorker(url, self.patch, self.base, lamps, sensors, self.backends,
                          report=self._report, measured=self._measured, log=self.log.add)
                for url, (lamps, sensors) in groups.items()]

    def start(self) -> None:
        """Read what the devices hold (the faders start there; nothing is sent), then start
        the workers, the twin and the fades."""
        read: dict[str, Any] = {}
        for w in self.workers:
            read.update(w.poll())
        with self.lock:
            got = {}
            for name, p in read.items():
                tw = self.patch.lamps[name].twin_values(p.targets)
                got[name] = setting_from_twin(self.base.lamp(name), tw)
            self.faders = self.base.with_settings(got)
            if got:
                self.log.add("info", "faders start at what the devices report: "
                             + ", ".join(sorted(got)) + "; nothing sent")
        for w in self.workers:
            w.start()
        self.twin.start()
        self._fader.start()
        self._bump(send=False)

    def close(self, timeout_s: float = 30.0) -> tuple[dict[str, dict[str, Any]], int]:
        """Stop: the fades, then each worker once its apply in flight has ended (what waits
        is dropped). Returns what each lamp last took (twin units) and how many requests
        waiting in the slots were dropped."""
        self._stopping = True
        self._fade_wake.set()
        self.twin.stop()
        dropped = 0
        for w in self.workers:
            dropped += w.stop()
        for w in self.workers:
            w.join(timeout_s)
        last: dict[str, dict[str, Any]] = {}
        for w in self.workers:
            for name, dev in w.committed.items():
                last[name] = self.patch.lamps[name].twin_values(dev)
        return last, dropped

    # -- notifications ------------------------------------------------------------------
    def _changed(self) -> None:
        self.stamp += 1
        if self.on_change is not None:
            self.on_change()

    def _report(self, lamp: str, fields: dict[str, Any]) -> None:
        with self.lock:
            dev = self.devices[lamp]
            if all(dev.get(k) == v for k, v in fields.items()):
                return  # a poll that found nothing new pushes nothing
            dev.update(fields)
        self._changed()

    def _measured(self, target: str, lux: float | None) -> None:
        with self.lock:
            if self.measured.get(target, 0.0) == lux:
                return
            self.measured[target] = lux
        self._changed()

    def _published(self, view: View) -> None:
        with self.lock:
            self.view = replace(view)
        self._changed()

    def _wanted(self) -> Wanted:
        with self.lock:
            blind = None
            if self.blind is not None and self.blind in self.cues.cues:
                blind = self.cue_scene(self.cues.cues[self.blind])
            return Wanted(self.version, self.output(), blind, self.camera, self.grid,
                          self.changed_at)

    def output(self) -> Scene:
        """The scene the rig is asked for now."""
        return model.output_scene(self.faders, grand_master=self.grand_master,
                                  blackout=self.blackout, parks=self.parks, patch=self.patch)

    def _bump(self, send: bool = True) -> None:
        """After a change of the state (lock held or not): version, workers, twin, pages."""
        with self.lock:
            self.version += 1
            self.changed_at = time.monotonic()
            out = self.output().settings() if send else None
            dark = self.blackout
        if out is not None:
            for w in self.workers:
                w.submit(out, blackout=dark)
        self.twin.poke()
        self._changed()

    # -- live changes -------------------------------------------------------------------
    def set_lamp(self, name: str, body: Any) -> None:
        """A fader (level, cone_deg, doors_deg, flaps) of lamp ``name``."""
        with self.lock:
            lamp = model.check_change(self.faders, self.base, self.patch, name, body,
                                      f"POST /api/lamps/{name}")
            self.faders = self.faders.with_settings({name: model.full_setting(lamp)})
            if self.fade is not None:
                self.fade["lamps"].discard(name)  # the operator takes this lamp over
        self._bump()

    def set_grand_master(self, value: Any) -> None:
        v = model.check_unit(value, "value", "POST /api/grand_master")
        with self.lock:
            self.grand_master = v
            self.log.add("info", f"grand master {100 * v:.0f} %")
        self._bump()

    def set_blackout(self, on: Any = None) -> None:
        """Blackout on, off, or (``on`` None) the other way."""
        if on is not None and not isinstance(on, bool):
            raise ConfigError(f"must be true or false, got {on!r}", file="POST /api/blackout",
                              key="on")
        with self.lock:
            self.blackout = (not self.blackout) if on is None else on
            self.log.add("info", "blackout" if self.blackout else "blackout released")
        self._bump()

    def park(self, name: str, level: Any) -> None:
        """Hold lamp ``name`` at ``level`` whatever the faders and cues do (None: release)."""
        where = f"POST /api/lamps/{name}/park"
        with self.lock:
            if name not in self.devices:
                raise model.UnknownLamp("no lamp of this name in the config", file=where,
                                        where=f"lamp '{name}'")
            if level is None:
                self.parks.pop(name, None)
                self.log.add("info", f"lamp '{name}' unparked")
            else:
                v = model.check_unit(level, "level", where)
                model.check_change(self.faders, self.base, self.patch, name, {"level": v},
                                   where)
                self.parks[name] = v
                self.log.add("info", f"lamp '{name}' parked at {v:.3f}")
        self._bump()

    def set_view(self, camera: Any, grid: Any) -> None:
        with self.lock:
            check_view(self.cfg, camera, grid)
            self.camera, self.grid = camera, grid
        self._bump(send=False)

    # -- cues ---------------------------------------------------------------------------
    def cue_of(self, cue_id: str) -> Cue:
        cue = self.cues.cues.get(cue_id)
        if cue is None:
            raise UnknownCue(f"no cue '{cue_id}' (cues: {', '.join(self.cues.cues) or 'none'})",
                             file=str(self.cues.path))
        return cue

    def cue_scene(self, cue: Cue) -> Scene:
        """The faders as cue ``cue`` sets them (lamps it does not name keep theirs)."""
        return self.faders.with_settings(cue.lamps)

    def record(self, body: dict[str, Any], where: str = "POST /api/cues") -> Cue:
        """Record the faders as a cue (``id``, ``name``, ``fade_s`` from ``body``)."""
        with self.lock:
            cue_id = check_id(body.get("id", self.cues.next_id()), where)
            lamps = {lp.name: model.full_setting(lp) for lp in self.faders.lamps}
            cue = Cue(cue_id, check_name(body.get("name", ""), where),
                      check_fade(body.get("fade_s", 0.0), where), lamps)
            self.cues.put(cue)
            self.log.add("info", f"cue {cue_id} recorded")
        self._bump(send=False)
        return cue

    def edit_cue(self, cue_id: str, body: dict[str, Any]) -> Cue:
        where = f"PATCH /api/cues/{cue_id}"
        with self.lock:
            cue = self.cue_of(cue_id)
            name = check_name(body.get("name", cue.name), where)
            fade = check_fade(body.get("fade_s", cue.fade_s), where)
            cue.name, cue.fade_s = name, fade
            self.cues.put(cue)
        self._bump(send=False)
        return cue

    def delete_cue(self, cue_id: str) -> None:
        with self.lock:
            self.cue_of(cue_id)
            self.cues.delete(cue_id)
            if self.blind == cue_id:
                self.blind = None
        self._bump(send=False)

    def go(self, cue_id: str | None = None, step: int = 1) -> Cue:
        """Run cue ``cue_id`` with its fade (None: the next one, or with ``step`` -1 the
        previous one: BACK)."""
        with self.lock:
            cue = self.cue_of(cue_id) if cue_id is not None else self.cues.after(self.cue, step)
            if cue is None:
                raise UnknownCue("no cue " + ("after" if step > 0 else "before")
                                 + f" {self.cue or 'the start'}", file=str(self.cues.path))
            end = self.cue_scene(cue)
            model.check_devices(self.base, self.patch,
                                {lp.name: model.full_setting(lp) for lp in end.lamps})
            self.cue = cue.id
            self.log.add("info", f"GO cue {cue.id} {cue.name!r} ({cue.fade_s:g} s)")
            if cue.fade_s <= 0:
                self.faders, self.fade = end, None
            else:
                self.fade = {"cue": cue.id, "start": self.faders, "end": end,
                             "t0": time.monotonic(), "fade_s": cue.fade_s,
                             "lamps": {lp.name for lp in end.lamps}}
                self._fade_wake.set()
        self._bump()
        return cue

    def _fade_loop(self) -> None:
        while not self._stopping:
            with self.lock:
                fade = self.fade
            if fade is None:
                self._fade_wake.wait()
                self._fade_wake.clear()
                continue
            with self.lock:
                if self.fade is not fade:
                    continue
                f = min((time.monotonic() - fade["t0"]) / fade["fade_s"], 1.0)
                now = model.lerp_scene(fade["start"], fade["end"], f)
                keep = {lp.name: model.full_setting(lp) for lp in now.lamps
                        if lp.name in fade["lamps"]}
                self.faders = self.faders.with_settings(keep)
                fade["progress"] = f
                if f >= 1.0:
                    self.fade = None
            self._bump()
            time.sleep(FADE_TICK_S)

    # -- blind --------------------------------------------------------------------------
    def set_blind(self, cue_id: Any) -> None:
        """Edit cue ``cue_id`` blind (None: back to live); the rig does not change."""
        with self.lock:
            if cue_id is not None:
                self.cue_of(str(cue_id))
            self.blind = None if cue_id is None else str(cue_id)
        self._bump(send=False)

    def set_cue_lamp(self, cue_id: str, name: str, body: Any) -> Cue:
        """Change lamp ``name`` in cue ``cue_id`` (blind): nothing is sent."""
        where = f"POST /api/cues/{cue_id}/lamps/{name}"
        with self.lock:
            cue = self.cue_of(cue_id)
            lamp = model.check_change(self.cue_scene(cue), self.base, self.patch, name, body,
                                      where)
            cue.lamps[name] = model.full_setting(lamp)
            self.cues.put(cue)
        self._bump(send=False)
        return cue

    # -- plan ---------------------------------------------------------------------------
    def plan(self, body: dict[str, Any]) -> tuple[Cue, Any]:
        """A new cue from the planner: the brief, or with ``body["wishes"]`` (target → lux)
        in place of its lux wishes; the search starts at the faders."""
        from rig import api
        from rig.console.briefs import edited_brief

        where = "POST /api/plan"
        with self.lock:
            brief = edited_brief(self.cfg, body.get("wishes"), where)
            cfg = replace(self.cfg, scene=self.faders,
                          sections={**self.cfg.sections, "brief": brief})
            cue_id = check_id(body.get("id", self.cues.next_id()), where)
            name = check_name(body.get("name", "plan"), where)
            fade = check_fade(body.get("fade_s", 0.0), where)
        planned = api.plan(cfg)  # outside the lock: the faders go on meanwhile
        with self.lock:
            scene = cfg.scene.with_settings(planned.settings)
            cue = Cue(cue_id, name, fade, {lp.name: model.full_setting(lp)
                                           for lp in scene.lamps})
            self.cues.put(cue)
            self.log.add("info", f"cue {cue_id} planned: {planned.message}")
        self._bump(send=False)
        return cue, planned

    # -- what the page shows ------------------------------------------------------------
    def state(self) -> dict[str, Any]:
        """GET /api/state (docs/console.md)."""
        with self.lock:
            out = self.output()
            v = self.view
            return {"lamps": {lp.name: self._lamp_state(lp, out.lamp(lp.name))
                              for lp in self.faders.lamps},
                    "targets": self._targets(v),
                    "cue": self.cue, "blackout": self.blackout,
                    "grand_master": self.grand_master,
                    "version": self.version, "fade": self._fade_state(),
                    "blind": self._blind_state(v), "cues": [
                        {"id": c.id, "name": c.name, "fade_s": c.fade_s}
                        for c in self.cues.ordered()],
                    "twin": {"version": v.version, "coarse": v.coarse,
                             "fidelity": v.fidelity, "problem": v.problem},
                    "preview": {"camera": self.camera, "version": v.preview_version,
                                "serial": v.serial,
                                "coarse": v.preview_coarse, "blind": v.preview_blind,
                                "cameras": list(self.cfg.cameras) if self.camera else []},
                    "map": {"grid": self.grid, "stats": v.map_stats, "max_lux": v.map_max,
                            "serial": v.serial,
                            "grids": list(self.cfg.grids)},
                    "log_seq": self.log.seq, "patched": self.patch is not None}

    def _lamp_state(self, fader, out) -> dict[str, Any]:
        d = model.lamp_json(fader)
        lp = None if self.patch is None else self.patch.lamps.get(fader.name)
        d.update(self.devices[fader.name])
        d["output"] = out.level
        d["parked"] = self.parks.get(fader.name)
        lim = self.limits.get(fader.name)
        d["device"] = None if lp is None or lim is None else {
            "kind": lp.kind, "bus": self.bus_of[fader.name],
            "level_range": [lp.level_min, lp.level_max],
            "cone_range_deg": lim["cone_deg"] and list(lim["cone_deg"]),
            "doors_range_deg": lim["doors_deg"] and list(lim["doors_deg"]["x_min"])}
        return d

    def _targets(self, v: View) -> dict[str, Any]:
        out = {}
        for t in self.base.targets:
            lux = v.lux.get(t.name)
            met = None if t.lux is None or lux is None else \
                abs(lux - t.lux) <= self.tolerance * t.lux
            out[t.name] = {"lux": lux, "wish": t.lux, "measured": self.measured.get(t.name),
                           "met": met, "lux_err": v.lux_err.get(t.name)}
        return out

    def _fade_state(self) -> dict[str, Any] | None:
        f = self.fade
        return None if f is None else {"cue": f["cue"], "fade_s": f["fade_s"],
                                       "progress": f.get("progress", 0.0)}

    def _blind_state(self, v: View) -> dict[str, Any] | None:
        if self.blind is None or self.blind not in self.cues.cues:
            return None
        cue = self.cues.cues[self.blind]
        scene = self.cue_scene(cue)
        wish = {t.name: t.lux for t in self.base.targets}
        lux, err = v.blind_lux or {}, v.blind_err or {}
        return {"cue": cue.id, "lamps": {lp.name: model.lamp_json(lp) for lp in scene.lamps},
                "targets": {n: {"lux": lux.get(n), "wish": w, "lux_err": err.get(n)}
                            for n, w in wish.items()}}

    def idle(self) -> bool:
        """Every bus worker idle and no fade running (tests, the benchmark)."""
        return self.fade is None and all(w.idle() for w in self.workers)

    def stats(self) -> dict[str, Any]:
        """Counters: applies sent and requests asked per bus, previews rendered."""
        return {"buses": {w.url: {"applies": w.applies, "asked": w.asked,
                                  "waiting": not w.idle()} for w in self.workers},
                "frames": self.twin.frames}
