"""Reading a rig config (TOML) into a validated :class:`twin.scene.Scene` and extra sections.

Every mistake is a :class:`rig.errors.ConfigError` naming the file, the object and the key.
The keys are documented in docs/config.md. Sections beyond [scene], [[lamps]] and
[[targets]] are parsed by the modules registered in :data:`SECTION_PARSERS`.
"""

from __future__ import annotations

import importlib
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from rig.section import Section
from rig.userfile import load_toml
from twin.lamp import concentration_for_beam
from twin.scene import DimmerCurve, Doors, Flaps, Lamp, Material, Scene, Target

if TYPE_CHECKING:
    from rig.grids import GridSpec
    from rig.patch import RigPatch
    from twin.fidelity import SetGeometry
    from twin.plan.brief import Brief
    from twin.render.camera import Camera

#: top-level section → "module:function" taking (Section, Config) and returning its object.
#: Parsers run after the scene is built, in this order (the brief reads the patch's limits).
SECTION_PARSERS: dict[str, str] = {}
SECTION_PARSERS["scene"] = "rig.meshes:parse_scene_geometry"
SECTION_PARSERS["rig"] = "rig.patch:parse_rig_section"
SECTION_PARSERS["brief"] = "rig.brief:parse_brief"
SECTION_PARSERS["cameras"] = "rig.cameras:parse_cameras"
SECTION_PARSERS["grids"] = "rig.grids:parse_grids"
SECTION_PARSERS["calibration"] = "rig.calibration:parse_calibration_section"

DOOR_KEYS = ("x_min", "x_max", "y_min", "y_max")
FLAP_KEYS = ("x_min", "x_max", "y_min", "y_max", "z_min", "z_max")


@dataclass
class Config:
    """A loaded config: the scene, the file it came from, and the registered sections
    (``sections``: what each parser of :data:`SECTION_PARSERS` returned; read them through
    the typed accessors below)."""

    path: str
    scene: Scene
    sections: dict[str, Any] = field(default_factory=dict)
    raw: dict[str, Any] = field(default_factory=dict)

    @property
    def geometry(self) -> SetGeometry:
        """The set geometry and fidelity keys ([scene] meshes, fidelity, samples, ...): an
        empty :class:`twin.fidelity.SetGeometry` without them."""
        from twin.fidelity import SetGeometry

        g = self.sections.get("scene")
        return g if isinstance(g, SetGeometry) else SetGeometry()

    @property
    def cameras(self) -> dict[str, Camera]:
        """The [[cameras]] by name, in the file's order (empty without any)."""
        return self.sections.get("cameras") or {}

    @property
    def grids(self) -> dict[str, GridSpec]:
        """The [[grids]] calculation surfaces by name, in the file's order."""
        return self.sections.get("grids") or {}

    @property
    def patch(self) -> RigPatch | None:
        """The [rig] patch: which device drives each lamp (None: no [rig] section)."""
        return self.sections.get("rig")

    @property
    def calibration_file(self) -> str | None:
        """The config's ``[calibration] file`` (None without one)."""
        return getattr(self.sections.get("calibration"), "file", None)

    @property
    def calibrated_by(self) -> Any:
        """The :class:`rig.calibration.Calibration` applied to this config, or None."""
        return self.sections.get("calibrated_by")

    @property
    def brief(self) -> Brief:
        """The lighting brief: [brief] with the targets' wish keys, or one from the
        targets' own ``lux`` keys when there is no [brief] section."""
        from rig.brief import parse_brief
        from twin.plan.brief import Brief

        got = self.sections.get("brief")
        return got if isinstance(got, Brief) else parse_brief(Section({}, self.path, "[brief]"),
                                                              self)


def load_config(path: str | Path) -> Config:
    """Read and validate the TOML config at ``path`` (read by :func:`rig.userfile.load_toml`:
    one checked path for every command)."""
    return parse_config(load_toml(path), str(path))


def parse_config(data: dict[str, Any], fname: str = "<config>") -> Config:
    """Validate an already-parsed config mapping (see :func:`load_config`)."""
    top = Section(data, fname, "")
    scene_sec = top.table("scene", {}, where="[scene]")
    lamps = tuple(parse_lamp(s) for s in top.tables("lamps", "lamp"))
    targets = tuple(parse_target(s) for s in top.tables("targets", "target"))
    _unique(top, "lamps", [lp.name for lp in lamps], "lamp")
    _unique(top, "targets", [t.name for t in targets], "target")
    ambient = scene_sec.number("ambient_lux", 0.0, lo=0.0)
    ambient_color = scene_sec.vector("ambient_color", (1.0, 1.0, 1.0), lo=0.0)
    cfg = Config(path=fname, scene=Scene(lamps=lamps, targets=targets, ambient_lux=ambient,
                                         ambient_color=ambient_color), raw=data)
    cfg.sections["scene"] = scene_sec
    for name, target in SECTION_PARSERS.items():
        if name == "scene" or top.has(name):
            modname, func = target.split(":")
            parser = getattr(importlib.import_module(modname), func)
            sec = scene_sec if name == "scene" else top.table(name, where=f"[{name}]") \
                if not isinstance(data.get(name), list) else top.tables(name, name.rstrip("s"))
            cfg.sections[name] = parser(sec, cfg)
    scene_sec.finish()
    top.finish()
    return cfg


def _unique(top: Section, key: str, names: list[str], label: str) -> None:
    seen: set[str] = set()
    for n in names:
        if n in seen:
            raise top.error(key, f"two {label}s are named '{n}'")
        seen.add(n)


def _name(s: Section) -> str:
    name = s.string("name")
    if not name or not name.strip():
        raise s.error("name", "must not be empty")
    return name


def parse_lamp(s: Section) -> Lamp:
    """One [[lamps]] table → :class:`Lamp` (degrees in, radians out)."""
    name = _name(s)
    position = s.vector("position")
    if s.has("aim") and s.has("aim_at"):
        raise s.error("aim_at", "give either 'aim' (a direction) or 'aim_at' (a point), not both")
    if s.has("aim_at"):
        at = s.vector("aim_at")
        aim = tuple(a - p for a, p in zip(at, position, strict=True))
        if math.fsum(x * x for x in aim) == 0.0:
            raise s.error("aim_at", "is the lamp's own position: the aim is undefined")
    elif not s.has("aim"):
        raise s.missing("aim", "give 'aim' (a direction) or 'aim_at' (a point)",
                        alternatives=("aim_at",))
    else:
        aim = s.vector("aim", nonzero=True)
    up = s.vector("up", (0.0, 0.0, 1.0), nonzero=True)
    if s.has("photometry"):
        return _photometric_lamp(s, name, position, aim, up)
    i0 = s.number("intensity_cd", lo=0.0)
    if s.has("concentration") and s.has("beam_deg"):
        raise s.error("beam_deg", "give either 'concentration' or 'beam_deg', not both")
    if s.has("beam_deg"):
        beam = s.number("beam_deg", lo=0.0, hi=180.0, lo_open=True)
        if beam >= 180.0:
            raise s.error("beam_deg", "must be < 180 (a beam wider than a hemisphere)")
        c = concentration_for_beam(math.radians(beam))
    else:
        c = s.number("concentration", 1.0, lo=0.0)
    color = s.vector("color", (1.0, 1.0, 1.0), lo=0.0)
    if sum(color) == 0.0:
        raise s.error("color", "must not be black (0, 0, 0)")
    radius = s.number("radius_m", 0.0, lo=0.0)
    lamp = Lamp(name=name, position=position, aim=aim, up=up, intensity_cd=i0, concentration=c,
                color=color, radius_m=radius, **_shaping(s))
    s.finish(extra_allowed=EXTRA_LAMP_KEYS)
    return lamp


def _shaping(s: Section) -> dict[str, Any]:
    """The keys every lamp takes on top of its distribution: cone, flaps, doors,
    attenuation, level, dimmer curve."""
    cone, cone_soft = parse_cone(s, s.raw("cone_deg", None), s.raw("cone_soft_deg", 0.0))
    flaps = parse_flaps(s, s.raw("flaps", None), s.number("flaps_soft_m", 0.0, lo=0.0))
    doors = parse_doors(s, s.raw("doors_deg", None), s.number("doors_soft_deg", 0.0, lo=0.0))
    attenuation = s.vector("attenuation", None, lo=0.0)
    if attenuation is not None and sum(attenuation) == 0.0:
        raise s.error("attenuation", "a0, a1, a2 must not all be 0")
    return {"cone": cone, "cone_soft": cone_soft, "flaps": flaps, "doors": doors,
            "attenuation": attenuation, "level": s.number("level", 1.0, lo=0.0, hi=1.0),
            "dimmer": parse_dimmer(s)}


def _photometric_lamp(s: Section, name: str, position: tuple, aim: tuple, up: tuple) -> Lamp:
    """A lamp whose distribution is a photometric file (``photometry``, relative to the
    config; docs/photometry.md): its peak is ``intensity_cd``, ``radius_m`` defaults to the
    file's luminous opening, the IES tilt factor is applied for the lamp's aim."""
    from rig.photometry_config import photometric_lamp

    return photometric_lamp(s, name, position, aim, up, _shaping, EXTRA_LAMP_KEYS)


#: lamp keys read by later stages (planner limits, rig patch); accepted here
EXTRA_LAMP_KEYS: set[str] = set()


def parse_cone(s: Section, cone_deg: Any, soft_deg: Any) -> tuple[float | None, float]:
    if cone_deg is None:
        if soft_deg not in (None, 0, 0.0):
            raise s.error("cone_soft_deg", "needs 'cone_deg'")
        return None, 0.0
    cone = s.check_number("cone_deg", cone_deg, lo=0.0, hi=180.0)
    soft = s.check_number("cone_soft_deg", soft_deg, lo=0.0)
    if soft > cone:
        raise s.error("cone_soft_deg", f"must be <= cone_deg ({cone:g}), got {soft:g}")
    return math.radians(cone), math.radians(soft)


def parse_flaps(s: Section, raw: Any, soft: float) -> Flaps | None:
    if raw is None:
        return None
    t = Section(raw, s.file, s.where) if isinstance(raw, dict) else None
    if t is None:
        raise s.error("flaps", "must be a table like {x_min = -1, x_max = 1}")
    vals = {}
    for k in FLAP_KEYS:
        v = t.raw(k, None)
        if v is not None:
            vals[k] = s.check_number(f"flaps.{k}", v)
    check_known(s, "flaps", t, FLAP_KEYS)
    check_ordered(s, "flaps", vals, ("x", "y", "z"))
    return Flaps(**vals, soft_m=soft)


def parse_doors(s: Section, raw: Any, soft_deg: float) -> Doors | None:
    if raw is None:
        return None
    t = Section(raw, s.file, s.where) if isinstance(raw, dict) else None
    if t is None:
        raise s.error("doors_deg", "must be a table like {x_min = -30, x_max = 30}")
    vals = {}
    for k in DOOR_KEYS:
        v = t.raw(k, None)
        if v is not None:
            vals[k] = s.check_number(f"doors_deg.{k}", v, lo=-180.0, hi=180.0)
    check_known(s, "doors_deg", t, DOOR_KEYS)
    check_ordered(s, "doors_deg", vals, ("x", "y"))
    return Doors(**{k: math.radians(v) for k, v in vals.items()}, soft=math.radians(soft_deg))


def check_known(s: Section, key: str, t: Section, allowed: tuple[str, ...]) -> None:
    for k in t.keys():
        if k not in allowed:
            raise s.error(f"{key}.{k}", f"unknown key (allowed: {', '.join(allowed)})")


def check_ordered(s: Section, key: str, vals: dict[str, float], axes: tuple[str, ...]) -> None:
    for ax in axes:
        lo, hi = vals.get(f"{ax}_min"), vals.get(f"{ax}_max")
        if lo is not None and hi is not None and lo > hi:
            raise s.error(f"{key}.{ax}_min", f"must be <= {ax}_max ({hi:g}), got {lo:g}")


def parse_dimmer(s: Section) -> DimmerCurve:
    raw = s.raw("dimmer_curve", "linear")
    gamma = s.number("dimmer_exponent", 1.0, lo=0.0, lo_open=True)
    if isinstance(raw, str):
        if raw not in ("linear", "square"):
            raise s.error("dimmer_curve",
                          f"must be 'linear', 'square' or a table [[level, output], ...]; "
                          f"got '{raw}'")
        return DimmerCurve(kind=raw, exponent=gamma)  # type: ignore[arg-type]
    if not isinstance(raw, list) or len(raw) < 2:
        raise s.error("dimmer_curve", "a table needs at least 2 [level, output] points")
    pts = [s.check_vector("dimmer_curve", p, n=2, lo=0.0) for p in raw]
    levels = tuple(p[0] for p in pts)
    outputs = tuple(p[1] for p in pts)
    if levels[0] != 0.0 or levels[-1] != 1.0:
        raise s.error("dimmer_curve", "levels must run from 0 to 1")
    if any(b <= a for a, b in zip(levels, levels[1:], strict=False)):
        raise s.error("dimmer_curve", "levels must be strictly increasing")
    if any(b < a for a, b in zip(outputs, outputs[1:], strict=False)):
        raise s.error("dimmer_curve", "outputs must not decrease")
    return DimmerCurve(kind="table", levels=levels, outputs=outputs, exponent=gamma)


def parse_material(s: Section) -> Material:
    kd = s.number_or_rgb("k_d", (0.8, 0.8, 0.8), lo=0.0, hi=1.0)
    ka = s.number_or_rgb("k_a", kd, lo=0.0, hi=1.0)
    ks = s.number("k_s", 0.0, lo=0.0, hi=1.0)
    ns = s.number("n_s", 10.0, lo=0.0, allow_inf=True)
    model = s.string("specular", "blinn", choices=("blinn", "phong"))
    s.finish()
    return Material(k_a=ka, k_d=kd, k_s=ks, n_s=ns, specular=model)  # type: ignore[arg-type]


def parse_target(s: Section) -> Target:
    """One [[targets]] table → :class:`Target`."""
    name = _name(s)
    position = s.vector("position")
    normal = s.vector("normal", (0.0, 0.0, 1.0), nonzero=True)
    lux = s.number("lux", None, lo=0.0)
    viewer = s.vector("viewer", None)
    mat_sec = s.table("material", None, where=f"{s.where}: material")
    material = parse_material(mat_sec) if mat_sec is not None else Material()
    s.finish(extra_allowed=EXTRA_TARGET_KEYS)
    return Target(name=name, position=position, normal=normal, lux=lux, viewer=viewer,
                  material=material)


#: target keys read by later stages (the planner's brief); accepted here
EXTRA_TARGET_KEYS: set[str] = set()
EXTRA_TARGET_KEYS.update({"lux_min", "lux_max", "measure", "weight", "hard"})  # brief
