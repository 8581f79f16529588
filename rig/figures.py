"""Pictures as files: preview PNGs and false-colour illuminance maps (matplotlib, no pyplot).

The physics is in twin.render / twin.maps; this module only draws and writes.
"""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np

from rig.errors import ConfigError
from twin.wording import count

#: colour map of the illuminance maps (false colour, as planning programs show lux)
CMAP = "turbo"


def png_bytes(rgb: np.ndarray, metadata: dict[str, str] | None = None) -> bytes:
    """PNG file contents of an (H, W, 3) uint8 image, with text ``metadata``."""
    from matplotlib import image

    buf = io.BytesIO()
    image.imsave(buf, np.asarray(rgb, np.uint8), format="png", metadata=metadata or {})
    return buf.getvalue()


def image_bytes(rgb: np.ndarray, fmt: str, description: str = "") -> bytes:
    """File contents of an (H, W, 3) uint8 image in ``fmt`` (:data:`rig.outfile.RASTER`'s
    names), ``description`` kept where the format has a place for text (PNG's Description,
    JPEG's comment, TIFF's ImageDescription)."""
    from matplotlib import image

    if fmt == "png":
        return png_bytes(rgb, {"Software": "rig render (lamprig)", "Description": description})
    kw = {"jpeg": {"comment": description}, "tiff": {"tiffinfo": {270: description}}}
    buf = io.BytesIO()
    image.imsave(buf, np.asarray(rgb, np.uint8), format=fmt,
                 pil_kwargs=kw.get(fmt, {}) if description else {})
    return buf.getvalue()


def figure_bytes(fig, fmt: str = "png", dpi: float | str = "figure") -> bytes:
    """File contents of a matplotlib figure in ``fmt`` (:data:`rig.outfile.FIGURES`'s names),
    the program named where the format has a place for it."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    FigureCanvasAgg(fig)
    meta = {"png": {"Software": "rig map (lamprig)"}, "pdf": {"Creator": "rig (lamprig)"},
            "svg": {"Creator": "rig (lamprig)"}}.get(fmt)
    buf = io.BytesIO()
    fig.savefig(buf, format=fmt, metadata=meta, dpi=dpi)
    return buf.getvalue()


def write_file(path: str, data: bytes) -> None:
    try:
        Path(path).write_bytes(data)
    except OSError as exc:
        raise ConfigError(f"cannot write: {exc.strerror or exc}", file=path) from None


def preview_metadata(res, fidelity: str) -> dict[str, str]:
    cam = res.camera
    return {"Software": "rig render (lamprig)",
            "Description": (f"camera {cam.name}: position {cam.position}, look_at "
                            f"{cam.look_at}, horizontal fov {np.degrees(cam.fov):.1f} deg; "
                            f"fidelity {fidelity}; white = {res.white_cd_m2:.4g} cd/m2 "
                            f"({res.tone})")}


def _axis_label(vec: np.ndarray, corner: np.ndarray) -> tuple[str, float]:
    """A world-axis name for an in-plane axis aligned with one, and the corner's coordinate
    along it (so the map is labelled in world coordinates)."""
    k = int(np.argmax(np.abs(vec)))
    if abs(abs(vec[k]) - 1.0) < 1e-9:
        sign = "" if vec[k] > 0 else "−"
        return f"{sign}{'xyz'[k]} [m]", float(corner @ vec)
    return "along the grid [m]", 0.0


#: targets closer than this to a grid's plane [m] are marked on its map
TARGET_NEAR_M = 0.1


def map_figure(res, levels=None, title: str = "", dpi: int = 100, targets=()):
    """A matplotlib Figure of a :class:`twin.maps.MapResult`: false-colour lux with a
    labelled colour bar, contours at ``levels`` [lx] (None: chosen from the data), and
    E_min / E_avg / E_max / U0 printed on it; ``targets`` within TARGET_NEAR_M of the grid's
    plane and inside it are marked with their names."""
    from matplotlib.figure import Figure
    from matplotlib.ticker import MaxNLocator

    g = res.grid
    e = np.ma.masked_invalid(res.lux_2d)
    st = res.stats
    lu, off_u = _axis_label(g.u, g.corner)
    lv, off_v = _axis_label(g.v, g.corner)
    a, b = g.size
    extent = (off_u, off_u + a, off_v, off_v + b)
    aspect = b / a if a > 0 else 1.0
    fig = Figure(figsize=(7.2, max(3.4, min(7.5, 1.6 + 5.4 * aspect))), dpi=dpi,
                 layout="constrained")
    ax = fig.add_subplot(1, 1, 1)
    ax.set_facecolor("0.85")
    vmax = float(e.max()) if e.count() else 1.0
    im = ax.imshow(e, origin="lower", extent=extent, cmap=CMAP, vmin=0.0,
                   vmax=vmax if vmax > 0 else 1.0, interpolation="nearest")
    cb = fig.colorbar(im, cax=ax.inset_axes([1.03, 0.0, 0.035, 1.0]))
    cb.set_label("illuminance E [lx]")
    su, sv = g.spacing
    uu = off_u + (np.arange(g.shape[1]) + 0.5) * su
    vv = off_v + (np.arange(g.shape[0]) + 0.5) * sv
    if levels is None:
        lv_auto = MaxNLocator(nbins=6, steps=[1, 2, 2.5, 5, 10]).tick_values(
            float(e.min()) if e.count() else 0.0, vmax)
        levels = [x for x in lv_auto if e.count() and e.min() < x < e.max()]
    else:
        levels = [x for x in levels if e.count() and e.min() < x < e.max()]
    if levels and min(g.shape) >= 2:
        cs = ax.contour(uu, vv, e, levels=levels, colors="k", linewidths=0.8)
        ax.clabel(cs, fmt=lambda x: f"{x:g} lx", fontsize=7, inline=True)
        for x in levels:
            cb.ax.axhline(x, color="k", linewidth=0.8)
    for t in targets:
        q = np.asarray(t.position, float) - g.corner
        su_t, sv_t = float(q @ g.u), float(q @ g.v)
        if abs(float(q @ g.normal)) <= TARGET_NEAR_M and 0 <= su_t <= a and 0 <= sv_t <= b:
            ax.plot([off_u + su_t], [off_v + sv_t], marker="+", color="white", markersize=9,
                    markeredgewidth=1.5)
            ax.annotate(t.name, (off_u + su_t, off_v + sv_t), xytext=(5, 4),
                        textcoords="offset points", color="white", fontsize=8)
    ax.set_xlabel(lu)
    ax.set_ylabel(lv)
    ax.set_aspect("equal")
    head = title or f"{g.name}: illuminance E [lx], fidelity {res.fidelity}"
    txt = (f"E$_{{min}}$ {st['e_min']:.4g} lx   E$_{{avg}}$ {st['e_avg']:.4g} lx   "
           f"E$_{{max}}$ {st['e_max']:.4g} lx   U$_0$ = E$_{{min}}$/E$_{{avg}}$ = "
           f"{st['u0']:.2f}\n{count(st['n'], 'point')}, {g.shape[1]} × {g.shape[0]} grid, "
           f"spacing {su:.3g} × {sv:.3g} m, normal ({', '.join(f'{x:.2g}' for x in g.normal)})")
    ax.set_title(f"{head}\n{txt}", fontsize=8.5, loc="left")
    return fig


def figure_png(fig) -> bytes:
    return figure_bytes(fig, "png")


def annotate_lamps(rgb: np.ndarray, cam, lamps) -> np.ndarray:
    """The image with each lamp in view marked (a ring and its name) — an overlay for people,
    not light: lamps are not geometry. Returns a new (H, W, 3) uint8 array of the same size."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from twin.render.camera import project

    h, w = rgb.shape[:2]
    dpi = 100
    fig = Figure(figsize=(w / dpi, h / dpi), dpi=dpi)
    canvas = FigureCanvasAgg(fig)
    ax = fig.add_axes((0, 0, 1, 1))
    ax.imshow(rgb, interpolation="nearest")
    ax.set_xlim(-0.5, w - 0.5)
    ax.set_ylim(h - 0.5, -0.5)
    ax.axis("off")
    if lamps:
        ji, front = project(cam, np.array([lp.position for lp in lamps], float))
        for lp, (j, i), f in zip(lamps, ji, front, strict=True):
            if not f or not (-0.5 <= j < w - 0.5 and -0.5 <= i < h - 0.5):
                continue
            ax.plot([j], [i], marker="o", markersize=7, markerfacecolor="none",
                    markeredgecolor="yellow", markeredgewidth=1.5)
            ax.annotate(lp.name, (j, i), xytext=(6, -6), textcoords="offset points",
                        color="yellow", fontsize=8)
    canvas.draw()
    out = np.asarray(canvas.buffer_rgba())[..., :3]
    return np.ascontiguousarray(out[:h, :w])
