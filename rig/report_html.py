"""`rig plan --report report.html`: one self-contained HTML file — the brief, the plan, the
pictures (PNG images embedded as base64, no external file, script or style sheet).

Sections: the plan's verdict; each wish with what was asked and what the plan gives; the
settings per lamp; each target's predicted lux; a false-colour map per [[grids]] entry and a
preview per [[cameras]] entry, both at the planned settings and at the level the plan was
predicted at.
"""

from __future__ import annotations

import base64
import datetime as _dt
import html
import math
from pathlib import Path
from typing import Any

from rig.config import Config
from rig.progress import Progress
from rig.report import lamp_setting_cells

STYLE = """
body{font-family:system-ui,sans-serif;margin:2em auto;max-width:980px;color:#222}
h1{font-size:1.5em}h2{font-size:1.15em;margin-top:1.8em;border-bottom:1px solid #ccc}
table{border-collapse:collapse;margin:.6em 0;font-size:.92em}
td,th{border:1px solid #ccc;padding:.25em .6em;text-align:right}
th{background:#f2f2f2}td.l,th.l{text-align:left}
.ok{color:#176b1f}.no{color:#b00020;font-weight:bold}
figure{margin:1em 0}figcaption{font-size:.88em;color:#444}
img{max-width:100%;border:1px solid #ddd}.small{font-size:.85em;color:#555}
"""


def _e(x: Any) -> str:
    return html.escape(str(x))


def shown_path(path: str) -> str:
    """A config path as the report shows it: relative to the current directory when the
    file lies below it, else its file name (never the absolute path, which says nothing
    to the reader and exposes the machine's directory layout)."""
    p = Path(path).resolve()
    try:
        return p.relative_to(Path.cwd().resolve()).as_posix()
    except ValueError:
        return p.name


def _img(png: bytes, alt: str) -> str:
    return (f'<img alt="{_e(alt)}" src="data:image/png;base64,'
            f'{base64.b64encode(png).decode("ascii")}">')


def _table(headers: list[str], rows: list[list[str]], left: int = 1) -> str:
    def cls(i: int) -> str:
        return ' class="l"' if i < left else ""

    head = "".join(f"<th{cls(i)}>{_e(h)}</th>" for i, h in enumerate(headers))
    body = "".join("<tr>" + "".join(f"<td{cls(i)}>{c}</td>" for i, c in enumerate(r)) + "</tr>"
                   for r in rows)
    return f"<table><tr>{head}</tr>{body}</table>"


def _num(x: float, unit: str = "") -> str:
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "-"
    return f"{x:,.1f}{unit}" if abs(x) >= 1 or x == 0 else f"{x:.3g}{unit}"


def settings_rows(cfg: Config, res) -> list[list[str]]:
    return [[_e(c) for c in (lp.name, *lamp_setting_cells(lp, deg="°", metre=" m", pct=" %"))]
            for lp in cfg.scene.with_settings(res.settings).lamps]


def build_report(cfg: Config, res, progress: bool = True) -> str:
    """The report's HTML text for the plan ``res`` of the loaded config ``cfg``."""
    from rig.commands.map import map_config
    from rig.commands.render import render_config
    from rig.config import geometry_of
    from rig.figures import figure_png, map_figure, png_bytes

    title = f"Lighting plan — {_e(shown_path(cfg.path))}"
    parts = [f"<h1>{title}</h1>",
             f'<p class="small">made by rig plan on '
             f'{_dt.datetime.now(_dt.UTC).strftime("%Y-%m-%d %H:%M UTC")}; '
             f"{res.nit} iterations, {res.nfev} light evaluations, {res.time:.2f} s</p>"]
    verdict = "ok" if res.success else "no"
    parts.append(f'<p class="{verdict}">{"Plan" if res.success else "Plan FAILED"}: '
                 f"{_e(res.message)}</p>")
    for m in res.missed:
        parts.append(f'<p class="no">missed: {_e(m)}</p>')
    if res.binding:
        parts.append(f"<p>binding: {_e('; '.join(res.binding))}</p>")
    # wishes
    rows = []
    for o in res.wishes:
        name = " : ".join(o.targets) if len(o.targets) <= 2 else getattr(o.wish, "name", "")
        if getattr(o.wish, "measure", "normal") == "cylindrical":
            name += " (cyl.)"
        unit = " lx" if o.unit == "lx" else ""
        fmt = (lambda x, u=unit: _num(x, u)) if o.unit == "lx" else (lambda x: f"{x:.3f}")
        rows.append([_e(name), _e(o.text + (" (hard)" if getattr(o.wish, "hard", False)
                                            else "")),
                     fmt(o.predicted), "0" if o.met else fmt(o.error),
                     '<span class="ok">yes</span>' if o.met else '<span class="no">NO</span>'])
    parts.append("<h2>Wishes: what was asked, what the plan gives</h2>")
    parts.append(_table(["target", "wish", "predicted", "error", "met"], rows, left=2)
                 if rows else "<p>No wishes in the brief.</p>")
    parts.append("<h2>Settings per lamp</h2>")
    parts.append(_table(["lamp", "level", "cone", "doors", "flaps"], settings_rows(cfg, res)))
    pred = res.prediction
    trows = []
    for i, t in enumerate(cfg.scene.targets):
        rgb = pred.rgb[i]
        m = max(float(rgb.max()), 1e-300)
        trows.append([_e(t.name), _num(float(pred.lux[i]), " lx"),
                      "-" if t.lux is None else _num(t.lux, " lx"),
                      ":".join(f"{v / m:.2f}" for v in rgb) if rgb.max() > 0 else "-"])
    parts.append("<h2>Targets at the planned settings</h2>")
    parts.append(_table(["target", "predicted", "lux wish", "R:G:B"], trows))
    parts.append(f'<p class="small">The planner predicts with the {_e(pred.fidelity)} model; '
                 f"the maps and previews below use the same level, ambient "
                 f"{_num(cfg.scene.ambient_lux, ' lx')} included.</p>")
    settings = res.settings
    grids = cfg.sections.get("grids") or {}
    cams = cfg.sections.get("cameras") or {}
    geo = geometry_of(cfg)
    if grids:
        parts.append("<h2>Illuminance maps</h2>")
        for name in grids:
            with Progress(f"report: map {name}", enabled=progress) as bar:
                mres, levels = map_config(cfg, name, settings=settings, fidelity=pred.fidelity,
                                          progress=bar.update)
            st = mres.stats
            png = figure_png(map_figure(mres, levels, targets=cfg.scene.targets))
            parts.append(f"<figure>{_img(png, f'illuminance map {name}')}<figcaption>"
                         f"{_e(name)}: E<sub>min</sub> {_num(st['e_min'], ' lx')}, "
                         f"E<sub>avg</sub> {_num(st['e_avg'], ' lx')}, E<sub>max</sub> "
                         f"{_num(st['e_max'], ' lx')}, U<sub>0</sub> = {st['u0']:.2f} "
                         f"({st['n']} points)</figcaption></figure>")
    if cams and geo.mesh.n_faces:
        parts.append("<h2>Previews</h2>")
        for name in cams:
            r = render_config(cfg, name, settings=settings, fidelity=pred.fidelity,
                              progress=progress)
            png = png_bytes(r.image())
            parts.append(f"<figure>{_img(png, f'preview {name}')}<figcaption>camera "
                         f"{_e(name)}, {r.camera.width}×{r.camera.height}, fidelity "
                         f"{_e(r.level)}; white = {r.white_cd_m2:.4g} cd/m² ({_e(r.tone)})"
                         f"</figcaption></figure>")
    if not grids and not (cams and geo.mesh.n_faces):
        parts.append('<p class="small">No [[grids]] or [[cameras]] in the config: no '
                     "pictures (docs/render.md).</p>")
    return ("<!DOCTYPE html><html lang=\"en\"><head><meta charset=\"utf-8\">"
            f"<title>{title}</title><style>{STYLE}</style></head>"
            f"<body>{''.join(parts)}</body></html>\n")


def write_report(path: str, cfg: Config, res, progress: bool = True) -> None:
    from rig.errors import ConfigError
    from rig.figures import write_file

    if not Path(path).resolve().parent.is_dir():  # before minutes of rendering, not after
        raise ConfigError("cannot write: no such directory", file=path)
    write_file(path, build_report(cfg, res, progress).encode("utf-8"))
