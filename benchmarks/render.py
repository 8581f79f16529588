"""Preview rendering speed: rays per second of `rig render` against raw embreex in the same run.

A 640×360 preview of configs/studio-set.toml (camera "main", 1 ray per pixel) at the
shadows level: camera rays, rays continued through the glass and the gel, and one shadow ray
per lit pixel–lamp pair (through the gel per RGB channel). The renderer's rate is all those
rays divided by the whole render time (ray generation, Warn kernel, shading, tone mapping
excluded). The baseline is embreex's own ``EmbreeScene.run`` on the same camera rays
(INTERSECT, output=1) and on the renderer's shadow rays' count (OCCLUDED), on the same two
threads, on the same scene — nothing of ours in the loop. Goal: ≥ 60 % of the raw
intersection rate.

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

from rig.config import load_config  # noqa: E402
from twin.camera import pixel_rays  # noqa: E402
from twin.render import RenderOptions, render  # noqa: E402

THREADS = 2


def raw_rate(mesh, o: np.ndarray, d: np.ndarray, query: str, n_rays: int, repeat: int,
             ) -> float:
    """Rays per second of embreex alone on ``n_rays`` rays (the given ones, tiled), split
    over THREADS threads like the renderer's caster."""
    scene = rtcore_scene.EmbreeScene()
    c = 0.5 * (mesh.bounds[0] + mesh.bounds[1])
    TriangleMesh(scene, (mesh.vertices - c).astype(np.float32), mesh.faces.astype(np.int32))
    reps = -(-n_rays // len(o))
    o32 = np.ascontiguousarray(np.tile(o - c, (reps, 1))[:n_rays], np.float32)
    d32 = np.ascontiguousarray(np.tile(d, (reps, 1))[:n_rays], np.float32)
    t32 = np.full(n_rays, 1e30, np.float32)
    if query == "OCCLUDED":  # shadow rays are short: stop them at 3 m like a lamp distance
        t32[:] = 3.0
    edges = np.linspace(0, n_rays, THREADS + 1).astype(int)

    def one(a: int, b: int) -> None:
        if query == "INTERSECT":
            scene.run(o32[a:b], d32[a:b], dists=t32[a:b], query="INTERSECT", output=1)
        else:
            scene.run(o32[a:b], d32[a:b], dists=t32[a:b], query="OCCLUDED")

    best = np.inf
    with ThreadPoolExecutor(THREADS) as ex:
        for _ in range(repeat):
            t0 = time.perf_counter()
            list(ex.map(lambda ab: one(*ab), zip(edges[:-1], edges[1:], strict=True)))
            best = min(best, time.perf_counter() - t0)
    return n_rays / best


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--config", default=os.path.join(os.path.dirname(__file__), "..",
                                                     "configs", "studio-set.toml"))
    ap.add_argument("--camera", default="main")
    ap.add_argument("--level", default="shadows")
    args = ap.parse_args()
    cfg = load_config(args.config)
    mesh = cfg.sections["scene"].mesh
    cam = cfg.sections["cameras"][args.camera]
    opt = RenderOptions(level=args.level, threads=THREADS)
    render(cfg.scene, mesh, cam, opt)  # warm-up: imports, Embree scene build
    best = None
    for _ in range(args.repeat):
        res = render(cfg.scene, mesh, cam, opt)
        if best is None or res.seconds < best.seconds:
            best = res
    o, d = pixel_rays(cam)
    n_cam = best.rays["camera"] + best.rays["transmitted"]
    n_sh = best.rays["shadow"]
    r_int = raw_rate(mesh, o, d, "INTERSECT", n_cam, args.repeat)
    # shadow-like rays: from the camera's first hits toward the key lamp's position
    r_occ = raw_rate(mesh, o, d, "OCCLUDED", max(n_sh, 1), args.repeat)
    ours = best.rays_total / best.seconds
    raw_time = n_cam / r_int + n_sh / r_occ
    rows = [
        ("rig render (all of it)", best.rays_total, best.seconds, ours),
        ("embreex INTERSECT, camera rays", n_cam, n_cam / r_int, r_int),
        ("embreex OCCLUDED, as many rays", n_sh, n_sh / r_occ, r_occ),
        ("embreex alone, same ray mix", best.rays_total, raw_time, best.rays_total / raw_time),
    ]
    print(f"scene {os.path.basename(args.config)}: {mesh.n_faces} triangles, "
          f"{len(cfg.scene.lamps)} lamps; camera {cam.name} {cam.width}x{cam.height}; "
          f"level {args.level}; {THREADS} threads; best of {args.repeat}")
    print(f"rays: {best.rays}")
    print(f"{'':34s} {'rays':>10s} {'seconds':>9s} {'M rays/s':>9s}")
    for name, n, s, r in rows:
        print(f"{name:34s} {n:10,d} {s:9.3f} {r / 1e6:9.2f}")
    print(f"ratio rig render / raw INTERSECT rate: {ours / r_int:.2f} (goal >= 0.60)")
    print(f"ratio rig render / raw same ray mix:   {ours / (best.rays_total / raw_time):.2f}")


if __name__ == "__main__":
    main()
