"""Map the illuminance [lx] over a calculation surface: false colour, contours, U0 (PNG).

The surface is a [[grids]] name or a [[scene.meshes]] name (its faces facing up, or its
largest face, at the EN 12464-1 default spacing). The figure shows lux with a labelled colour
bar, contours, and E_min / E_avg / E_max and U0 = E_min/E_avg; --csv and --json give the same
grid numbers.
"""

from __future__ import annotations

import argparse
import csv
import io
import json

from rig.calibration import add_calibration_argument
from rig.commands.render import LEVELS, load, scene_of
from rig.config import Config, geometry_of
from rig.errors import ConfigError
from rig.progress import Progress


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("config", help="rig config (TOML)")
    p.add_argument("--surface", required=True, metavar="NAME",
                   help="a [[grids]] name, or a [[scene.meshes]] name")
    p.add_argument("--out", metavar="PNG", help="the false-colour map to write")
    p.add_argument("--csv", metavar="FILE", help="write the grid's points and lux as CSV")
    p.add_argument("--json", action="store_true", help="print the grid numbers as JSON")
    p.add_argument("--settings", metavar="FILE", help="settings JSON to apply first")
    p.add_argument("--fidelity", choices=LEVELS, help="model level (default: the config's)")
    p.add_argument("--samples", type=int, metavar="N", help="disc samples per point-lamp pair")
    p.add_argument("--spacing", type=float, metavar="M",
                   help="grid spacing [m] for a mesh name without a [[grids]] entry")
    p.add_argument("--levels", metavar="LX,LX,...", help="contour levels [lx]")
    p.add_argument("--seed", type=int, default=0, help="seed of every random sample")
    add_calibration_argument(p)


def map_config(cfg: Config, surface: str, *, settings=None, fidelity: str | None = None,
               samples: int | None = None, spacing: float | None = None, seed: int = 0,
               progress=None):
    """(MapResult, contour levels) for a loaded config's surface."""
    from rig.grids import grid_for
    from twin.maps import grid_illuminance

    scene = scene_of(cfg, settings) if isinstance(settings, str | type(None)) else \
        cfg.scene.with_settings(settings)
    if spacing is not None and not spacing > 0:
        raise ConfigError(f"must be > 0, got {spacing:g}", key="--spacing")
    try:
        spec = grid_for(cfg, surface, spacing)
    except KeyError:
        grids = ", ".join(cfg.sections.get("grids") or {}) or "none"
        raise ConfigError(f"no grid or mesh named '{surface}' (grids: {grids})",
                          file=cfg.path, key="--surface") from None
    except ValueError as exc:
        raise ConfigError(str(exc), file=cfg.path, key="--surface") from None
    geo = geometry_of(cfg)
    if samples is not None and samples < 1:
        raise ConfigError(f"must be >= 1, got {samples}", key="--samples")
    res = grid_illuminance(scene, spec.grid, geo, fidelity or geo.fidelity,
                           samples=samples or geo.samples, bounces=geo.bounces, seed=seed,
                           progress=progress)
    return res, spec.levels


def grid_json(res) -> dict:
    g = res.grid
    keep = g.inside
    return {"surface": g.name, "fidelity": res.fidelity, "shape": list(g.shape),
            "spacing_m": [round(x, 6) for x in g.spacing],
            "normal": [round(float(x), 6) for x in g.normal],
            "stats": {k: (round(v, 6) if isinstance(v, float) else v)
                      for k, v in res.stats.items()},
            "points": [[round(float(x), 6) for x in p] for p in g.points[keep]],
            "lux": [round(float(x), 6) for x in res.lux[keep]],
            "lux_err": [round(float(x), 6) for x in res.lux_err[keep]],
            "explanation": list(res.explanation)}


def grid_csv(res) -> str:
    g = res.grid
    uu, vv = g.uv
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["i_u", "i_v", "u_m", "v_m", "x_m", "y_m", "z_m", "lux", "lux_err",
                "r_lx", "g_lx", "b_lx"])
    nv, nu = g.shape
    for k in range(nv * nu):
        if not g.inside[k]:
            continue
        j, i = divmod(k, nu)
        p = g.points[k]
        w.writerow([i, j, f"{uu[i]:.6g}", f"{vv[j]:.6g}", *(f"{x:.6g}" for x in p),
                    f"{res.lux[k]:.6g}", f"{res.lux_err[k]:.3g}",
                    *(f"{x:.6g}" for x in res.rgb[k])])
    return buf.getvalue()


def parse_levels(text: str | None):
    if text is None:
        return None
    try:
        vals = [float(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise ConfigError(f"must be numbers separated by commas, got '{text}'",
                          key="--levels") from None
    if not vals or any(b <= a for a, b in zip(vals, vals[1:], strict=False)):
        raise ConfigError("must be increasing illuminances [lx]", key="--levels")
    return tuple(vals)


def run(args: argparse.Namespace) -> int:
    from rig.figures import figure_png, map_figure, write_file

    if not (args.out or args.csv or args.json):
        raise ConfigError("nothing to write: give --out, --csv or --json", key="--out")
    cfg = load(args.config, args.calibration)
    levels = parse_levels(args.levels)
    with Progress(f"map {args.surface}", enabled=not args.json) as bar:
        res, cfg_levels = map_config(cfg, args.surface, settings=args.settings,
                                     fidelity=args.fidelity, samples=args.samples,
                                     spacing=args.spacing, seed=args.seed, progress=bar.update)
    if args.out:
        write_file(args.out, figure_png(map_figure(res, levels or cfg_levels,
                                                   targets=cfg.scene.targets)))
    if args.csv:
        write_file(args.csv, grid_csv(res).encode())
    st = res.stats
    if args.json:
        print(json.dumps(grid_json(res), indent=2))
    else:
        print(f"{res.grid.name}: {st['n']} points, fidelity {res.fidelity}: E_min "
              f"{st['e_min']:.4g} lx, E_avg {st['e_avg']:.4g} lx, E_max {st['e_max']:.4g} lx, "
              f"U0 = {st['u0']:.3f}" + (f"; wrote {args.out}" if args.out else ""))
    return 0
