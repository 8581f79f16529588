"""Plan dimmer levels, doors and cones that meet the config's lighting brief.

Prints the lamps' settings and, per wish, what was asked and what the rig will produce;
``--out`` writes the settings JSON that `rig predict --settings` and `rig apply` read.
An infeasible brief is not an error: the best compromise is shown with what is missed and why.
``--fidelity`` plans with the set's shadows (default: the config's [scene] ``fidelity``);
``--tolerance REL`` plans at the cheapest level that meets REL for this set, and says why.
"""

from __future__ import annotations

import argparse

from rig import api
from rig.calibration import add_calibration_argument
from rig.commands.common import load, print_json
from rig.outfile import check_data_name


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("config", help="rig config (TOML) with targets' lux wishes and a [brief]")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--out", metavar="FILE", help="write the settings JSON here")
    p.add_argument("--fidelity", choices=("direct", "shadows", "soft", "bounce"),
                   help="model level to plan at (default: the config's [scene] fidelity); "
                   "bounce plans at soft")
    p.add_argument("--tolerance", type=float, metavar="REL", help="plan at the cheapest level "
                   "that meets this relative tolerance for the set and targets (with "
                   "--fidelity: the highest level allowed), and say why")
    p.add_argument("--samples", type=int, metavar="N", help="disc samples per probe-lamp pair "
                   "at the soft level (default: the config's [scene] samples)")
    p.add_argument("--seed", type=int, default=0, help="seed of the disc samples (the same "
                   "seed gives the same plan)")
    p.add_argument("--report", metavar="HTML", help="write a self-contained HTML report: "
                   "wishes vs prediction, settings, maps, previews (rig/report_html.py)")
    add_calibration_argument(p)


def run(args: argparse.Namespace) -> int:
    check_data_name(args.out, "--out", "JSON")
    check_data_name(args.report, "--report", "HTML")
    cfg = load(args.config, args.calibration)
    r = api.plan(cfg, fidelity=args.fidelity, tolerance=args.tolerance, samples=args.samples,
                 seed=args.seed)
    if args.out:
        r.settings.save(args.out)
    if args.report:
        r.save_report(args.report, progress=not args.json)
    if args.json:
        print_json(r.as_dict())
    else:
        print(r.table())
    return 0
