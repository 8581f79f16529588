"""Rendering a preview: the work items over the camera's rays, on the shared worker threads
(:mod:`twin.executor`), through
whichever path applies (:class:`twin.render.trace.Tracer`), then the bounce pass and the
image's assembly and exposure. The model and the passes are in the Notes of
:mod:`twin.render`."""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import replace

import numpy as np

from twin import executor
from twin.geometry import Mesh
from twin.render import native_path
from twin.render.camera import Camera
from twin.render.context import Context
from twin.render.indirect import gathered_pixels, indirect_light
from twin.render.numpy_path import NumpyTracer
from twin.render.options import RenderOptions, RenderResult
from twin.render.tonemap import auto_white
from twin.render.trace import Layer, Onward, Traced, Tracer, new_counts
from twin.scene import Scene

#: the smallest work item of a guided path's tail [camera rays]
MIN_CHUNK = 2048


class _Progress:
    """Ray counts, layers and the progress callback, merged as the work items finish."""

    def __init__(self, total: int, progress: Callable[[int, int], None] | None) -> None:
        self.counts = new_counts()
        self.layers: list[Layer] = []
        self.done, self.total, self.progress = 0, total, progress

    def add(self, res: Traced, k: int) -> None:
        for key, v in res.counts.items():
            self.counts[key] += v
        self.layers.extend(res.layers)
        self.tick(k)

    def tick(self, k: int) -> None:
        self.done += k
        if self.progress is not None and k:
            self.progress(min(self.done, self.total), self.total)


def render(scene: Scene, mesh: Mesh, cam: Camera, options: RenderOptions | None = None,
           progress: Callable[[int, int], None] | None = None) -> RenderResult:
    """Render ``scene`` (lamps, ambient) among the set ``mesh`` through ``cam``.

    ``progress(done, total)`` is called as work units (camera rays, then gathered pixels)
    finish. Returns a :class:`twin.render.RenderResult` whose ``luminance`` is in cd/m².
    """
    opt = options or RenderOptions()
    t0 = time.perf_counter()
    big = replace(cam, width=cam.width * opt.subpixels, height=cam.height * opt.subpixels)
    ctx = Context(scene, mesh, big, opt)
    tracer: Tracer = native_path.tracer(ctx, big) or NumpyTracer(ctx, big)
    n = big.width * big.height
    out, depth = np.zeros((n, 3)), tracer.new_depth(n)
    bounce = opt.level == "bounce"
    acc = _Progress(n + (gathered_pixels(n, opt.bounce_stride) if bounce else 0), progress)
    _trace_all(tracer, n, out, depth, acc)
    why = [_level_text(ctx, acc.counts)]
    if bounce and mesh.n_faces and acc.layers:
        e_ind, text, _ = indirect_light(ctx, big, acc.layers, depth, acc.tick)
        for lay, e in zip(acc.layers, e_ind, strict=True):
            np.add.at(out, lay.ray, lay.w_rho * e / math.pi)
        why.append(text)
    lum, hit, dep = _pixels(cam, opt.subpixels, out, depth)
    white = cam.white_cd_m2 if cam.white_cd_m2 is not None else auto_white(lum)
    if cam.white_cd_m2 is None:
        why.append(f"exposure: auto, white = {white:.4g} cd/m² (99th percentile of lit pixels)")
    else:
        why.append(f"exposure: white = {white:.4g} cd/m² ({cam.tone})")
    return RenderResult(camera=cam, luminance=lum, hit=hit, depth=dep, white_cd_m2=white,
                        tone=cam.tone, rays=acc.counts, seconds=time.perf_counter() - t0,
                        level=opt.level, explanation=tuple(why), path=tracer.name)


def _trace_all(tracer: Tracer, n: int, out: np.ndarray, depth: np.ndarray,
               acc: _Progress) -> None:
    """Every camera ray, in work items on the render threads, then the rays that go on
    through glass and gels of every item together (few rays, one pass per surface)."""
    threads = executor.lanes(tracer.ctx.opt.threads)
    spans = _spans(n, tracer.chunk, threads if tracer.guided else 0)
    going: list[Onward] = []

    def work(span: tuple[int, int]) -> Traced:
        res = tracer.camera(span[0], span[1], out, depth)
        if res.onward is not None:
            going.append(res.onward)
        return res

    for (a, b), res in zip(spans, executor.map_ordered(work, spans, threads), strict=True):
        acc.add(res, b - a)
    if going:
        acc.add(tracer.onward(Onward.joined(going), out, depth), 0)


def _pixels(cam: Camera, s: int, out: np.ndarray, depth: np.ndarray,
            ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The image of the s × s rays per pixel: mean luminance (H, W, 3) [cd/m²], the share of
    rays that hit (H, W) [1] and the nearest depth (H, W) [m]."""
    hit = np.isfinite(depth)
    h, w = cam.height, cam.width
    if s == 1:  # one ray per pixel: the arrays are the image (a mean of one is exact)
        return out.reshape(h, w, 3), hit.reshape(h, w).astype(float), depth.reshape(h, w)
    return (out.reshape(h, s, w, s, 3).mean(axis=(1, 3)),
            hit.reshape(h, s, w, s).mean(axis=(1, 3)), depth.reshape(h, s, w, s).min(axis=(1, 3)))


def _spans(n: int, chunk: int, threads: int) -> list[tuple[int, int]]:
    """Work items (a, b) over n camera rays: ``chunk`` rays each, or with ``threads`` > 0
    guided (each item at most 1/(2·threads) of what is left, down to MIN_CHUNK) so the
    threads finish together instead of one waiting for the other's last big item."""
    out, a = [], 0
    while a < n:
        k = chunk if threads <= 0 else max(min(chunk, (n - a) // (2 * threads)), MIN_CHUNK)
        out.append((a, min(n, a + k)))
        a = out[-1][1]
    return out


def _level_text(ctx: Context, counts: dict) -> str:
    lvl = ctx.opt.level
    if lvl == "direct":
        from twin.photometry.models import models_text

        return (f"direct: no occlusion (no shadow rays); lamp models: "
                f"{models_text(ctx.scene.lamps)}")
    if lvl == "shadows":
        return f"shadows: one ray per lit pixel–lamp pair ({counts['shadow']} rays, gels per RGB)"
    return (f"{lvl}: disc lamps sampled with {ctx.opt.samples} rays per lit pixel–lamp pair, "
            f"point lamps one ray ({counts['shadow']} shadow rays)")
