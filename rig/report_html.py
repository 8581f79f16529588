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
from typing import TYPE_CHECKING, Any

from rig.config import Config
from rig.progress import Progress
from rig.report import lamp_setting_cells, wish_errors, wish_name
from twin.wording import count

if TYPE_CHECKING:
    from twin.plan import PlanResult
    from twin.scene import Scene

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


def settings_rows(cfg: Config, res: PlanResult) -> list[list[str]]:
    return [[_e(c) for c in (lp.name, *lamp_setting_cells(lp, deg="°", metre=" m", pct=" %"))]
            for lp in cfg.scene.with_settings(res.settings).lamps]


def build_report(cfg: Config, res: PlanResult, progress: bool = True) -> str:
    """The report's HTML text for the plan ``res`` of the loaded config ``cfg``."""
    title = f"Lighting plan — {_e(shown_path(cfg.path))}"
    parts = [f"<h1>{title}</h1>", *_verdict(res), *_wishes(res, cfg.scene),
             "<h2>Settings per lamp</h2>",
             _table(["lamp", "level", "cone", "doors", "flaps"], settings_rows(cfg, res)),
             *_targets(cfg, res)]
    pictures = _maps(cfg, res, progress) + _previews(cfg, res, progress)
    parts += pictures or ['<p class="small">No [[grids]] or [[cameras]] in the config: no '
                          "pictures (docs/render.md).</p>"]
    return ("<!DOCTYPE html><html lang=\"en\"><head><meta charset=\"utf-8\">"
            f"<title>{title}</title><style>{STYLE}</style></head>"
            f"<body>{''.join(parts)}</body></html>\n")


def _verdict(res: PlanResult) -> list[str]:
    """When and how the plan was made, whether it meets the brief, what it misses."""
    parts = [f'<p class="small">made by rig plan on '
             f'{_dt.datetime.now(_dt.UTC).strftime("%Y-%m-%d %H:%M UTC")}; '
             f"{count(res.nit, 'iteration')}, {count(res.nfev, 'light evaluation')}, "
             f"{res.time:.2f} s</p>"]
    verdict = "ok" if res.success else "no"
    parts.append(f'<p class="{verdict}">{"Plan" if res.success else "Plan FAILED"}: '
                 f"{_e(res.message)}</p>")
    parts += [f'<p class="no">missed: {_e(m)}</p>' for m in res.missed]
    if res.binding:
        parts.append(f"<p>binding: {_e('; '.join(res.binding))}</p>")
    return parts


def _wishes(res: PlanResult, scene: Scene) -> list[str]:
    """Each wish: what was asked, what the plan gives (± its lux_err where sampled), whether
    it is met."""
    err = wish_errors(res, scene)
    has_err = any(e is not None and e > 0 for e in err)
    rows = []
    for o, e in zip(res.wishes, err, strict=True):
        unit = " lx" if o.unit == "lx" else ""
        fmt = (lambda x, u=unit: _num(x, u)) if o.unit == "lx" else (lambda x: f"{x:.3f}")
        row = [_e(wish_name(o)), _e(o.text + (" (hard)" if getattr(o.wish, "hard", False)
                                              else "")), fmt(o.predicted)]
        if has_err:
            row.append("-" if e is None else _num(e, " lx"))
        rows.append(row + ["0" if o.met else fmt(o.error),
                           '<span class="ok">yes</span>' if o.met else
                           '<span class="no">NO</span>'])
    head = ["target", "wish", "predicted", *(["± lux"] if has_err else []), "error", "met"]
    return ["<h2>Wishes: what was asked, what the plan gives</h2>",
            _table(head, rows, left=2) if rows else "<p>No wishes in the brief.</p>"]


def _targets(cfg: Config, res: PlanResult) -> list[str]:
    """Each target's predicted lux and colour at the planned settings."""
    pred = res.prediction
    rows = []
    for i, t in enumerate(cfg.scene.targets):
        rgb = pred.rgb[i]
        m = max(float(rgb.max()), 1e-300)
        rows.append([_e(t.name), _num(float(pred.lux[i]), " lx"),
                     "-" if t.lux is None else _num(t.lux, " lx"),
                     ":".join(f"{v / m:.2f}" for v in rgb) if rgb.max() > 0 else "-"])
    return ["<h2>Targets at the planned settings</h2>",
            _table(["target", "predicted", "lux wish", "R:G:B"], rows),
            f'<p class="small">The planner predicts with the {_e(pred.fidelity)} model; '
            f"the maps and previews below use the same level, ambient "
            f"{_num(cfg.scene.ambient_lux, ' lx')} included.</p>"]


def _maps(cfg: Config, res: PlanResult, progress: bool) -> list[str]:
    """A false-colour map per [[grids]] entry at the planned settings and level."""
    from rig.api import grid_map
    from rig.figures import figure_png, map_figure

    parts = ["<h2>Illuminance maps</h2>"] if cfg.grids else []
    for name in cfg.grids:
        with Progress(f"report: map {name}", enabled=progress) as bar:
            m = grid_map(cfg, name, settings=res.settings, fidelity=res.prediction.fidelity,
                         progress=bar.update)
        st = m.stats
        png = figure_png(map_figure(m.result, m.levels, targets=cfg.scene.targets))
        parts.append(f"<figure>{_img(png, f'illuminance map {name}')}<figcaption>"
                     f"{_e(name)}: E<sub>min</sub> {_num(st['e_min'], ' lx')}, "
                     f"E<sub>avg</sub> {_num(st['e_avg'], ' lx')}, E<sub>max</sub> "
                     f"{_num(st['e_max'], ' lx')}, U<sub>0</sub> = {st['u0']:.2f} "
                     f"({count(st['n'], 'point')})</figcaption></figure>")
    return parts


def _previews(cfg: Config, res: PlanResult, progress: bool) -> list[str]:
    """A preview per [[cameras]] entry at the planned settings and level (with a set)."""
    from rig.api import render
    from rig.figures import png_bytes

    if not (cfg.cameras and cfg.geometry.mesh.n_faces):
        return []
    parts = ["<h2>Previews</h2>"]
    for name in cfg.cameras:
        r = render(cfg, name, settings=res.settings, fidelity=res.prediction.fidelity,
                   progress=progress).result
        parts.append(f"<figure>{_img(png_bytes(r.image()), f'preview {name}')}<figcaption>"
                     f"camera {_e(name)}, {r.camera.width}×{r.camera.height}, fidelity "
                     f"{_e(r.level)}; white = {r.white_cd_m2:.4g} cd/m² ({_e(r.tone)})"
                     f"</figcaption></figure>")
    return parts


def write_report(path: str, cfg: Config, res: PlanResult, progress: bool = True) -> None:
    """Write the report of the plan ``res`` to ``path`` (checked before any work)."""
    from rig.errors import ConfigError
    from rig.figures import write_file

    if not Path(path).resolve().parent.is_dir():  # before minutes of rendering, not after
        raise ConfigError("cannot write: no such directory", file=path)
    write_file(path, build_report(cfg, res, progress).encode("utf-8"))
