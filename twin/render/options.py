"""What a render is asked for and what it gives: :class:`RenderOptions` and
:class:`RenderResult` (luminance [cd/m²], hit share, depth [m], exposure, ray counts)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from twin.render.camera import Camera
from twin.render.tonemap import to_8bit

#: the fidelity levels a preview can be rendered at, cheapest first
LEVELS = ("direct", "shadows", "soft", "bounce")
#: the renderer's two paths: the C passes of twin/_native/shade.c and the numpy reference
PATHS = ("c", "numpy")


@dataclass(frozen=True)
class RenderOptions:
    """How to render: fidelity ``level``; ``samples`` disc samples per pixel–lamp pair (soft);
    ``bounce_samples`` paths per gathered pixel and ``bounces`` k (bounce); ``bounce_stride``
    [px] of the gather lattice; ``subpixels`` s (s × s rays per pixel, averaged);
    ``specular`` "blinn" | "phong"; ``crease_deg`` [°] of smooth normals; ``caster``
    "embree" | "numpy" | "auto"; ``seed``; ``threads`` the most worker threads to use (None:
    all of the shared executor's, :func:`twin.executor.thread_count`)."""

    level: str = "shadows"
    samples: int = 16
    bounce_samples: int = 64
    bounces: int | None = 2
    bounce_stride: int = 8
    subpixels: int = 1
    specular: str = "blinn"
    crease_deg: float = 30.0
    caster: str = "auto"
    seed: int = 0
    threads: int | None = None

    def __post_init__(self) -> None:
        if self.level not in LEVELS:
            raise ValueError(f"unknown fidelity level '{self.level}' ({', '.join(LEVELS)})")
        if self.specular not in ("blinn", "phong"):
            raise ValueError("specular must be 'blinn' or 'phong'")
        if self.samples < 1 or self.subpixels < 1 or self.bounce_stride < 1:
            raise ValueError("samples, subpixels and bounce_stride must be >= 1")
        if self.threads is not None and self.threads < 1:
            raise ValueError("threads must be >= 1")


@dataclass(frozen=True)
class RenderResult:
    """A rendered preview: ``luminance`` (H, W, 3) [cd/m²] linear RGB; ``hit`` (H, W) share
    of each pixel's rays that met the set [1]; ``depth`` (H, W) distance [m] to the first
    surface (inf: none); ``white_cd_m2`` the luminance shown as white and ``tone`` the
    mapping (:mod:`twin.render.tonemap`); ``rays`` counts by kind (camera, transmitted,
    shadow); ``seconds``; ``level``; ``explanation`` lines; ``path`` which of
    :data:`PATHS` rendered it."""

    camera: Camera
    luminance: np.ndarray
    hit: np.ndarray
    depth: np.ndarray
    white_cd_m2: float
    tone: str
    rays: dict = field(default_factory=dict)
    seconds: float = 0.0
    level: str = "shadows"
    explanation: tuple[str, ...] = ()
    path: str = "numpy"

    def image(self) -> np.ndarray:
        """(H, W, 3) uint8 sRGB."""
        return to_8bit(self.luminance, self.white_cd_m2, self.tone)

    @property
    def rays_total(self) -> int:
        """Every ray cast [1]: camera, transmitted and shadow rays."""
        return int(sum(self.rays.values()))
