"""Predict the illuminance [lx] the rig produces at the config's targets."""

from __future__ import annotations

import argparse
import json
import sys
import warnings

from rig.calibration import add_calibration_argument, calibrated
from rig.config import load_config
from rig.errors import ConfigWarning
from rig.report import prediction_json, prediction_table
from rig.settings import load_settings


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("config", help="rig config (TOML)")
    p.add_argument("--settings", metavar="FILE",
                   help="settings JSON (level, cone_deg, flaps, doors_deg per lamp) to apply")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    # fidelity (docs/fidelity.md); defaults come from the config's [scene] keys
    p.add_argument("--fidelity", choices=("direct", "shadows", "soft", "bounce"),
                   help="model level (with --tolerance: the highest level allowed)")
    p.add_argument("--samples", type=int, metavar="N", help="disc samples per lamp-target pair")
    p.add_argument("--bounces", metavar="K", help="diffuse bounces (an integer, or 'auto')")
    p.add_argument("--tolerance", type=float, metavar="REL",
                   help="relative tolerance: model only what this scene requires to meet it")
    p.add_argument("--explain", action="store_true", help="say what was modelled and why")
    p.add_argument("--seed", type=int, default=0, help="seed of every random sample")
    add_calibration_argument(p)


def run(args: argparse.Namespace) -> int:
    from twin.prediction import predict

    with warnings.catch_warnings(record=True) as caught:  # e.g. a mesh's dropped faces
        warnings.simplefilter("always", ConfigWarning)
        cfg = calibrated(load_config(args.config), args.calibration)
    for w in caught:
        print(f"rig: warning: {w.message}", file=sys.stderr)
    scene = cfg.scene
    if args.settings:
        scene = scene.with_settings(load_settings(args.settings, scene))
    geometry = cfg.sections.get("scene")
    if _fidelity_asked(args, geometry):
        pred = _predict_at_fidelity(args, scene, geometry)
    else:
        pred = predict(scene)
    if args.json:
        print(json.dumps(prediction_json(pred, scene), indent=2))
    else:
        print(prediction_table(pred, scene))
        if args.explain:
            print("\n".join(getattr(pred, "explanation", ()) or ("direct: Warn model, no "
                                                                 "occlusion",)))
    return 0


def _fidelity_asked(args: argparse.Namespace, geometry: object) -> bool:
    from twin.fidelity import SetGeometry

    cli = any(getattr(args, k) is not None for k in ("fidelity", "samples", "bounces",
                                                      "tolerance"))
    cfg = isinstance(geometry, SetGeometry) and (
        geometry.mesh.n_faces > 0 or geometry.fidelity != "direct"
        or geometry.tolerance is not None)
    return cli or cfg or args.explain


def _predict_at_fidelity(args: argparse.Namespace, scene, geometry):
    from rig.errors import ConfigError
    from twin.fidelity import SetGeometry, predict_at_fidelity

    g = geometry if isinstance(geometry, SetGeometry) else SetGeometry()
    tol = g.tolerance if args.tolerance is None else args.tolerance
    if tol is not None and not 0.0 < tol < 1.0:
        raise ConfigError(f"must lie in (0, 1), got {tol:g}", key="--tolerance")
    level = args.fidelity or ("bounce" if args.tolerance is not None else g.fidelity)
    samples = g.samples if args.samples is None else args.samples
    if samples < 1:
        raise ConfigError(f"must be >= 1, got {samples}", key="--samples")
    bounces = g.bounces
    if args.bounces is not None:
        if args.bounces == "auto":
            bounces = None
        elif args.bounces.isdigit():
            bounces = int(args.bounces)
        else:
            raise ConfigError(f"must be an integer >= 0 or 'auto', got '{args.bounces}'",
                              key="--bounces")
    return predict_at_fidelity(scene, g, level, samples=samples, bounces=bounces,
                               tolerance=tol, seed=args.seed)
