"""The front door: a config file in, predictions, plans, previews and maps out.

    import rig
    cfg = rig.load("configs/studio.toml")
    p = rig.predict(cfg)                   # p.as_dict() is what `rig predict --json` prints
    r = rig.plan(cfg)                      # r.settings, r.as_dict() as `rig plan --json`
    rig.render(cfg, camera="main", settings=r.settings).save("preview.png")
    rig.grid_map(cfg, surface="stage", settings=r.settings).save("stage.png")

Every command of the CLI calls these. Options are keyword-only; ``settings`` is a
:class:`rig.settings.Settings`, a mapping lamp name → :class:`twin.scene.LampSetting`, or the
path of a settings file (None: the config's own). Bad input raises
:class:`rig.errors.ConfigError` with the one-line message the CLI prints; warnings about the
config (e.g. a mesh's dropped faces) are :class:`rig.errors.ConfigWarning` warnings.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator, Mapping
from contextlib import contextmanager
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING, Literal

from rig.calibration import calibrated
from rig.config import Config, load_config
from rig.errors import ConfigError
from rig.results import Mapped, Planned, Predicted, Rendered
from rig.settings import load_settings
from twin.fidelity import LEVELS, SetGeometry
from twin.scene import LampSetting, Scene

if TYPE_CHECKING:
    from twin.prediction import Prediction
    from twin.render.camera import Camera

SettingsLike = Mapping[str, LampSetting] | str | Path | None
#: progress: True for a bar on a terminal's stderr, or a callback (done, total)
ProgressLike = bool | Callable[[int, int], None] | None
#: points per chunk of a map (a task on a cluster)
MAP_CHUNK = 2048
#: the most subpixels per axis a preview takes
MAX_AA = 8


def load(path: str | Path, *, calibration: str | Path | None = None) -> Config:
    """Read and validate the TOML config at ``path``, with its calibration applied: the
    ``calibration`` file given, else the config's ``[calibration] file``, else none."""
    return calibrated(load_config(path), None if calibration is None else str(calibration))


def scene_at(cfg: Config, settings: SettingsLike = None, tolerance: float | None = None,
             ) -> Scene:
    """The config's scene at ``settings`` (see the module), each photometric lamp with the
    intensity model chosen for ``tolerance`` (None: the config's [scene] tolerance; see
    :func:`lamp_models`)."""
    return lamp_models(cfg, _settled(cfg, settings), tolerance)[0]


def _settled(cfg: Config, settings: SettingsLike) -> Scene:
    if settings is None:
        return cfg.scene
    if isinstance(settings, str | Path):
        settings = load_settings(settings, cfg.scene)
    return cfg.scene.with_settings(settings)


def lamp_models(cfg: Config, scene: Scene, tolerance: float | None = None,
                ) -> tuple[Scene, tuple[str, ...]]:
    """``scene`` with each photometric lamp's ``photometry_model`` resolved to its table or
    its Warn surrogate (:mod:`twin.photometry.models`; "auto" against ``tolerance``, else the
    config's [scene] tolerance), and one line per such lamp saying which and why."""
    if not any(lp.photometry is not None for lp in scene.lamps):
        return scene, ()
    from twin.photometry.models import choose_models, explain

    tol = tolerance if tolerance is not None else cfg.geometry.tolerance
    resolved, choices = choose_models(scene, tol)
    return resolved, tuple(explain(choices))


def predict(cfg: Config, *, settings: SettingsLike = None, fidelity: str | None = None,
            tolerance: float | None = None, samples: int | None = None,
            bounces: int | str | None = None, seed: int = 0, explain: bool = False,
            scheduler: str | None = None) -> Predicted:
    """The illuminance [lx] at the config's targets, at ``settings``.

    With no option the config decides the model: its set geometry and [scene] keys, else the
    direct Warn model. ``fidelity`` "direct" | "shadows" | "soft" | "bounce" (with a
    ``tolerance``: the highest level allowed); ``tolerance`` a relative error in (0, 1): the
    cheapest model that meets it; ``samples`` disc samples per lamp–target pair; ``bounces``
    diffuse bounces (an integer or "auto"); ``seed`` of every random sample; ``explain``
    asks for what was modelled and why (``.explanation``); ``scheduler`` computes it as
    one task on a Dask cluster (``local``, ``local:N``, ``tcp://HOST:8786``;
    :mod:`rig.cluster`), the same numbers as in this process."""
    from twin.prediction import predict as direct

    scene, models = lamp_models(cfg, _settled(cfg, settings), tolerance)
    geo = cfg.geometry
    asked = any(v is not None for v in (fidelity, samples, bounces, tolerance)) or explain
    if not (asked or geo.mesh.n_faces > 0 or geo.fidelity != "direct"
            or geo.tolerance is not None):
        return Predicted(direct(scene), scene, models)
    if scheduler is not None:
        from rig.cluster import call_on_cluster

        _at_fidelity(scene, geo, fidelity, tolerance, samples, bounces, seed, check=True)
        return Predicted(call_on_cluster(scheduler, (scene, geo), _at_fidelity_of, fidelity,
                                         tolerance, samples, bounces, seed), scene, models)
    return Predicted(_at_fidelity(scene, geo, fidelity, tolerance, samples, bounces, seed),
                     scene, models)


def _at_fidelity_of(job: tuple[Scene, SetGeometry], *args):
    """:func:`_at_fidelity` of a (scene, geometry) job (a task on a cluster's worker)."""
    return _at_fidelity(*job, *args)


def _at_fidelity(scene: Scene, geo: SetGeometry, fidelity: str | None,
                 tolerance: float | None, samples: int | None, bounces: int | str | None,
                 seed: int, check: bool = False):
    """The prediction at fidelity (``check``: only check the options)."""
    from twin.fidelity import predict_at_fidelity

    level, n, k, tol = _fidelity_options(geo, fidelity, tolerance, samples, bounces)
    if check:
        return None
    return predict_at_fidelity(scene, geo, level, samples=n, bounces=k, tolerance=tol,
                               seed=seed)


def _fidelity_options(geo: SetGeometry, fidelity: str | None, tolerance: float | None,
                      samples: int | None, bounces: int | str | None):
    """(level, samples, bounces, tolerance) from the options and the config's [scene] keys,
    each checked (ConfigError naming the option)."""
    tol = geo.tolerance if tolerance is None else tolerance
    if tol is not None:
        check_tolerance(tol)
    level = _level(fidelity) or ("bounce" if tolerance is not None else geo.fidelity)
    n = geo.samples if samples is None else check_samples(samples)
    k = geo.bounces if bounces is None else _bounces(bounces)
    return level, n, k, tol


def plan(cfg: Config, *, fidelity: str | None = None, tolerance: float | None = None,
         samples: int | None = None, seed: int = 0) -> Planned:
    """Dimmer levels, doors and cones that meet the config's brief as well as the rig allows.

    ``fidelity`` the level to plan at (None: the config's [scene] ``fidelity``; "bounce"
    plans at "soft"); ``tolerance`` plans at the cheapest level that meets this relative
    error for the set and targets (``fidelity`` then the highest allowed), and says why;
    ``samples`` disc samples per probe–lamp pair at the soft level; ``seed`` of the disc
    samples (the same seed gives the same plan). An infeasible brief is not an error: the
    result says what is missed and why."""
    from twin.plan import plan as search

    level, choice = _level(fidelity), None
    if samples is not None:
        check_samples(samples)
    if tolerance is not None:
        chosen, need, why = level_for_tolerance(cfg, tolerance, level or "bounce", samples,
                                                seed)
        choice = {"tolerance": tolerance, "level": chosen, "samples": need, "why": list(why)}
        level = chosen
        samples = samples if samples is not None else need
    geo = cfg.geometry
    # photometric lamps: the planner searches and reports with the models chosen here
    scene = scene_at(cfg, None, tolerance)
    res = search(scene, cfg.brief, geo, level or geo.fidelity, samples=samples, seed=seed)
    return Planned(res, cfg, choice, samples, seed)


def predict_as_planned(planned: Planned, settings: Mapping[str, LampSetting]) -> Predicted:
    """The prediction with ``settings`` (e.g. what the devices report) changed from the
    plan's, at the level, samples and seed ``planned`` was predicted at, so the two compare
    like with like."""
    cfg = planned.config
    choice = planned.fidelity_choice or {}
    scene = scene_at(cfg, planned.result.settings, choice.get("tolerance"))
    scene = scene.with_settings(settings)
    return Predicted(predict_at_level(cfg, scene, planned.result.fidelity,
                                      samples=planned.samples, seed=planned.seed), scene)


def predict_at_level(cfg: Config, scene: Scene, level: str, *, samples: int | None = None,
                     seed: int = 0) -> Prediction:
    """The twin's prediction for ``scene`` (the config's at other settings, or other targets)
    among the config's set at the fidelity ``level``, with ``samples`` disc samples per pair
    (None: the config's) drawn with ``seed``."""
    from twin.fidelity import predict_at_fidelity
    from twin.prediction import predict as direct

    if level == "direct":
        return direct(scene)
    geo = cfg.geometry
    n = geo.samples if samples is None else samples
    return predict_at_fidelity(scene, geo, level, samples=n, seed=seed)


def level_for_tolerance(cfg: Config, tolerance: float, highest: str = "bounce",
                        samples: int | None = None, seed: int = 0,
                        ) -> tuple[str, int | None, tuple[str, ...]]:
    """The cheapest fidelity level (at most ``highest``) that meets the relative
    ``tolerance`` for this config's set and targets, the disc samples per pair it needs at
    the soft level (None: no disc sampled), and why: the chooser of
    :func:`twin.fidelity.predict_at_fidelity` run on the rig with every lamp at full output
    and its cone, doors and flaps open — every pair any plan could light — so the level holds
    for whatever settings the planner then finds."""
    from twin.fidelity import predict_at_fidelity

    check_tolerance(tolerance)
    geo = cfg.geometry
    wide = replace(cfg.scene, lamps=tuple(
        replace(lp, level=1.0, cone=None, cone_soft=0.0, doors=None, flaps=None)
        for lp in cfg.scene.lamps))
    n = geo.samples if samples is None else check_samples(samples)
    pred = predict_at_fidelity(wide, geo, highest, n, None, tolerance, seed=seed)
    return pred.fidelity, pred.choices.get("soft_samples") or None, pred.explanation


def render(cfg: Config, camera: str | None = None, *, settings: SettingsLike = None,
           fidelity: str | None = None, samples: int | None = None,
           exposure: float | str | None = None, resolution: str | tuple[int, int] | None = None,
           aa: int = 1, specular: Literal["blinn", "phong"] = "blinn", seed: int = 0,
           progress: ProgressLike = None) -> Rendered:
    """A ray-traced preview of the set through the [[cameras]] ``camera`` (None: the first),
    luminance in cd/m², at ``settings``.

    ``fidelity`` the shadow model (default: the config's); ``samples`` disc samples per
    pixel–lamp pair (soft; default 16); ``exposure`` the luminance [cd/m²] shown as white or
    "auto" (default: the camera's); ``resolution`` "WxH" or (W, H) [px] instead of the
    camera's; ``aa`` s × s rays per pixel (1..8); ``specular`` the highlight model."""
    from twin.render import RenderOptions
    from twin.render import render as trace

    scene = scene_at(cfg, settings)
    geo = cfg.geometry
    if geo.mesh.n_faces == 0:
        raise ConfigError("has no set geometry to look at: add [[scene.meshes]]",
                          file=cfg.path, where="[scene]")
    cam = camera_of(cfg, camera, exposure, resolution)
    if samples is not None:
        check_samples(samples)
    if not 1 <= aa <= MAX_AA:
        raise ConfigError(f"must be 1..{MAX_AA}, got {aa}", key="--aa")
    # previews keep a fixed bounce count for "auto" (the [scene] default): 3 bounces, not
    # the unbiased gather of rig predict
    opt = RenderOptions(level=_level(fidelity) or geo.fidelity, samples=samples or 16,
                        bounces=geo.bounces if geo.bounces is not None else 3,
                        subpixels=aa, seed=seed, specular=specular)
    with _progress(f"render {cam.name}", progress) as tick:
        return Rendered(trace(scene, geo.mesh, cam, opt, progress=tick), scene)


def camera_of(cfg: Config, name: str | None, exposure: float | str | None = None,
              resolution: str | tuple[int, int] | None = None) -> Camera:
    """The config's camera ``name`` (None: the first) with an ``exposure`` [cd/m²] or "auto"
    and a ``resolution`` ("WxH" or (W, H) [px]) instead of its own."""
    cams = cfg.cameras
    if name is None and cams:
        name = next(iter(cams))
    if name not in cams:
        known = ", ".join(cams) or "none: add a [[cameras]] table"
        raise ConfigError(f"no camera '{name}' (cameras: {known})", file=cfg.path,
                          key="--camera")
    cam = cams[name]
    if exposure == "auto":
        cam = replace(cam, white_cd_m2=None)
    elif exposure is not None:
        cam = replace(cam, white_cd_m2=_white(exposure))
    if resolution is not None:
        w, h = _resolution(resolution)
        cam = replace(cam, width=w, height=h)
    return cam


def _white(exposure: float | str) -> float:
    try:
        white = float(exposure)
    except ValueError:
        white = math.nan
    if not (math.isfinite(white) and white > 0):
        raise ConfigError(f"must be a luminance > 0 [cd/m²] or 'auto', got '{exposure}'",
                          key="--exposure")
    return white


def _resolution(res: str | tuple[int, int]) -> tuple[int, int]:
    try:
        w, h = (int(x) for x in (res.lower().split("x") if isinstance(res, str) else res))
        if w < 1 or h < 1:
            raise ValueError
    except (ValueError, TypeError):
        raise ConfigError(f"must be WIDTHxHEIGHT like 640x360, got '{res}'",
                          key="--resolution") from None
    return w, h


def grid_map(cfg: Config, surface: str, *, settings: SettingsLike = None,
             fidelity: str | None = None, samples: int | None = None,
             spacing: float | None = None, levels: tuple[float, ...] | None = None,
             seed: int = 0, progress: ProgressLike = None, tolerance: float | None = None,
             bounces: int | str | None = None, scheduler: str | None = None,
             chunk: int | None = None) -> Mapped:
    """The illuminance [lx] over a calculation surface at ``settings``: a [[grids]] name or
    a [[scene.meshes]] name (its faces facing up, or its largest face); ``spacing`` [m]
    replaces the grid's own (default EN 12464-1). ``fidelity``, ``samples``, ``tolerance``
    and ``bounces`` as in :func:`predict`; ``levels`` the figure's contour levels [lx]
    (default: the grid's); ``scheduler`` computes the points on a Dask cluster
    (:mod:`rig.cluster`) in tasks of ``chunk`` points (default 2048): the same numbers, bit
    for bit, in this process, on any number of workers and with any chunk (every point's
    random numbers come from ``seed`` and its index)."""
    from rig.cluster import check_chunk, map_runner
    from rig.grids import grid_for
    from twin.maps import grid_illuminance

    scene = scene_at(cfg, settings)
    if spacing is not None and not spacing > 0:
        raise ConfigError(f"must be > 0, got {spacing:g}", key="--spacing")
    try:
        spec = grid_for(cfg, surface, spacing)
    except KeyError:
        grids = ", ".join(cfg.grids) or "none"
        raise ConfigError(f"no grid or mesh named '{surface}' (grids: {grids})",
                          file=cfg.path, key="--surface") from None
    except ValueError as exc:
        key = "--spacing" if spacing is not None and "spacing" in str(exc) else "--surface"
        raise ConfigError(str(exc), file=cfg.path, key=key) from None
    if levels is not None:
        levels = check_levels(levels)
    geo = cfg.geometry
    level, n, k, tol = _fidelity_options(geo, fidelity, tolerance, samples, bounces)
    check_chunk(chunk)
    with (_progress(f"map {surface}", progress, "points") as tick,
          map_runner(scheduler) as runner):
        res = grid_illuminance(scene, spec.grid, geo, level, samples=n, bounces=k, seed=seed,
                               progress=tick, chunk=chunk or MAP_CHUNK, tolerance=tol,
                               runner=runner)
    return Mapped(res, levels or spec.levels, cfg.scene.targets)


def check_samples(samples: int) -> int:
    """``samples`` if it is a count of disc samples (>= 1), else ConfigError."""
    if samples < 1:
        raise ConfigError(f"must be >= 1, got {samples}", key="--samples")
    return samples


def check_tolerance(tolerance: float) -> float:
    """``tolerance`` if it is a relative error in (0, 1), else ConfigError."""
    if not 0.0 < tolerance < 1.0:
        raise ConfigError(f"must lie in (0, 1), got {tolerance:g}", key="--tolerance")
    return tolerance


def check_levels(levels: tuple[float, ...]) -> tuple[float, ...]:
    """Contour levels [lx]: increasing, at least one, else ConfigError."""
    vals = tuple(float(x) for x in levels)
    if not vals or any(b <= a for a, b in zip(vals, vals[1:], strict=False)):
        raise ConfigError("must be increasing illuminances [lx]", key="--levels")
    return vals


def _level(fidelity: str | None) -> str | None:
    if fidelity is not None and fidelity not in LEVELS:
        raise ConfigError(f"unknown fidelity level '{fidelity}' ({', '.join(LEVELS)})",
                          key="--fidelity")
    return fidelity


def _bounces(bounces: int | str) -> int | None:
    """An integer >= 0, or None for "auto"."""
    if bounces == "auto":
        return None
    if isinstance(bounces, int) and bounces >= 0:
        return bounces
    if isinstance(bounces, str) and bounces.isdigit():
        return int(bounces)
    raise ConfigError(f"must be an integer >= 0 or 'auto', got '{bounces}'", key="--bounces")


@contextmanager
def _progress(label: str, progress: ProgressLike, unit: str | None = None,
              ) -> Iterator[Callable[[int, int], None] | None]:
    """The progress callback for ``progress`` (see :data:`ProgressLike`); ``unit`` names
    the work units for the bar (it then shows counts and the rate)."""
    if progress is True:
        from rig.progress import Progress

        with Progress(label, unit=unit) as bar:
            yield bar.update
    else:
        yield progress if callable(progress) else None
