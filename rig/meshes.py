"""Reading the set geometry of a config: [[scene.meshes]] and the [scene] fidelity keys.

Each [[scene.meshes]] table is either a mesh file (``file = "set.obj"``: OBJ, STL, PLY, GLB,
whatever trimesh reads; relative paths are relative to the config file) or a primitive
(``primitive = "box" | "quad" | "plane" | "disc" | "sphere" | "cylinder"`` with its size keys),
with an optional transform (``scale``, then ``rotate_deg`` about x, y, z, then ``translate``)
and a material (``reflectance``, ``k_s``, ``n_s``, ``transmittance``, ``refractive_index``,
``two_sided``). [scene] also takes ``fidelity``, ``samples``, ``bounces`` and ``tolerance``
(the defaults of ``rig predict``). Keys are documented in docs/config.md and docs/fidelity.md.

Bad input is a :class:`rig.errors.ConfigError` naming the file, the object and the key; a mesh
file that is partly usable (NaN vertices, degenerate faces) loads with a
:class:`rig.errors.ConfigWarning` naming what was dropped.
"""

from __future__ import annotations

import io
import warnings
from pathlib import Path
from typing import Any

import numpy as np

from rig.errors import ConfigError, ConfigWarning
from rig.section import Section
from rig.userfile import regular_file_problem
from twin import geometry as geo
from twin.fidelity import LEVELS, SetGeometry
from twin.wording import count

#: mesh formats that are always text, decoded here rather than by trimesh
TEXT_FORMATS = ("obj", "off")
#: the control bytes a text file may hold: tab, newline, vertical tab, form feed, return
TEXT_CONTROLS = frozenset(b"\t\n\v\f\r")
PRIMITIVES = ("box", "quad", "plane", "disc", "sphere", "cylinder")
#: size keys each primitive reads (besides the transform and the material)
PRIMITIVE_KEYS = {
    "box": ("extents",),
    "quad": ("size",), "plane": ("size",),
    "disc": ("radius", "sections"),
    "sphere": ("radius", "subdivisions"),
    "cylinder": ("radius", "height", "sections"),
}


def parse_scene_geometry(sec: Section, cfg: Any) -> SetGeometry:
    """The [scene] Section → :class:`twin.fidelity.SetGeometry` (mesh and fidelity defaults)."""
    level = sec.string("fidelity", "direct", choices=LEVELS)
    samples = sec.integer("samples", 64, lo=1, hi=1 << 20)
    bounces = parse_bounces(sec, sec.raw("bounces", "auto"))
    tolerance = sec.number("tolerance", None, lo=0.0, hi=1.0, lo_open=True)
    if tolerance is not None and tolerance >= 1.0:
        raise sec.error("tolerance", f"must be < 1 (a relative tolerance), got {tolerance:g}")
    base = Path(cfg.path).parent if cfg is not None and getattr(cfg, "path", None) else Path()
    meshes = [parse_mesh(s, base) for s in sec.tables("meshes", "mesh")]
    names = [m.parts[0] for m in meshes if m.parts]
    for n in names:
        if names.count(n) > 1:
            raise sec.error("meshes", f"two meshes are named '{n}'")
    return SetGeometry(mesh=geo.combine(meshes), fidelity=level, samples=samples,
                       bounces=bounces, tolerance=tolerance)


def parse_bounces(sec: Section, raw: Any) -> int | None:
    """An integer ≥ 0, or "auto" (unbiased: Russian roulette, see twin.bounce) → None."""
    if raw == "auto":
        return None
    if isinstance(raw, bool) or not isinstance(raw, int) or raw < 0 or raw > 1000:
        raise sec.error("bounces", f"must be an integer 0..1000 or \"auto\", got {raw!r}")
    return raw


def parse_material(s: Section) -> geo.SurfaceMaterial:
    rho = s.number_or_rgb("reflectance", (0.5, 0.5, 0.5), lo=0.0, hi=1.0)
    kt = s.number_or_rgb("transmittance", (0.0, 0.0, 0.0), lo=0.0, hi=1.0)
    for c, (r, t) in enumerate(zip(rho, kt, strict=True)):
        if r + t > 1.0 + 1e-12:
            raise s.error("transmittance", f"reflectance + transmittance must be <= 1 (energy "
                          f"is conserved); channel {'RGB'[c]} has {r:g} + {t:g} = {r + t:g}")
    ks = s.number("k_s", 0.0, lo=0.0, hi=1.0)
    ns = s.number("n_s", 10.0, lo=0.0, allow_inf=True)
    eta = s.number("refractive_index", 1.0, lo=0.0, lo_open=True)
    two = s.boolean("two_sided", True)
    return geo.SurfaceMaterial(reflectance=rho, k_s=ks, n_s=ns, transmittance=kt,
                               refractive_index=eta, two_sided=two, name=s.where)


def parse_transform(s: Section) -> np.ndarray:
    translate = s.vector("translate", (0.0, 0.0, 0.0))
    rotate = s.vector("rotate_deg", (0.0, 0.0, 0.0))
    raw = s.raw("scale", 1.0)
    if isinstance(raw, list | tuple):
        scale = s.check_vector("scale", raw, lo=0.0)
    else:
        scale = (s.check_number("scale", raw, lo=0.0),) * 3
    if any(x == 0.0 for x in scale):
        raise s.error("scale", "must not be 0 (the mesh would be flattened)")
    return geo.transform_matrix(translate, rotate, scale)


def parse_mesh(s: Section, base: Path) -> geo.Mesh:
    """One [[scene.meshes]] table → a one-part :class:`twin.geometry.Mesh`."""
    name = s.string("name", None) or s.where
    if s.has("file") and s.has("primitive"):
        raise s.error("primitive", "give either 'file' or 'primitive', not both")
    if not s.has("file") and not s.has("primitive"):
        raise s.missing("file", f"a mesh needs 'file' or 'primitive' ({', '.join(PRIMITIVES)})",
                        alternatives=("primitive",))
    material = parse_material(s)
    if s.has("file"):
        mesh = load_mesh_file(s, base, material, name)
    else:
        mesh = primitive(s, material, name)
    matrix = parse_transform(s)
    s.finish()
    return geo.transformed(mesh, matrix)


def _positive(s: Section, key: str, default: Any = ...) -> float:
    v = s.number(key) if default is ... else s.number(key, default)
    if v is None or not v > 0:
        raise s.error(key, f"must be > 0, got {v}")
    return float(v)


def primitive(s: Section, material: geo.SurfaceMaterial, name: str) -> geo.Mesh:
    kind = s.string("primitive", choices=PRIMITIVES)
    if kind == "box":
        ext = s.vector("extents", lo=0.0)
        if min(ext) <= 0:
            raise s.error("extents", "every extent must be > 0")
        return geo.box(ext, material, name)
    if kind in ("quad", "plane"):
        size = s.vector("size", n=2, lo=0.0)
        if min(size) <= 0:
            raise s.error("size", "width and depth must be > 0")
        return geo.quad(size, material, name)
    if kind == "disc":
        return geo.disc(_positive(s, "radius"), s.integer("sections", 64, lo=3, hi=100000),
                        material, name)
    if kind == "sphere":
        return geo.sphere(_positive(s, "radius"), s.integer("subdivisions", 3, lo=0, hi=7),
                          material, name)
    return geo.cylinder(_positive(s, "radius"), _positive(s, "height"),
                        s.integer("sections", 32, lo=3, hi=100000), material, name)


def load_mesh_file(s: Section, base: Path, material: geo.SurfaceMaterial,
                   name: str) -> geo.Mesh:
    """Read a mesh file with trimesh; drop unusable faces with a warning naming them."""
    import trimesh

    fname = s.string("file")
    path = Path(fname) if Path(fname).is_absolute() else base / fname
    shown = str(path)
    problem = regular_file_problem(path)  # a stat only: a FIFO or device is never opened
    if problem is not None:
        raise s.error("file", f"mesh file '{shown}' {problem}")
    ext = path.suffix.lower().lstrip(".")
    try:
        if ext in TEXT_FORMATS:  # decoded here: trimesh would need charset_normalizer
            data = io.BytesIO(mesh_text(s, path, shown).encode("utf-8"))
            tm = trimesh.load(data, file_type=ext, force="mesh", process=False,
                              resolver=trimesh.resolvers.FilePathResolver(str(path)))
        else:
            tm = trimesh.load(str(path), force="mesh", process=False)
    except ConfigError:
        raise
    except ImportError as exc:
        raise s.error("file", f"mesh file '{shown}': reading it needs the optional module "
                      f"'{exc.name}' (pip install {exc.name})") from None
    except Exception as exc:  # trimesh raises many kinds for a file it cannot parse
        raise s.error("file", f"mesh file '{shown}' could not be read: "
                      f"{type(exc).__name__}: {exc}") from None
    v = np.asarray(getattr(tm, "vertices", np.zeros((0, 3))), float)
    f = np.asarray(getattr(tm, "faces", np.zeros((0, 3))), np.int64)
    if f.size == 0:
        raise s.error("file", f"mesh file '{shown}' holds no triangles (empty, or not a mesh "
                      f"format trimesh could parse)")
    v, f, rep = geo.clean_arrays(v, f)
    if len(f) == 0:
        raise s.error("file", f"mesh file '{shown}' has no usable triangle: "
                      f"{_dropped(rep)} of {count(rep.dropped, 'face')}")
    if rep.dropped:
        warnings.warn(ConfigWarning(
            f"{s.file}: {s.where}: key 'file': mesh file '{shown}': dropped {_dropped(rep)} "
            f"(kept {count(len(f), 'face')})"), stacklevel=2)
    used = np.unique(f)
    remap = np.full(len(v), -1, np.int64)
    remap[used] = np.arange(len(used))
    return geo.from_arrays(v[used], remap[f], material, name)


def mesh_text(s: Section, path: Path, shown: str) -> str:
    """The text of a text-format mesh file (OBJ, OFF): UTF-8, else legacy 8-bit text read as
    Latin-1; bytes no text file holds (NUL and other controls) are refused as binary."""
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise s.error("file", f"mesh file '{shown}' cannot be read: "
                      f"{exc.strerror or exc}") from None
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError:
        pass
    bad = next((i for i, b in enumerate(data) if b < 32 and b not in TEXT_CONTROLS), None)
    if bad is not None:
        raise s.error("file", f"mesh file '{shown}' is not text (byte 0x{data[bad]:02x} at "
                      f"offset {bad}): a .{path.suffix.lower().lstrip('.')} file is text")
    return data.decode("latin-1")


def _dropped(rep: geo.CleanReport) -> str:
    parts = [count(n, noun) + rest for n, noun, rest in (
        (rep.nonfinite, "face", " with NaN/inf vertices"),
        (rep.degenerate, "degenerate face", ""),
        (rep.bad_index, "face", " with bad vertex indices")) if n]
    return ", ".join(parts) or "nothing"


__all__ = ["parse_scene_geometry", "parse_mesh", "PRIMITIVES"]
