"""Map the illuminance [lx] over a calculation surface: false colour, contours, U0 (PNG).

The surface is a [[grids]] name or a [[scene.meshes]] name (its faces facing up, or its
largest face, at the EN 12464-1 default spacing). The figure shows lux with a labelled colour
bar, contours, and E_min / E_avg / E_max and U0 = E_min/E_avg; --csv and --json give the same
grid numbers.
"""

from __future__ import annotations

import argparse

from rig import api
from rig.calibration import add_calibration_argument
from rig.cluster import SCHEDULER_HELP
from rig.commands.common import load, print_json
from rig.errors import ConfigError
from rig.outfile import FIGURES, check_data_name, picture_format
from twin.fidelity import LEVELS
from twin.wording import count


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("config", help="rig config (TOML)")
    p.add_argument("--surface", required=True, metavar="NAME",
                   help="a [[grids]] name, or a [[scene.meshes]] name")
    p.add_argument("--out", metavar="FILE", help="the false-colour map to write; its "
                   "extension picks the format: " + ", ".join(FIGURES))
    p.add_argument("--csv", metavar="FILE", help="write the grid's points and lux as CSV")
    p.add_argument("--json", action="store_true", help="print the grid numbers as JSON")
    p.add_argument("--settings", metavar="FILE", help="settings JSON to apply first")
    p.add_argument("--fidelity", choices=LEVELS, help="model level (default: the config's)")
    p.add_argument("--samples", type=int, metavar="N", help="disc samples per point-lamp pair")
    p.add_argument("--spacing", type=float, metavar="M",
                   help="grid spacing [m], instead of the grid's own (or the EN 12464-1 default)")
    p.add_argument("--levels", metavar="LX,LX,...", help="contour levels [lx]")
    p.add_argument("--seed", type=int, default=0, help="seed of every random sample")
    p.add_argument("--tolerance", type=float, metavar="REL",
                   help="relative tolerance: model only what each point requires to meet it")
    p.add_argument("--bounces", metavar="K",
                   help="diffuse bounces: an integer k or 'auto' (unbiased; the default)")
    p.add_argument("--scheduler", metavar="WHERE", help=SCHEDULER_HELP)
    p.add_argument("--chunk", type=int, metavar="POINTS",
                   help=f"points per task (default {api.MAP_CHUNK}); the numbers do not "
                        f"depend on it")
    add_calibration_argument(p)


def parse_levels(text: str | None) -> tuple[float, ...] | None:
    """--levels LX,LX,...: the contour levels [lx], increasing."""
    if text is None:
        return None
    try:
        vals = [float(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise ConfigError(f"must be numbers separated by commas, got '{text}'",
                          key="--levels") from None
    return api.check_levels(tuple(vals))


def run(args: argparse.Namespace) -> int:
    if not (args.out or args.csv or args.json):
        raise ConfigError("nothing to write: give --out, --csv or --json", key="--out")
    if args.out:  # before the work: nothing written
        picture_format(args.out, "--out")
    check_data_name(args.csv, "--csv", "CSV")
    cfg = load(args.config, args.calibration)
    m = api.grid_map(cfg, args.surface, settings=args.settings, fidelity=args.fidelity,
                     samples=args.samples, spacing=args.spacing,
                     levels=parse_levels(args.levels), seed=args.seed,
                     progress=not args.json, tolerance=args.tolerance, bounces=args.bounces,
                     scheduler=args.scheduler, chunk=args.chunk)
    if args.out:
        m.save(args.out)
    if args.csv:
        m.save_csv(args.csv)
    st, res = m.stats, m.result
    written = [f for f in (args.out, args.csv) if f]
    if args.json:
        print_json(m.as_dict())
    else:
        print(f"{res.grid.name}: {count(st['n'], 'point')}, fidelity {res.fidelity}: E_min "
              f"{st['e_min']:.4g} lx, E_avg {st['e_avg']:.4g} lx, E_max {st['e_max']:.4g} lx, "
              f"U0 = {st['u0']:.3f}" + (f"; wrote {', '.join(written)}" if written else ""))
    return 0
