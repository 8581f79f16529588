"""Predict the illuminance [lx] the rig produces at the config's targets."""

from __future__ import annotations

import argparse

from rig import api
from rig.calibration import add_calibration_argument
from rig.cluster import SCHEDULER_HELP
from rig.commands.common import load, print_json


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("config", help="rig config (TOML)")
    p.add_argument("--settings", metavar="FILE",
                   help="settings JSON (level, cone_deg, flaps, doors_deg per lamp) to apply")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    # fidelity (docs/fidelity.md); defaults come from the config's [scene] keys
    p.add_argument("--fidelity", choices=("direct", "shadows", "soft", "bounce"),
                   help="model level (with --tolerance: the highest level allowed)")
    p.add_argument("--samples", type=int, metavar="N", help="disc samples per lamp-target pair")
    p.add_argument("--bounces", metavar="K",
                   help="diffuse bounces: an integer k (exactly k; lux_err_truncation bounds "
                        "the rest) or 'auto' (unbiased; the default)")
    p.add_argument("--tolerance", type=float, metavar="REL",
                   help="relative tolerance: model only what this scene requires to meet it")
    p.add_argument("--explain", action="store_true", help="say what was modelled and why")
    p.add_argument("--seed", type=int, default=0, help="seed of every random sample")
    p.add_argument("--scheduler", metavar="WHERE", help=SCHEDULER_HELP)
    add_calibration_argument(p)


def run(args: argparse.Namespace) -> int:
    cfg = load(args.config, args.calibration)
    p = api.predict(cfg, settings=args.settings, fidelity=args.fidelity,
                    tolerance=args.tolerance, samples=args.samples, bounces=args.bounces,
                    seed=args.seed, explain=args.explain, scheduler=args.scheduler)
    if args.json:
        print_json(p.as_dict())
    else:
        print(p.table())
        if args.explain:
            print("\n".join(p.explanation))
    return 0
