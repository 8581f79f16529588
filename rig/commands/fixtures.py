"""Check Open Fixture Library profiles: `rig fixtures import DIR` (what the twin models).

For each ``*.json`` profile in DIR (and its sub-folders): its modes and their footprints,
the channels the twin models (intensity, zoom, pan, tilt, colour mixing) and those it holds
at the profile's defaults. A bad profile is one line naming file, channel or mode and key;
the exit status is 2 when any profile is bad, after every profile has been reported.
A photometric file (IES .ies, EULUMDAT .ldt) is read by `rig fixture FILE`.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from rig.commands.common import print_json
from rig.errors import ConfigError, RigError
from rig.ofl import describe, load_profile


def add_arguments(p: argparse.ArgumentParser) -> None:
    sub = p.add_subparsers(dest="action", required=True, metavar="ACTION")
    imp = sub.add_parser("import", help="check a folder of OFL profiles and say what the "
                         "twin models of each")
    imp.add_argument("dir", metavar="DIR", help="folder of OFL fixture profiles (*.json); "
                     "for a photometric file (.ies, .ldt) use `rig fixture FILE`")
    imp.add_argument("--json", action="store_true", help="one JSON object per profile")


def run(args: argparse.Namespace) -> int:
    root = Path(args.dir)
    photometric = "photometric files (.ies, .ldt): use `rig fixture FILE`"
    if not root.is_dir():
        what = ("is a photometric file, not a folder of OFL profiles"
                if root.suffix.lower() in (".ies", ".ldt") else
                "is not a folder of fixture profiles")
        raise ConfigError(f"{what}; {photometric}", file=str(root))
    files = sorted(root.rglob("*.json"))
    if not files:
        raise ConfigError(f"holds no *.json fixture profile; {photometric}", file=str(root))
    bad = 0
    out = []
    for f in files:
        try:
            d = describe(load_profile(f))
        except RigError as exc:
            print(f"rig: error: {exc}", file=sys.stderr)
            bad += 1
            continue
        out.append(d)
        if not args.json:
            _print(d)
    if args.json:
        print_json(out)
    print(f"{len(out)} profile(s) read, {bad} bad", file=sys.stderr)
    return 2 if bad else 0


def _print(d: dict) -> None:
    lens = f"lens {d['lens_deg'][0]:g}..{d['lens_deg'][1]:g}° (full angle)" \
        if d["lens_deg"] else "no lens angles"
    lm = f", {d['lumens']:g} lm" if d["lumens"] else ""
    print(f"{d['file']}: {d['name']} — {lens}{lm}")
    print("  modes: " + "; ".join(f"{m} ({n} ch)" for m, n in d["modes"].items()))
    print("  twin models: " + ("; ".join(d["modeled"]) or "nothing"))
    print("  ignored (held at defaults): " + ("; ".join(d["ignored"]) or "nothing"))
