"""Render a preview of the set through one of the config's [[cameras]] (PNG, luminance).

The image is ray traced through the twin's full model (ambient, diffuse, specular, every
lamp's beam, colour and gels, transparency with refraction, shadows at the fidelity level).
The luminance shown as white is stated on the command line and in the PNG's metadata, so
two previews with the same exposure compare honestly.
"""

from __future__ import annotations

import argparse
import sys

from rig import api
from rig.calibration import add_calibration_argument
from rig.commands.common import load, print_json
from rig.outfile import RASTER, picture_format
from twin.fidelity import LEVELS


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("config", help="rig config (TOML) with [[cameras]] and [[scene.meshes]]")
    p.add_argument("--camera", metavar="NAME",
                   help="a [[cameras]] name (default: the config's first camera)")
    p.add_argument("--out", required=True, metavar="FILE",
                   help="the preview to write; its extension picks the format: "
                        + ", ".join(RASTER))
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


def run(args: argparse.Namespace) -> int:
    picture_format(args.out, "--out", RASTER)  # before the work: nothing written
    cfg = load(args.config, args.calibration)
    img = api.render(cfg, args.camera, settings=args.settings, fidelity=args.fidelity,
                     samples=args.samples, exposure=args.exposure, resolution=args.resolution,
                     aa=args.aa, specular=args.specular, seed=args.seed,
                     progress=not args.json)
    if args.camera is None:  # after the checks, so that an error stays one line
        print(f"rig: note: no --camera: used the first camera, '{img.result.camera.name}' "
              f"(cameras: {', '.join(cfg.cameras)})", file=sys.stderr)
    img.save(args.out, lamps=args.lamps)
    res = img.result
    cam = res.camera
    if args.json:
        print_json({"out": args.out, **img.as_dict()})
    else:
        rate = res.rays_total / res.seconds if res.seconds > 0 else 0.0
        print(f"{args.out}: {cam.width}x{cam.height}, camera {cam.name}, fidelity {res.level}, "
              f"white = {res.white_cd_m2:.4g} cd/m² ({res.tone}); {res.rays_total:,} rays in "
              f"{res.seconds:.2f} s ({rate / 1e6:.2f} M rays/s)")
    return 0
