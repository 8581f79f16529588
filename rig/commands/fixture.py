"""Show what a photometric file (IES .ies or EULUMDAT .ldt) says, and its Warn surrogate."""

from __future__ import annotations

import argparse

from rig.commands.common import print_json
from rig.fixture import fixture_report, save_polar


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("file", help="photometric file (.ies or .ldt)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--plot", metavar="PNG", help="write the polar candela plot (C0-C180 and "
                   "C90-C270 planes, file and surrogate) to this PNG")
    p.add_argument("--lamp-set", type=int, default=1, metavar="N",
                   help="EULUMDAT: the lamp set whose flux scales the cd/klm (default 1)")


def run(args: argparse.Namespace) -> int:
    report = fixture_report(args.file, args.lamp_set)
    if args.plot:
        save_polar(report, args.plot)
    if args.json:
        print_json(report.as_dict())
    else:
        print(report.text())
    return 0
