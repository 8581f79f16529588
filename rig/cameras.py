"""Reading [[cameras]] from a config: viewpoints for `rig render` previews.

    [[cameras]]
    name = "main"
    position = [1.5, -6.0, 2.2]     # [m]
    look_at = [0.0, 0.0, 1.2]       # [m]
    up = [0.0, 0.0, 1.0]            # default world +z
    fov_deg = 60.0                  # horizontal field of view [°]
    resolution = [640, 360]         # [px] width, height
    exposure = 100.0                # luminance [cd/m²] shown as white, or "auto"
    tone = "linear"                 # or "reinhard" (docs/render.md)

Every mistake is a :class:`rig.errors.ConfigError` naming the file, the camera and the key.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from rig.section import Section
from twin.render.camera import Camera
from twin.render.tonemap import DEFAULT_WHITE, TONES

MAX_PIXELS = 40_000_000


def parse_cameras(sec: Any, cfg: Any) -> dict[str, Camera]:
    """The [[cameras]] array (a list of Sections) → {name: :class:`twin.render.camera.Camera`}."""
    out: dict[str, Camera] = {}
    for s in as_tables(sec, "cameras"):
        cam = parse_camera(s)
        if cam.name in out:
            raise s.error("name", f"two cameras are named '{cam.name}'")
        out[cam.name] = cam
    return out


def as_tables(sec: Any, key: str) -> list[Section]:
    """An array of tables as given by the config (a list of Sections); a single [key] table
    is refused with a hint to write [[key]]."""
    if isinstance(sec, Section):
        raise sec.error(None, f"write [[{key}]] (an array of tables), not [{key}]")
    return list(sec)


def parse_camera(s: Section) -> Camera:
    name = s.string("name")
    if not name.strip():
        raise s.error("name", "must not be empty")
    pos = s.vector("position")
    at = s.vector("look_at")
    if np.allclose(pos, at, rtol=0, atol=0):
        raise s.error("look_at", "is the camera's own position: the view is undefined")
    up = s.vector("up", (0.0, 0.0, 1.0), nonzero=True)
    f = np.subtract(at, pos)
    if np.linalg.norm(np.cross(f, up)) <= 1e-9 * np.linalg.norm(f) * np.linalg.norm(up):
        raise s.error("up", "is parallel to the viewing direction (look_at - position)")
    fov = s.number("fov_deg", 60.0, lo=0.0, lo_open=True)
    if fov >= 180.0:
        raise s.error("fov_deg", f"must be < 180, got {fov:g}")
    res = s.raw("resolution", [640, 360])
    if (not isinstance(res, list) or len(res) != 2
            or any(isinstance(x, bool) or not isinstance(x, int) or x < 1 for x in res)):
        raise s.error("resolution", f"must be [width, height], two integers >= 1, got {res!r}")
    if res[0] * res[1] > MAX_PIXELS:
        raise s.error("resolution", f"{res[0]} x {res[1]} is more than {MAX_PIXELS} pixels")
    raw = s.raw("exposure", DEFAULT_WHITE)
    if raw == "auto":
        white = None
    else:
        white = s.check_number("exposure", raw, lo=0.0, lo_open=True,
                               what="(the luminance in cd/m² shown as white, or \"auto\") ")
    tone = s.string("tone", "linear", choices=TONES)
    s.finish()
    return Camera(name=name, position=pos, look_at=at, up=up, fov=math.radians(fov),
                  width=res[0], height=res[1], white_cd_m2=white, tone=tone)
