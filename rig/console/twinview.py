"""What the twin says about the console's state: target lux, the preview, the lux map.

Two worker threads follow the console's state version. For each new state one predicts the
illuminance [lx] at every target (the live output and, in blind, the cue being edited);
the other renders the preview through the chosen camera and the chosen grid's false-colour
map, so a picture being made never holds up the lux of a newer state.
While the state changes faster than :data:`DRAG_S` apart (a fader drag; for the pictures
also changes closer than a full picture takes to make) the work is
coarse: the targets at no more than the "shadows" level, the preview at a quarter of the
camera's resolution, at most one picture every :data:`FRAME_S` and at most half of the
time on pictures (the targets and the rig first); once the drag has
stopped for :data:`DRAG_S` the same state is done in full (the config's fidelity, the
camera's resolution). A newer state always wins: each worker takes the newest state when
it starts a step.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from rig import api
from rig.config import Config
from rig.errors import ConfigError
from twin.scene import Scene

#: [s] changes closer than this are a drag (coarse); this long after the last, full
DRAG_S = 0.35
#: coarse previews: this fraction of the camera's width and height, at least MIN_W wide
COARSE = 0.25
MIN_W = 96
COARSE_LEVELS = ("direct", "shadows")
#: [s] while dragging, at most one picture this often (10/s), the rest of the time for
#: the targets and the rig
FRAME_S = 0.1
#: [s] while dragging, the false-colour map at most this often: it costs ~4x a coarse
#: preview (4000 points against 160x90 pixels), and the preview is what follows the hand
MAP_S = 0.4


@dataclass
class View:
    """What the twin shows of one state: ``version`` of the state, ``coarse`` or full,
    ``lux`` / ``lux_err`` [lx] per target, the preview and map PNGs (None: nothing to
    show) and the map's ``stats`` and colour-scale top ``map_max`` [lx]."""

    version: int = -1  # of the state the lux belong to
    coarse: bool = True
    fidelity: str = "direct"
    lux: dict[str, float] = field(default_factory=dict)
    lux_err: dict[str, float] = field(default_factory=dict)
    blind_lux: dict[str, float] | None = None
    blind_err: dict[str, float] | None = None  # the blind cue's lux_err [lx]
    preview: bytes | None = None
    preview_version: int = -1
    preview_coarse: bool = True
    preview_blind: bool = False
    serial: int = 0  # counts the pictures made (a full one of the same state is new)
    map_png: bytes | None = None
    map_stats: dict[str, Any] = field(default_factory=dict)
    map_max: float = 0.0
    problem: str | None = None


@dataclass(frozen=True)
class Wanted:
    """A state to show: its ``version``, the live output ``scene``, the ``blind`` cue's
    scene (None: not in blind), ``camera`` and ``grid`` names (None: none)."""

    version: int
    scene: Scene
    blind: Scene | None
    camera: str | None
    grid: str | None
    changed_at: float


class TwinView:
    """The workers (see the module): one for the targets, one for the pictures, so a
    preview being rendered never holds up the lux of a newer state. ``wanted()`` gives the
    newest state; ``publish(view)`` is called after each step with the view so far."""

    def __init__(self, cfg: Config, wanted: Callable[[], Wanted],
                 publish: Callable[[View], None]) -> None:
        self.cfg, self.wanted, self.publish = cfg, wanted, publish
        self.view = View()
        self.stopping = False
        self.frames = 0  # previews rendered (the benchmark's fps)
        self.view_started = 0.0  # when the last picture was started [s, monotonic]
        self.picture_s = 0.0  # [s] the last coarse picture took
        self.full_s = 0.0  # [s] the last full picture took: changes closer are a drag too
        self.map_at = 0.0  # when the last map was made [s, monotonic]
        self.wakes = (threading.Event(), threading.Event())
        self.threads = (
            threading.Thread(target=self._follow, args=(self.wakes[0], self.targets,
                                                         lambda: DRAG_S),
                             name="rig-serve twin lux", daemon=True),
            threading.Thread(target=self._follow, args=(self.wakes[1], self.pictures,
                                                         lambda: max(DRAG_S, self.full_s)),
                             name="rig-serve twin picture", daemon=True))

    def start(self) -> None:
        for t in self.threads:
            t.start()

    def poke(self) -> None:
        for e in self.wakes:
            e.set()

    def stop(self) -> None:
        self.stopping = True
        self.poke()

    def _follow(self, wake: threading.Event, work: Callable[[Wanted, bool], None],
                window: Callable[[], float]) -> None:
        """Do ``work`` for each newest state: coarse while it changes (changes less than
        ``window()`` [s] apart), once in full after."""
        seen = full = -1
        while not self.stopping:
            w = self.wanted()
            drag_left = w.changed_at + window() - time.monotonic()
            if w.version == seen and (full == w.version or drag_left > 0):
                wake.wait(drag_left if drag_left > 0 else None)
                wake.clear()
                continue
            coarse = drag_left > 0
            try:
                work(w, coarse)
            except Exception as exc:  # noqa: BLE001 - the console goes on without it
                self.view.problem = f"{type(exc).__name__}: {exc}"
                self.publish(self.view)
            seen = w.version
            full = w.version if not coarse else full

    def targets(self, w: Wanted, coarse: bool) -> None:
        """The lux at every target of the live output (and of the blind cue)."""
        level = self.level(coarse)
        names = [t.name for t in w.scene.targets]
        p = api.predict_at_level(self.cfg, w.scene, level)
        blind = blind_err = None
        if w.blind is not None:
            pb = api.predict_at_level(self.cfg, w.blind, level)
            blind = {n: float(x) for n, x in zip(names, pb.lux, strict=True)}
            blind_err = {n: float(x) for n, x in zip(names, pb.lux_err, strict=True)}
        v = self.view
        v.lux = {n: float(x) for n, x in zip(names, p.lux, strict=True)}
        v.lux_err = {n: float(x) for n, x in zip(names, p.lux_err, strict=True)}
        v.blind_lux, v.blind_err, v.coarse, v.fidelity, v.problem = \
            blind, blind_err, coarse, level, None
        v.version = w.version
        self.publish(v)

    def pictures(self, w: Wanted, coarse: bool) -> None:
        """The preview and the map of the live output (or of the blind cue); while
        dragging at most one every :data:`FRAME_S`."""
        if coarse:  # at most half of the time on pictures: the targets and the rig first
            gap = max(FRAME_S, 2.0 * self.picture_s)
            time.sleep(max(0.0, self.view_started + gap - time.monotonic()))
            w = self.wanted()  # the newest state after the pause
        self.view_started = time.monotonic()
        self.picture(w, w.blind if w.blind is not None else w.scene, coarse)
        took = time.monotonic() - self.view_started
        if coarse:
            self.picture_s = took
        else:
            self.full_s = took
        self.publish(self.view)

    def level(self, coarse: bool) -> str:
        lvl = self.cfg.geometry.fidelity
        return lvl if not coarse or lvl in COARSE_LEVELS else "shadows"

    def picture(self, w: Wanted, scene: Scene, coarse: bool) -> None:
        v = self.view
        settings = scene.settings()
        if w.camera is not None:
            cam = self.cfg.cameras[w.camera]
            res = None
            if coarse:
                f = max(COARSE, MIN_W / cam.width)
                res = (max(int(cam.width * f), 1), max(int(cam.height * f), 1))
            img = api.render(self.cfg, w.camera, settings=settings, resolution=res,
                             fidelity=self.level(coarse), samples=4 if coarse else None)
            from rig.figures import png_bytes

            v.preview = png_bytes(img.image())
            v.preview_version, v.preview_coarse = w.version, coarse
            v.preview_blind = w.blind is not None
            self.frames += 1
            v.serial += 1
        if w.grid is not None and not (coarse and time.monotonic() - self.map_at < MAP_S):
            self.map_at = time.monotonic()
            m = api.grid_map(self.cfg, w.grid, settings=settings, fidelity=self.level(coarse),
                             samples=4 if coarse else None)
            v.map_png, v.map_max = false_colour(m.result.lux_2d, self.map_top(w.grid))
            v.map_stats = {k: (round(x, 3) if isinstance(x, float) else x)
                           for k, x in m.stats.items()}
            v.serial += 1

    def map_top(self, grid: str) -> float:
        """The top of the map's colour scale [lx]: 1.25 × the grid's highest contour level
        (a fixed scale, so a change shows as a change of colour), else 500 lx."""
        spec = self.cfg.grids.get(grid)
        levels = getattr(spec, "levels", None) if spec is not None else None
        return 1.25 * float(max(levels)) if levels else 500.0


def false_colour(lux_2d: np.ndarray, top: float, scale: int = 4) -> tuple[bytes, float]:
    """A PNG of ``lux_2d`` [lx] (v up), 0..``top`` lx in the figures' colour map, off-surface
    points grey, each cell ``scale`` × ``scale`` pixels; and ``top``."""
    from matplotlib import colormaps

    from rig.figures import CMAP, png_bytes

    e = np.asarray(lux_2d, float)[::-1]
    rgb = colormaps[CMAP](np.clip(np.nan_to_num(e, nan=0.0) / top, 0.0, 1.0))[..., :3]
    rgb[~np.isfinite(e)] = 0.5
    img = np.repeat(np.repeat((rgb * 255 + 0.5).astype(np.uint8), scale, 0), scale, 1)
    return png_bytes(img), top


def first_camera(cfg: Config) -> str | None:
    """The config's first camera, when it has set geometry to look at."""
    return next(iter(cfg.cameras), None) if cfg.geometry.mesh.n_faces > 0 else None


def check_view(cfg: Config, camera: str | None, grid: str | None,
               where: str = "POST /api/view") -> None:
    """ConfigError naming ``where`` unless ``camera`` and ``grid`` name the config's (None:
    none)."""
    if camera is not None and (camera not in cfg.cameras or first_camera(cfg) is None):
        raise ConfigError(f"no camera '{camera}' to look through (cameras: "
                          f"{', '.join(cfg.cameras) or 'none'})", file=where, key="camera")
    if grid is not None and grid not in cfg.grids:
        raise ConfigError(f"no grid '{grid}' (grids: {', '.join(cfg.grids) or 'none'})",
                          file=where, key="grid")
