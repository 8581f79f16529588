"""What the front door (:mod:`rig.api`) gives back: a prediction, a plan, a preview image and
an illuminance map of a loaded config, each with the numbers, ``as_dict()`` (the object the
matching ``rig ... --json`` prints) and, for files, ``save(path)``."""

from __future__ import annotations

import csv
import io
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from rig.config import Config
from rig.report import plan_json, plan_table, prediction_json, prediction_table
from rig.settings import Settings
from twin.prediction import Prediction
from twin.scene import Scene, Target

if TYPE_CHECKING:
    from twin.maps import MapResult
    from twin.plan import PlanResult
    from twin.render import RenderResult

#: what `rig predict --explain` says of the direct model, which explains nothing itself
DIRECT_EXPLANATION = ("direct: Warn model, no occlusion",)


@dataclass(frozen=True)
class Predicted:
    """The illuminance a rig produces at its targets: ``prediction`` (the twin's, with
    ``lux`` [lx], ``rgb`` [lx], ``lux_err`` [lx], ``per_lamp`` [lx], ``luminance``
    [cd/m²]) for ``scene`` (the config's scene at the settings predicted)."""

    prediction: Prediction
    scene: Scene
    #: one line per photometric lamp: the intensity model used and why (rig.api.lamp_models)
    models: tuple[str, ...] = ()

    @property
    def lux(self) -> dict[str, float]:
        """Illuminance [lx] per target name."""
        return dict(zip(self.prediction.target_names, map(float, self.prediction.lux),
                        strict=True))

    @property
    def lux_err(self) -> dict[str, float]:
        """Standard error [lx] of each target's illuminance (0: the deterministic model)."""
        return dict(zip(self.prediction.target_names, map(float, self.prediction.lux_err),
                        strict=True))

    @property
    def fidelity(self) -> str:
        """The model level predicted at."""
        return self.prediction.fidelity

    @property
    def explanation(self) -> tuple[str, ...]:
        """What was modelled and why, one line each."""
        return self.models + tuple(getattr(self.prediction, "explanation", ())
                                   or DIRECT_EXPLANATION)

    def as_dict(self) -> dict[str, Any]:
        """The object `rig predict --json` prints."""
        return prediction_json(self.prediction, self.scene)

    def table(self) -> str:
        """The table `rig predict` prints."""
        return prediction_table(self.prediction, self.scene)


@dataclass(frozen=True)
class Planned:
    """A plan for a config's brief: ``result`` (the planner's :class:`twin.plan.PlanResult`),
    the ``config`` planned, the ``fidelity_choice`` made for a tolerance (None: none asked),
    and the ``samples`` and ``seed`` it was predicted with."""

    result: PlanResult
    config: Config
    fidelity_choice: dict[str, Any] | None = None
    samples: int | None = None
    seed: int = 0

    @property
    def settings(self) -> Settings:
        """The planned settings (snapped to what the devices can do)."""
        return Settings(self.result.settings)

    @property
    def success(self) -> bool:
        """Whether every wish is met."""
        return self.result.success

    @property
    def message(self) -> str:
        return self.result.message

    @property
    def prediction(self) -> Predicted:
        """The prediction at the planned settings (at the planned fidelity)."""
        return Predicted(self.result.prediction, self.config.scene.with_settings(
            self.result.settings))

    def as_dict(self) -> dict[str, Any]:
        """The object `rig plan --json` prints."""
        out = plan_json(self.result, self.config.scene)
        if self.fidelity_choice is not None:
            out["fidelity_choice"] = self.fidelity_choice
        return out

    def table(self) -> str:
        """What `rig plan` prints."""
        text = plan_table(self.result, self.config.scene)
        c = self.fidelity_choice
        if c is not None:
            text += (f"\nfidelity for a tolerance of {c['tolerance']:g}: {c['level']}\n  "
                     + "\n  ".join(c["why"]))
        return text

    def save_report(self, path: str | Path, *, progress: bool = False) -> None:
        """Write the self-contained HTML report (wishes, settings, maps, previews)."""
        from rig.report_html import write_report

        write_report(str(path), self.config, self.result, progress=progress)


@dataclass(frozen=True)
class Rendered:
    """A preview image: ``result`` (the twin's :class:`twin.render.RenderResult`, luminance
    [cd/m²] per pixel, exposure, ray counts) and the ``lamps`` of the scene rendered."""

    result: RenderResult
    scene: Scene

    @property
    def luminance(self) -> np.ndarray:
        """(H, W, 3) linear RGB luminance [cd/m²]."""
        return self.result.luminance

    @property
    def white_cd_m2(self) -> float:
        """The luminance [cd/m²] shown as white."""
        return self.result.white_cd_m2

    def image(self, *, lamps: bool = False) -> np.ndarray:
        """(H, W, 3) uint8 sRGB, with the lamps in view marked (ring and name) if asked."""
        img = self.result.image()
        if lamps:
            from rig.figures import annotate_lamps

            img = annotate_lamps(img, self.result.camera, self.scene.lamps)
        return img

    def save(self, path: str | Path, *, lamps: bool = False) -> None:
        """Write the image in the format ``path``'s extension names (.png, .jpg, .tif,
        .webp: :data:`rig.outfile.RASTER`; another is a ConfigError), the exposure and
        camera stated in its metadata where the format has a place for them."""
        from rig.figures import image_bytes, preview_metadata, write_file
        from rig.outfile import RASTER, picture_format

        fmt = picture_format(path, "--out", RASTER)
        desc = preview_metadata(self.result, self.result.level)["Description"]
        write_file(str(path), image_bytes(self.image(lamps=lamps), fmt, desc))

    def as_dict(self) -> dict[str, Any]:
        """What `rig render --json` prints besides the file written."""
        res, cam = self.result, self.result.camera
        return {"camera": cam.name, "width": cam.width, "height": cam.height,
                "fidelity": res.level, "white_cd_m2": res.white_cd_m2, "tone": res.tone,
                "rays": res.rays, "seconds": round(res.seconds, 3),
                "explanation": list(res.explanation)}


@dataclass(frozen=True)
class Mapped:
    """An illuminance map over a calculation surface: ``result`` (the twin's
    :class:`twin.maps.MapResult`: grid, ``lux`` [lx], ``lux_err`` [lx], ``rgb`` [lx],
    ``stats``), the contour ``levels`` [lx] of the figure, and the ``targets`` marked on it."""

    result: MapResult
    levels: tuple[float, ...] | None = None
    targets: tuple[Target, ...] = ()

    @property
    def stats(self) -> Mapping[str, Any]:
        """n, E_min, E_avg, E_max [lx] and U0 = E_min/E_avg of the points on the surface."""
        return self.result.stats

    @property
    def points(self) -> np.ndarray:
        """(N, 3) [m] the grid points on the surface."""
        return self.result.grid.points[self.result.grid.inside]

    @property
    def lux(self) -> np.ndarray:
        """(N,) illuminance [lx] at :attr:`points`."""
        return self.result.lux[self.result.grid.inside]

    @property
    def lux_err(self) -> np.ndarray:
        """(N,) standard error [lx] at :attr:`points`."""
        return self.result.lux_err[self.result.grid.inside]

    def save(self, path: str | Path) -> None:
        """Write the false-colour figure (lux, contours, colour bar, U0) in the format
        ``path``'s extension names (.png, .jpg, .pdf, .svg, ...: :data:`rig.outfile.FIGURES`;
        another is a ConfigError)."""
        from rig.figures import figure_bytes, map_figure, write_file
        from rig.outfile import picture_format

        fmt = picture_format(path, "--out")
        write_file(str(path), figure_bytes(map_figure(self.result, self.levels,
                                                      targets=self.targets), fmt))

    def save_csv(self, path: str | Path) -> None:
        """Write the grid's points and lux as CSV (what `rig map --csv` writes)."""
        from rig.figures import write_file

        write_file(str(path), self.csv().encode())

    def as_dict(self) -> dict[str, Any]:
        """The object `rig map --json` prints."""
        res, g = self.result, self.result.grid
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

    def csv(self) -> str:
        """The CSV text: grid indices, surface and world coordinates [m], lux and its
        standard error [lx], and the RGB illuminance [lx] per point."""
        res, g = self.result, self.result.grid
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
            w.writerow([i, j, f"{uu[i]:.6g}", f"{vv[j]:.6g}", *(f"{x:.6g}" for x in g.points[k]),
                        f"{res.lux[k]:.6g}", f"{res.lux_err[k]:.3g}",
                        *(f"{x:.6g}" for x in res.rgb[k])])
        return buf.getvalue()
