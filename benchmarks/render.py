"""Preview rendering speed: rays per second of `rig render` against raw embreex in the same run.

A 640×360 preview of configs/studio-set.toml (camera "main", 1 ray per pixel) at the
shadows level: camera rays, rays continued through the glass and the gel, and one shadow ray
per lit pixel–lamp pair (through the gel per RGB channel). The renderer's rate is all those
rays divided by the whole time of ``render()`` — ray generation, the Warn kernel, shading,
the extra queries of gel pairs (not counted as rays) and the image's assembly are all inside
it; only the 8-bit tone mapping (``RenderResult.image()``) is not part of a render. The
baseline is embreex's own ``EmbreeScene.run`` on the same camera rays (INTERSECT, output=1)
and on shadow rays from every first hit to every lamp (OCCLUDED), on the same two threads, on
the same scene — nothing of ours in the loop. Goal: ≥ 60 % of the raw intersection rate.

Both sides build their Embree scenes outside the timing: the baseline before its loop, the
renderer once per set (it keeps a set's scenes and corner normals for the next render of the
same mesh, e.g. a preview after a settings change); the first, cold render is printed too.

For the reader of the ratio, more rows in the same run: the renderer's numpy path (the
reference the compiled passes of twin/_native/shade.c replace; the Warn kernel under it is
whichever twin.direct uses), the Warn kernel alone
(``unit_contributions`` at every first hit, as the renderer calls it, normal incidence) and
the "floor" — raw Embree for the same ray mix plus that kernel: the time a renderer that
evaluated the kernel at every hit and did nothing else would take (the compiled path skips
the kernel on pairs facing away, so it is a yardstick, not a strict bound).

    python benchmarks/render.py [--repeat K] [--config F] [--camera NAME] [--level L]
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from concurrent.futures import ThreadPoolExecutor

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

from embreex import rtcore_scene  # noqa: E402
from embreex.mesh_construction import TriangleMesh  # noqa: E402

import twin.render  # noqa: E402
import twin.render.native_path  # noqa: E402
from rig.config import load_config  # noqa: E402
from twin.direct import pack_lamps, unit_contributions  # noqa: E402
from twin.render import RenderOptions, render  # noqa: E402
from twin.render.camera import pixel_rays  # noqa: E402

THREADS = 2


def embree_scene(mesh):
    scene = rtcore_scene.EmbreeScene()
    c = 0.5 * (mesh.bounds[0] + mesh.bounds[1])
    TriangleMesh(scene, (mesh.vertices - c).astype(np.float32), mesh.faces.astype(np.int32))
    return scene, c


class Raw:
    """embreex alone on the renderer's kinds of rays, built once here in numpy outside the
    timing: INTERSECT on the camera rays, and OCCLUDED on shadow rays from every first hit to
    every lamp (stopping short of it), each split over THREADS threads of one pool."""

    def __init__(self, mesh, cam, lamps) -> None:
        self.scene, c = embree_scene(mesh)
        self.pool = ThreadPoolExecutor(THREADS)
        o, d = pixel_rays(cam)
        self.cam_rays = (np.ascontiguousarray(o - c, np.float32),
                         np.ascontiguousarray(d, np.float32), np.full(len(o), 1e30, np.float32))
        o32, d32, t32 = self.cam_rays
        hit = self.scene.run(o32, d32, dists=t32, query="INTERSECT", output=1)
        ok = hit["primID"] >= 0
        x = o32[ok] + hit["tfar"][ok, None] * d32[ok]
        so, sd, st = [], [], []
        for lp in lamps:
            v = (np.asarray(lp.position, float) - c).astype(np.float32) - x
            dist = np.linalg.norm(v, axis=1)
            so.append(x + 1e-4 * v / dist[:, None])
            sd.append(v / dist[:, None])
            st.append(dist - 2e-4)
        self.shadow_rays = tuple(np.ascontiguousarray(a, np.float32) for a in
                                 (np.vstack(so), np.vstack(sd), np.concatenate(st)))
        self.hits = (x + c).astype(np.float64)

    def seconds(self, query: str) -> float:
        """One timed run of embreex's ``run`` over the camera ("INTERSECT") or shadow
        ("OCCLUDED") rays."""
        o32, d32, t32 = self.cam_rays if query == "INTERSECT" else self.shadow_rays
        edges = np.linspace(0, len(o32), THREADS + 1).astype(int)

        def one(ab: tuple[int, int]) -> None:
            a, b = ab
            if query == "INTERSECT":
                self.scene.run(o32[a:b], d32[a:b], dists=t32[a:b], query="INTERSECT", output=1)
            else:
                self.scene.run(o32[a:b], d32[a:b], dists=t32[a:b], query="OCCLUDED")

        t0 = time.perf_counter()
        list(self.pool.map(one, zip(edges[:-1], edges[1:], strict=True)))
        return time.perf_counter() - t0


def kernel_seconds(points: np.ndarray, lamps, repeat: int) -> float:
    """Best seconds of the Warn kernel (``unit_contributions``, its own two threads) at
    ``points`` [m] for every lamp, at normal incidence as the renderer asks for it."""
    pack = pack_lamps(lamps)
    best = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        unit_contributions(points, None, pack)
        best = min(best, time.perf_counter() - t0)
    return best


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=10)
    ap.add_argument("--config", default=os.path.join(os.path.dirname(__file__), "..",
                                                     "configs", "studio-set.toml"))
    ap.add_argument("--camera", default="main")
    ap.add_argument("--level", default="shadows")
    args = ap.parse_args()
    cfg = load_config(args.config)
    mesh = cfg.geometry.mesh
    cam = cfg.cameras[args.camera]
    opt = RenderOptions(level=args.level, threads=THREADS)
    cold = render(cfg.scene, mesh, cam, opt)  # warm-up: imports, the set's Embree scenes
    raw = Raw(mesh, cam, cfg.scene.lamps)
    raw.seconds("INTERSECT")  # warm-up: the pool's threads
    best, t_int, t_occ = None, np.inf, np.inf
    for _ in range(args.repeat):  # interleaved: the machine is shared, its load drifts
        res = render(cfg.scene, mesh, cam, opt)
        if best is None or res.seconds < best.seconds:
            best = res
        t_int = min(t_int, raw.seconds("INTERSECT"))
        t_occ = min(t_occ, raw.seconds("OCCLUDED"))
    ref = None  # the numpy path (the reference), when the compiled one is what ran
    handle = twin.render.native_path._C
    if handle is not None:
        twin.render.native_path._C = None
        try:
            for _ in range(max(1, args.repeat // 2)):
                r = render(cfg.scene, mesh, cam, opt)
                ref = r.seconds if ref is None else min(ref, r.seconds)
        finally:
            twin.render.native_path._C = handle
    n_cam = best.rays["camera"] + best.rays["transmitted"]
    n_sh = best.rays["shadow"]
    r_int, r_occ = len(raw.cam_rays[0]) / t_int, len(raw.shadow_rays[0]) / t_occ
    t_kernel = kernel_seconds(raw.hits, cfg.scene.lamps, args.repeat)
    ours = best.rays_total / best.seconds
    raw_time = n_cam / r_int + n_sh / r_occ
    floor = raw_time + t_kernel
    path = "C passes" if handle is not None else "numpy path"
    rows = [
        (f"rig render (all of it, {path})", best.rays_total, best.seconds, ours),
        ("embreex INTERSECT, camera rays", n_cam, n_cam / r_int, r_int),
        ("embreex OCCLUDED, hits → lamps", n_sh, n_sh / r_occ, r_occ),
        ("embreex alone, same ray mix", best.rays_total, raw_time, best.rays_total / raw_time),
        ("Warn kernel alone, first hits", len(raw.hits), t_kernel, len(raw.hits) / t_kernel),
        ("floor: embreex mix + kernel", best.rays_total, floor, best.rays_total / floor),
    ]
    if ref is not None:
        rows.insert(1, ("rig render, numpy render path", best.rays_total, ref,
                        best.rays_total / ref))
    print(f"scene {os.path.basename(args.config)}: {mesh.n_faces} triangles, "
          f"{len(cfg.scene.lamps)} lamps; camera {cam.name} {cam.width}x{cam.height}; "
          f"level {args.level}; {THREADS} threads; best of {args.repeat} interleaved repeats")
    print(f"rays: {best.rays}; first (cold) render, building the set's Embree scenes: "
          f"{cold.seconds:.3f} s")
    print(f"{'':38s} {'rays':>10s} {'seconds':>9s} {'M rays/s':>9s}")
    for name, n, s, r in rows:
        print(f"{name:38s} {n:10,d} {s:9.3f} {r / 1e6:9.2f}")
    print(f"ratio rig render / raw INTERSECT rate: {ours / r_int:.2f} (goal >= 0.60)")
    print(f"ratio rig render / raw same ray mix:   {ours / (best.rays_total / raw_time):.2f}")
    print(f"ratio of the floor / raw INTERSECT rate: {best.rays_total / floor / r_int:.2f} "
          f"(Embree plus the Warn kernel at every hit, nothing else)")


if __name__ == "__main__":
    main()
