"""Render a preview of the set through one of the config's [[cameras]] (PNG, luminance).

The image is ray traced through the twin's full model (ambient, diffuse, specular, every
lamp's beam, colour and gels, transparency with refraction, shadows at the fidelity level).
The luminance shown as white is stated on the command line and in the PNG's metadata, so
two previews with the same exposure compare honestly.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import warnings
from dataclasses import replace

from rig.calibration import add_calibration_argument, calibrated
from rig.config import Config, geometry_of, load_config
from rig.errors import ConfigError, ConfigWarning
from rig.progress import Progress
from rig.settings import load_settings

LEVELS = ("direct", "shadows", "soft", "bounce")


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("config", help="rig config (TOML) with [[cameras]] and [[scene.meshes]]")
    p.add_argument("--camera", metavar="NAME",
                   help="a [[cameras]] name (default: the config's first camera)")
    p.add_argument("--out", required=True, metavar="PNG", help="the preview to write")
    p.add_argument("--settings", metavar="FILE", help="settings JSON to apply first")
    p.add_argument("--fidelity", choices=LEVELS, help="shadow model (default: the config's)")
    p.add_argument("--samples", type=int, metavar="N",
                   help="soft: disc samples per pixel-lamp pair (default 16)")
    p.add_argument("--exposure", metavar="CD_M2",
                   help="luminance [cd/m²] shown as white, or 'auto' (default: the camera's)")
    p.add_argument("--resolution", metavar="WxH", help="override the camera's resolution")
    p.add_argument("--aa", type=int, default=1, metavar="S",
                   help="antialiasing: S x S rays per pixel (default 1)")
    p.add_argument("--specular", choices=("blinn", "phong"), default="blinn",
                   help="highlight model: Blinn's halfway vector N·H or Phong's V·R")
    p.add_argument("--lamps", action="store_true",
                   help="mark the lamps in view (ring and name; an overlay, not light)")
    p.add_argument("--seed", type=int, default=0, help="seed of every random sample")
    p.add_argument("--json", action="store_true", help="print one JSON object (no progress)")
    add_calibration_argument(p)


def load(path: str, calibration: str | None = None) -> Config:
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", ConfigWarning)
        cfg = load_config(path)
    for w in caught:
        print(f"rig: warning: {w.message}", file=sys.stderr)
    return calibrated(cfg, calibration)


def scene_of(cfg: Config, settings: str | None):
    scene = cfg.scene
    if settings:
        scene = scene.with_settings(load_settings(settings, scene))
    return scene


def camera_of(cfg: Config, name: str | None, exposure: str | None = None,
              resolution: str | None = None):
    """The camera ``name`` (None: the config's first) with the command line's overrides."""
    cams = cfg.sections.get("cameras") or {}
    if name is None and cams:
        name = next(iter(cams))
    if name not in cams:
        known = ", ".join(cams) or "none: add a [[cameras]] table"
        raise ConfigError(f"no camera '{name}' (cameras: {known})", file=cfg.path,
                          key="--camera")
    cam = cams[name]
    if exposure is not None:
        if exposure == "auto":
            cam = replace(cam, white_cd_m2=None)
        else:
            try:
                white = float(exposure)
            except ValueError:
                white = math.nan
            if not (math.isfinite(white) and white > 0):
                raise ConfigError(f"must be a luminance > 0 [cd/m²] or 'auto', got "
                                  f"'{exposure}'", key="--exposure")
            cam = replace(cam, white_cd_m2=white)
    if resolution is not None:
        try:
            w, h = (int(x) for x in resolution.lower().split("x"))
            if w < 1 or h < 1:
                raise ValueError
        except ValueError:
            raise ConfigError(f"must be WIDTHxHEIGHT like 640x360, got '{resolution}'",
                              key="--resolution") from None
        cam = replace(cam, width=w, height=h)
    return cam


def render_config(cfg: Config, camera: str | None, *, settings: str | None = None,
                  fidelity: str | None = None, samples: int | None = None,
                  exposure: str | None = None, resolution: str | None = None, aa: int = 1,
                  seed: int = 0, progress: bool = True, specular: str = "blinn"):
    """Render a loaded config's camera (used by `rig render` and the plan report)."""
    from twin.render import RenderOptions, render

    scene = scene_of(cfg, settings) if isinstance(settings, str | type(None)) else \
        cfg.scene.with_settings(settings)
    geo = geometry_of(cfg)
    if geo.mesh.n_faces == 0:
        raise ConfigError("has no set geometry to look at: add [[scene.meshes]]",
                          file=cfg.path, where="[scene]")
    cam = camera_of(cfg, camera, exposure, resolution)
    if samples is not None and samples < 1:
        raise ConfigError(f"must be >= 1, got {samples}", key="--samples")
    if aa < 1 or aa > 8:
        raise ConfigError(f"must be 1..8, got {aa}", key="--aa")
    # previews keep a fixed bounce count for "auto" (now the [scene] default): the 3 bounces
    # a config without the key had before, not the unbiased gather of rig predict
    opt = RenderOptions(level=fidelity or geo.fidelity, samples=samples or 16,
                        bounces=geo.bounces if geo.bounces is not None else 3,
                        subpixels=aa, seed=seed, specular=specular)
    with Progress(f"render {cam.name}", enabled=progress) as bar:
        return render(scene, geo.mesh, cam, opt, progress=bar.update)


def run(args: argparse.Namespace) -> int:
    from rig.figures import png_bytes, preview_metadata, write_file

    cfg = load(args.config, args.calibration)
    if args.camera is None and cfg.sections.get("cameras"):
        cams = list(cfg.sections["cameras"])
        print(f"rig: note: no --camera: using the first camera, '{cams[0]}' (cameras: "
              f"{', '.join(cams)})", file=sys.stderr)
    res = render_config(cfg, args.camera, settings=args.settings, fidelity=args.fidelity,
                        samples=args.samples, exposure=args.exposure,
                        resolution=args.resolution, aa=args.aa, seed=args.seed,
                        progress=not args.json, specular=args.specular)
    img = res.image()
    if args.lamps:
        from rig.figures import annotate_lamps

        img = annotate_lamps(img, res.camera, scene_of(cfg, args.settings).lamps)
    write_file(args.out, png_bytes(img, preview_metadata(res, res.level)))
    cam = res.camera
    rate = res.rays_total / res.seconds if res.seconds > 0 else 0.0
    if args.json:
        print(json.dumps({"out": args.out, "camera": cam.name, "width": cam.width,
                          "height": cam.height, "fidelity": res.level,
                          "white_cd_m2": res.white_cd_m2, "tone": res.tone,
                          "rays": res.rays, "seconds": round(res.seconds, 3),
                          "explanation": list(res.explanation)}, indent=2))
    else:
        print(f"{args.out}: {cam.width}x{cam.height}, camera {cam.name}, fidelity {res.level}, "
              f"white = {res.white_cd_m2:.4g} cd/m² ({res.tone}); {res.rays_total:,} rays in "
              f"{res.seconds:.2f} s ({rate / 1e6:.2f} M rays/s)")
    return 0
