"""Predict the illuminance [lx] the rig produces at the config's targets."""

from __future__ import annotations

import argparse
import json

from rig.config import load_config
from rig.report import prediction_json, prediction_table
from rig.settings import load_settings


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("config", help="rig config (TOML)")
    p.add_argument("--settings", metavar="FILE",
                   help="settings JSON (level, cone_deg, flaps, doors_deg per lamp) to apply")
    p.add_argument("--json", action="store_true", help="print one JSON object")


def run(args: argparse.Namespace) -> int:
    from twin.illuminance import predict

    cfg = load_config(args.config)
    scene = cfg.scene
    if args.settings:
        scene = scene.with_settings(load_settings(args.settings, scene))
    pred = predict(scene)
    if args.json:
        print(json.dumps(prediction_json(pred, scene), indent=2))
    else:
        print(prediction_table(pred, scene))
    return 0
