"""Show what a photometric file (IES .ies or EULUMDAT .ldt) says, and its Warn surrogate.

One file: flux, peak, beam and field angles, symmetry, and the fitted Warn surrogate with
its errors. Open Fixture Library profiles (a folder of .json files) are checked by
`rig fixtures import DIR`.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from rig.commands.common import print_json
from rig.errors import ConfigError
from rig.fixture import fixture_report, save_polar
from rig.outfile import FIGURES, picture_format

#: what `rig fixtures import` reads, named in the errors for it
OFL_HINT = "Open Fixture Library profiles (.json): use `rig fixtures import DIR`"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("file", help="photometric file (.ies or .ldt); for a folder of OFL "
                   "profiles use `rig fixtures import DIR`")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--plot", metavar="FILE", help="write the polar candela plot (C0-C180 and "
                   "C90-C270 planes, file and surrogate) here; its extension picks the "
                   "format: " + ", ".join(FIGURES))
    p.add_argument("--lamp-set", type=int, default=1, metavar="N",
                   help="EULUMDAT: the lamp set whose flux scales the cd/klm (default 1)")


def run(args: argparse.Namespace) -> int:
    wrong_kind(args.file)
    if args.plot:
        picture_format(args.plot, "--plot")
    report = fixture_report(args.file, args.lamp_set)
    if args.plot:
        save_polar(report, args.plot)
    if args.json:
        print_json(report.as_dict())
    else:
        print(report.text())
    return 0


def wrong_kind(file: str) -> None:
    """ConfigError pointing to `rig fixtures import` for a folder or an OFL profile."""
    p = Path(file)
    if p.is_dir():
        raise ConfigError(f"is a folder; rig fixture reads one photometric file (.ies or "
                          f".ldt). {OFL_HINT}", file=file)
    if p.suffix.lower() == ".json":
        raise ConfigError(f"is not a photometric file (.ies or .ldt). {OFL_HINT}", file=file)
