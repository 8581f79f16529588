"""Reading [[grids]] from a config: calculation surfaces for `rig map` and the plan report.

    [[grids]]
    name = "floor"
    mesh = "floor"                  # the faces of a [[scene.meshes]] part ...
    # rectangle = { corner = [-2, -2, 0.75], u = [4, 0, 0], v = [0, 3, 0] }   # ... or these
    # plane = { point = [0, 0, 0.75], normal = [0, 0, 1] }   with margin = 0.5
    spacing = 0.25                  # [m]; default EN 12464-1: 0.2 · 5^log10(d)
    normal = [0, 0, 1]              # the way the points face (mesh: which faces)
    offset = 0.0                    # [m] points moved along the normal
    inside = false                  # mesh: a room seen from within (its floor, walls)
    levels = [100, 200, 300, 500]   # contour levels [lx] of the map

Every mistake is a :class:`rig.errors.ConfigError` naming the file, the grid and the key.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from functools import partial
from typing import Any

from rig.cameras import as_tables
from rig.errors import ConfigError
from rig.section import Section
from twin.geometry import Mesh
from twin.maps import Grid, face_group_grid, plane_grid, rectangle_grid

KINDS = ("mesh", "rectangle", "plane")


@dataclass(frozen=True)
class GridSpec:
    """A parsed [[grids]] table: its :class:`twin.maps.Grid` and the map's contour
    ``levels`` [lx] (None: chosen from the data); ``build(spacing)`` makes the same grid at
    another spacing [m] (`rig map --spacing`)."""

    grid: Grid
    levels: tuple[float, ...] | None = None
    build: Callable[[float | None], Grid] | None = field(default=None, compare=False)


def parse_grids(sec: Any, cfg: Any) -> dict[str, GridSpec]:
    """The [[grids]] array → {name: GridSpec}."""
    out: dict[str, GridSpec] = {}
    for s in as_tables(sec, "grids"):
        g = parse_grid(s, cfg)
        if g.grid.name in out:
            raise s.error("name", f"two grids are named '{g.grid.name}'")
        out[g.grid.name] = g
    return out


def set_mesh(cfg: Any) -> Mesh:
    """The config's set (an empty mesh without a config or a set)."""
    from twin.geometry import empty

    return empty() if cfg is None else cfg.geometry.mesh


def parse_grid(s: Section, cfg: Any) -> GridSpec:
    name = s.string("name")
    if not name.strip():
        raise s.error("name", "must not be empty")
    given = [k for k in KINDS if s.has(k)]
    if not given:
        raise s.missing("mesh", "give exactly one of 'mesh' (a [[scene.meshes]] name), "
                        "'rectangle' or 'plane'", alternatives=KINDS)
    if len(given) != 1:
        raise s.error(given[1] if len(given) > 1 else "mesh",
                      "give exactly one of 'mesh' (a [[scene.meshes]] name), 'rectangle' or "
                      "'plane'" + (f"; got {', '.join(given)}" if given else ""))
    spacing = s.number("spacing", None, lo=0.0, lo_open=True)
    normal = s.vector("normal", None, nonzero=True)
    offset = s.number("offset", 0.0)
    levels = s.raw("levels", None)
    if levels is not None:
        if not isinstance(levels, list) or not levels:
            raise s.error("levels", "must be a list of illuminances [lx]")
        levels = tuple(s.check_number("levels", x, lo=0.0) for x in levels)
        if any(b <= a for a, b in zip(levels, levels[1:], strict=False)):
            raise s.error("levels", "must be strictly increasing")
    kind = given[0]
    try:
        if kind == "mesh":
            part = s.string("mesh")
            mesh = set_mesh(cfg)
            if part not in mesh.parts:
                known = ", ".join(mesh.parts) or "none"
                raise s.error("mesh", f"no [[scene.meshes]] named '{part}' (known: {known})")
            inside = s.boolean("inside", False)
            build = partial(face_group_grid, name, mesh, part, normal=normal, offset=offset,
                            inside=inside)
        elif kind == "rectangle":
            t = s.table("rectangle")
            corner, u, v = t.vector("corner"), t.vector("u"), t.vector("v")
            t.finish()
            build = partial(rectangle_grid, name, corner, u, v, normal=normal, offset=offset)
        else:
            t = s.table("plane")
            point, pn = t.vector("point"), t.vector("normal", nonzero=True)
            t.finish()
            mesh = set_mesh(cfg)
            if mesh.n_faces == 0:
                raise s.error("plane", "a plane grid spans the set's geometry, and this "
                              "config has no [[scene.meshes]]: use 'rectangle'")
            margin = s.number("margin", 0.0, lo=0.0)
            build = partial(plane_grid, name, point, pn, mesh.bounds, margin=margin,
                            offset=offset)
        grid = build(spacing=spacing)
    except ConfigError:
        raise
    except ValueError as exc:  # the geometry refused: name the key it came from
        key = "spacing" if "spacing" in str(exc) else "normal" if "faces (" in str(exc) \
            else kind
        raise s.error(key, str(exc)) from None
    s.finish()
    return GridSpec(grid, levels, build)


def grid_for(cfg: Any, name: str, spacing: float | None = None) -> GridSpec:
    """The [[grids]] entry ``name`` (at ``spacing`` [m] instead of its own, if given), or
    else a face-group grid on the mesh part of that name (``spacing``, default EN 12464-1).
    KeyError when neither exists; ValueError when the spacing gives too many points."""
    if name in cfg.grids:
        spec = cfg.grids[name]
        if spacing is None or spec.build is None:
            return spec
        return GridSpec(spec.build(spacing=spacing), spec.levels, spec.build)
    mesh = set_mesh(cfg)
    if name in mesh.parts:
        return GridSpec(face_group_grid(name, mesh, name, spacing))
    raise KeyError(name)
