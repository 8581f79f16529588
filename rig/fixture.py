"""What a photometric file says (`rig fixture`): flux, peak, beam and field angles,
symmetry, the Warn surrogate and its errors, and the polar candela plot.

The numbers are those of :mod:`twin.photometry.surrogate` (its Notes define them); the plot
draws, like a manufacturer's datasheet, the C0–C180 and C90–C270 planes as polar curves of
I [cd] against γ (0 at the bottom, the nadir of a downlight), the file solid and the
surrogate dashed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from rig.errors import ConfigError
from twin.photometry import PhotometricTable, PhotometryError, read_photometry
from twin.photometry.surrogate import Surrogate, fit_surrogate, plane_profile, table_beam_field


@dataclass(frozen=True)
class FixtureReport:
    """The file's ``table``, its beam/field angles per plane (``beam_field`` [°]) and its
    Warn ``surrogate``."""

    table: PhotometricTable
    beam_field: dict[str, tuple[float, float]]
    surrogate: Surrogate

    def as_dict(self) -> dict[str, Any]:
        """The object `rig fixture --json` prints."""
        t, m, s = self.table, self.table.measured, self.surrogate
        return {
            "file": m.file, "format": m.format, "name": m.name,
            "photometric_type": t.kind, "symmetry": t.symmetry,
            "flux_lm": t.flux_lm(), "stated_flux_lm": m.flux_lm, "lamp_flux_lm": m.lamp_flux_lm,
            "peak_cd": t.peak_cd,
            "beam_deg": {k: _angle(v[0]) for k, v in self.beam_field.items()},
            "field_deg": {k: _angle(v[1]) for k, v in self.beam_field.items()},
            "opening_radius_m": m.opening_radius_m(), "tilt": m.tilt is not None,
            "pole_spread": t.pole_spread,
            "surrogate": {"i0_cd": s.i0_cd, "concentration": s.c, "cone_deg": s.cone_deg,
                          "cone_soft_deg": s.cone_soft_deg, "rms_error_pct": s.rms_pct,
                          "max_error_pct": s.max_pct, "flux_lm": s.flux_lm,
                          "flux_error_pct": s.flux_err_pct, "beam_deg": _angle(s.beam_deg),
                          "field_deg": _angle(s.field_deg)},
        }

    def text(self) -> str:
        """The lines `rig fixture` prints."""
        d, s = self.as_dict(), self.surrogate
        stated = ("" if d["stated_flux_lm"] is None
                  else f" (the file states {d['stated_flux_lm']:g} lm)")
        lines = [f"{d['name']}: {d['format']}, Type {d['photometric_type']}, symmetry "
                 f"{d['symmetry']}",
                 f"flux {d['flux_lm']:.1f} lm{stated}; peak {d['peak_cd']:.1f} cd"]
        for plane, (b, f) in self.beam_field.items():
            lines.append(f"{plane}: beam {_deg(b)}, field {_deg(f)}")
        cone = ("no cone" if s.cone_deg is None else
                f"cone {s.cone_deg:.1f} deg, soft edge {s.cone_soft_deg:.1f} deg")
        lines += [f"Warn surrogate: I0 {s.i0_cd:.1f} cd, c {_c(s.c)}, {cone}",
                  f"  error: RMS {s.rms_pct:.2f} %, max {s.max_pct:.2f} % of peak; flux "
                  f"{s.flux_lm:.1f} lm ({s.flux_err_pct:+.2f} %)",
                  f"  beam {_deg(s.beam_deg)}, field {_deg(s.field_deg)} (the file: "
                  + ", ".join(f"{p} {_deg(b, '')}/{_deg(f, '')}"
                              for p, (b, f) in self.beam_field.items())
                  + ")"]
        return "\n".join(lines)


def _angle(deg: float) -> float | None:
    """An angle [°] for JSON: None where there is none (NaN: nowhere 50 % / 10 % of the peak)."""
    return None if math.isnan(deg) else deg


def _deg(deg: float, unit: str = " deg") -> str:
    return "none" if math.isnan(deg) else f"{deg:.1f}{unit}"


def _c(c: float) -> str:
    """The surrogate's exponent: a fit's 1e-16 is a bare bulb's 0."""
    return "0" if c < 5e-4 else f"{c:.3g}"


def fixture_report(path: str | Path, lamp_set: int = 1) -> FixtureReport:
    """The report of the file at ``path``; ConfigError (one line) for a bad file."""
    try:
        t = read_photometry(path, lamp_set)
    except PhotometryError as exc:
        raise ConfigError(exc.reason, file=exc.file) from None
    return FixtureReport(t, table_beam_field(t), fit_surrogate(t))


def polar_figure(report: FixtureReport):
    """A matplotlib Figure: the C0–C180 and C90–C270 planes, file and surrogate."""
    from matplotlib.figure import Figure

    t, s = report.table, report.surrogate
    g = np.radians(np.arange(0.0, 180.05, 0.25))
    fig = Figure(figsize=(6.4, 6.4))
    ax = fig.add_subplot(projection="polar")
    ax.set_theta_zero_location("S")
    for (a, b), colour, label in (((0.0, 180.0), "tab:red", "C0-C180"),
                                  ((90.0, 270.0), "tab:blue", "C90-C270")):
        ang = np.concatenate([-g[::-1], g])
        cd = np.concatenate([plane_profile(t, b, g)[::-1], plane_profile(t, a, g)])
        ax.plot(ang, cd, color=colour, lw=1.6, label=f"file {label}")
    sur = s.relative(g)
    ax.plot(np.concatenate([-g[::-1], g]), np.concatenate([sur[::-1], sur]), "k--", lw=1.2,
            label=f"Warn surrogate (RMS {s.rms_pct:.1f} %, max {s.max_pct:.1f} %)")
    ax.set_thetalim(-math.pi, math.pi)
    ax.set_title(f"{t.measured.name}: I [cd]", fontsize=10)
    ax.legend(loc="lower left", fontsize=7, bbox_to_anchor=(-0.12, -0.12))
    return fig


def save_polar(report: FixtureReport, path: str | Path) -> None:
    """The polar plot at ``path``, in the format its extension names (.png, .pdf, .svg,
    ...: :data:`rig.outfile.FIGURES`); ConfigError for another extension or when it cannot
    be written."""
    from rig.figures import figure_bytes, write_file
    from rig.outfile import picture_format

    fmt = picture_format(path, "--plot")
    write_file(str(path), figure_bytes(polar_figure(report), fmt, dpi=110))
