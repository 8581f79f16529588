"""The fidelity trade, measured: error against time for each level, sample count and Radiance.

Six scenes — an open set, a set with furniture and a flag casting soft shadows, a white
cyc room where bounce light matters, and three integrating spheres (grey ρ = 0.7 and 0.5,
saturated ρ = (0.9, 0.1, 0.1)) whose answer is exact — each run at every fidelity level and
several sample counts, against a converged reference computed in the same run (4096 disc
samples, 4096 unbiased bounce paths) and, for the spheres, against the exact answer (each
tool's own RGB weights of lux). Radiance's ``rtrace -I`` (the pyradiance package's
binaries) runs the same scenes at a few quality settings in the same table. All lamps are
white Lambertian discs (Warn c = 1) and all surfaces grey plastic, so both tools model the
same physics. Relative errors are |E − E_ref| / max(E_ref, 1 % of the median E_ref).

Then the speed goal: the shadows level's lamp–target pairs per second against raw embreex
OCCLUDED rays per second on the same rays, same scene, same thread count, interleaved
repeats (best of each, and the spread of the per-repeat ratios, since the machine is
shared); and soft sampling's time against samples (linear?).

    python benchmarks/fidelity.py [--quick] [--no-radiance] [--plot docs/fidelity-error-vs-time.png]
    python benchmarks/fidelity.py --speed-only [--repeats N]
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import tempfile
import time

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

from twin import geometry as g  # noqa: E402
from twin.direct import LUMA, pack_lamps, target_arrays, unit_contributions  # noqa: E402
from twin.fidelity import predict_at_fidelity  # noqa: E402
from twin.raycast.embree import EmbreeCaster  # noqa: E402
from twin.scene import Lamp, Scene, Target  # noqa: E402
from twin.shadows import lamp_visibility, prepare, ray_offset, scene_size  # noqa: E402

ROOT = os.path.join(os.path.dirname(__file__), "..")


def grey(rho: float) -> g.SurfaceMaterial:
    return g.SurfaceMaterial(reflectance=(rho,) * 3)


def lamp(name, pos, at, i0, r):
    aim = tuple(np.subtract(at, pos))
    return Lamp(name, tuple(pos), aim, i0, concentration=1.0, radius_m=r)


def grid(n, x0, x1, y0, y1, z, normal=(0.0, 0.0, 1.0), tag="t"):
    xs, ys = np.linspace(x0, x1, n), np.linspace(y0, y1, n)
    return [Target(f"{tag}{i}-{j}", (float(x), float(y), z), normal)
            for i, x in enumerate(xs) for j, y in enumerate(ys)]


def scene_open(n):
    mesh = g.combine([g.quad((14.0, 14.0), grey(0.2), name="floor")])
    lamps = (lamp("key", (2.5, -2.0, 3.2), (0, 0, 1.5), 12000.0, 0.1),
             lamp("fill", (-2.8, -2.5, 2.6), (0, 0, 1.5), 4000.0, 0.3),
             lamp("back", (0.5, 3.0, 3.8), (0, 0, 1.7), 8000.0, 0.05))
    tg = grid(n, -2, 2, -2, 2, 0.0) + grid(max(2, n // 3), -1, 1, -1, 1, 1.6, (0, -1, 0), "v")
    return "open set", Scene(lamps, tuple(tg)), mesh, None


def scene_flag(n):
    import trimesh
    stool = trimesh.load(os.path.join(ROOT, "configs", "meshes", "stool.obj"), force="mesh")
    parts = [g.quad((14.0, 14.0), grey(0.3), name="floor"),
             g.transformed(g.box((1.4, 0.7, 0.04), grey(0.4), name="desk"),
                           g.transform_matrix((0.0, -0.6, 0.73))),
             g.transformed(g.from_trimesh(stool, grey(0.3), "stool"),
                           g.transform_matrix((0.9, 0.6, 0.0))),
             g.transformed(g.quad((0.9, 0.9), grey(0.05), name="flag"),
                           g.transform_matrix((1.2, -1.0, 2.0), (0.0, 30.0, 17.0)))]
    lamps = (lamp("key", (2.5, -2.0, 3.2), (0, 0, 0.8), 12000.0, 0.15),
             lamp("fill", (-2.8, -2.5, 2.6), (0, 0, 0.8), 4000.0, 0.3),
             lamp("top", (0.0, 0.5, 3.8), (0, 0, 0), 5000.0, 0.2))
    tg = grid(n, -1.5, 1.5, -1.8, 1.2, 0.0) + grid(max(2, n // 3), -0.6, 0.6, -0.85, -0.35,
                                                   0.75, tag="d")
    return "furniture + flag", Scene(lamps, tuple(tg)), g.combine(parts), None


def scene_room(n):
    parts = [g.transformed(g.box((6.0, 5.0, 3.5), grey(0.7), name="room"),
                           g.transform_matrix((0.0, 0.0, 1.75))),
             g.transformed(g.box((1.0, 1.0, 0.5), grey(0.5), name="plinth"),
                           g.transform_matrix((0.0, 0.8, 0.25)))]
    lamps = (lamp("softbox-l", (-2.0, -1.8, 2.6), (0, 0, 1.2), 3000.0, 0.4),
             lamp("softbox-r", (2.2, -1.5, 2.8), (0, 0, 1.2), 2000.0, 0.4))
    tg = grid(n, -2.5, 2.5, -2.0, 2.0, 0.0) + [
        Target("face", (0.0, 0.0, 1.6), (0.0, -1.0, 0.0)),
        Target("back-wall", (0.0, 2.49, 1.5), (0.0, -1.0, 0.0))]
    return "cyc room", Scene(lamps, tuple(tg)), g.combine(parts), None


#: the spheres' radius [m] and their lamp's on-axis intensity [cd] (a Lambertian disc, Φ = π I0)
SPHERE_R, SPHERE_I0 = 2.0, 1000.0
#: RGB weights of lux: ours (twin.direct.LUMA) and Radiance's (179 lm/W times these)
RADIANCE_RGB = np.array([0.265, 0.670, 0.065])


def scene_sphere(rho, n):
    """An integrating sphere (icosphere, 4 subdivisions) of reflectance ``rho`` per channel, a
    small Lambertian disc lamp at the centre aimed up, receivers below it facing down: each
    sees only wall that the lamp does not light, so it gets exactly ρ_c E_u,c =
    ρ_c² Φ/(S(1 − ρ_c)) per channel (S the icosphere's area, GUIDE §2 and §4)."""
    mesh = g.sphere(SPHERE_R, 4, g.SurfaceMaterial(reflectance=tuple(rho)), "sphere")
    t = mesh.triangles
    area = 0.5 * np.linalg.norm(np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]), axis=1).sum()
    r = np.asarray(rho, float)
    exact = r * r * math.pi * SPHERE_I0 / (area * (1.0 - r))
    lamps = (lamp("disc", (0.0, 0.0, 0.0), (0.0, 0.0, 1.0), SPHERE_I0, 0.05),)
    zs = np.linspace(-1.2, -0.1, n)
    tg = tuple(Target(f"r{i}", (0.3 * math.cos(i), 0.3 * math.sin(i), float(z)), (0, 0, -1.0))
               for i, z in enumerate(zs))
    label = "grey" if len(set(rho)) == 1 else "saturated"
    name = f"sphere {label} ρ={'/'.join(f'{x:g}' for x in rho)}"
    return name, Scene(lamps, tg), mesh, np.tile(exact, (n, 1))


def rel_errors(lux, ref):
    floor = 0.01 * float(np.median(ref))
    e = np.abs(lux - ref) / np.maximum(ref, floor)
    return float(e.mean()), float(e.max())


def timed(fn, *args, **kw):
    t = time.perf_counter()
    out = fn(*args, **kw)
    return time.perf_counter() - t, out


def timed_cpu(fn, *args):
    """(wall seconds, process CPU seconds) of one call."""
    c, t = time.process_time(), time.perf_counter()
    fn(*args)
    return time.perf_counter() - t, time.process_time() - c


# -- Radiance --------------------------------------------------------------------------------
def radiance_scene(scene: Scene, mesh: g.Mesh) -> str:
    lines = []
    for k, lp in enumerate(scene.lamps):
        a = lp.radius_m
        lum = lp.intensity_cd * lp.output / (math.pi * a * a)  # disc luminance [cd/m²]
        w = lum / 179.0  # Radiance radiance [W/sr/m²] of white light
        aim = np.asarray(lp.aim) / np.linalg.norm(lp.aim)
        lines.append(f"void light lamp{k} 0 0 3 {w:.9g} {w:.9g} {w:.9g}")
        lines.append(f"lamp{k} ring disc{k} 0 0 8 {' '.join(f'{x:.9g}' for x in lp.position)} "
                     f"{' '.join(f'{x:.9g}' for x in aim)} 0 {a:.9g}")
    rho = mesh.face_reflectance
    keys = {}
    for f in range(mesh.n_faces):
        r = tuple(np.round(rho[f], 6))
        if r not in keys:
            keys[r] = f"mat{len(keys)}"
            lines.append(f"void plastic {keys[r]} 0 0 5 {r[0]} {r[1]} {r[2]} 0 0")
        v = mesh.triangles[f].ravel()
        lines.append(f"{keys[r]} polygon f{f} 0 0 9 " + " ".join(f"{x:.9g}" for x in v))
    return "\n".join(lines) + "\n"


def radiance_run(scene, mesh, params, tmp):
    import pyradiance as pr
    path = os.path.join(tmp, "scene.rad")
    with open(path, "w") as fh:
        fh.write(radiance_scene(scene, mesh))
    octree = os.path.join(tmp, "scene.oct")
    with open(octree, "wb") as fh:
        fh.write(pr.oconv(path))
    pts, nrm = target_arrays(scene.targets)
    off = pts + 1e-4 * nrm
    rays = "".join(f"{p[0]:.9g} {p[1]:.9g} {p[2]:.9g} {n[0]:.9g} {n[1]:.9g} {n[2]:.9g}\n"
                   for p, n in zip(off, nrm, strict=True)).encode()
    t = time.perf_counter()
    out = pr.rtrace(rays, octree, header=False, irradiance=True, params=params)
    sec = time.perf_counter() - t
    vals = np.array([[float(x) for x in line.split()] for line in out.decode().splitlines()
                     if line.strip() and line[0] in "-0123456789."])
    lux = 179.0 * (vals @ np.array([0.265, 0.670, 0.065]))
    return sec, lux


_DIRECT = ["-ds", "0.05", "-dj", "0.9", "-dc", "1", "-dt", "0"]
#: (label, rtrace parameters, the scenes it runs on: "all", "room" (the cyc room) or "sphere")
#: — Radiance's cost grows fast with -ab and -ad
RADIANCE = [
    ("-ab 0", ["-ab", "0", *_DIRECT], "all"),
    ("-ab 1 -ad 512 -aa 0", ["-ab", "1", "-ad", "512", "-aa", "0", "-lw", "1e-4", *_DIRECT],
     "all"),
    ("-ab 2 -ad 256 -aa 0.1", ["-ab", "2", "-ad", "256", "-as", "64", "-aa", "0.1", "-ar", "64",
                               "-lw", "1e-4", *_DIRECT], "all"),
    ("-ab 4 -ad 256 -aa 0.1", ["-ab", "4", "-ad", "256", "-as", "64", "-aa", "0.1", "-ar", "64",
                               "-lw", "1e-4", *_DIRECT], "room"),
    ("-ab 8 -ad 1024 -aa 0", ["-ab", "8", "-ad", "1024", "-aa", "0", "-lw", "1e-5", *_DIRECT],
     "sphere"),
    ("-ab 16 -ad 4096 -aa 0", ["-ab", "16", "-ad", "4096", "-aa", "0", "-lw", "1e-5",
                               *_DIRECT], "sphere"),
]


def radiance_runs(name: str, quick: bool):
    """The Radiance settings run on scene ``name``."""
    kind = "sphere" if name.startswith("sphere") else "room" if name == "cyc room" else "set"
    out = []
    for label, params, scope in (RADIANCE[:2] if quick else RADIANCE):
        if scope == "all" or scope == kind:
            out.append((label, params))
    return out


# -- the trade table ---------------------------------------------------------------------------
def our_runs(quick: bool):
    """(label, samples column, predict_at_fidelity options) of each row of ours."""
    soft_n = (16, 64, 256) if quick else (16, 64, 256, 1024)
    bounce_n = (64, 256) if quick else (64, 256, 1024)
    runs = [("direct", "-", dict(level="direct")), ("shadows", "1", dict(level="shadows"))]
    runs += [("soft", str(n), dict(level="soft", samples=n)) for n in soft_n]
    runs += [("bounce", f"64/{m}", dict(level="bounce", samples=64, bounce_samples=m))
             for m in bounce_n]
    runs += [("bounce --bounces 3", "64/256", dict(level="bounce", samples=64, bounces=3,
                                                    bounce_samples=256))]
    runs += [(f"auto tol={tol:g}", "auto", dict(level="bounce", tolerance=tol))
             for tol in (0.1, 0.03, 0.01)]
    return runs


def row(name, label, samp, sec, lux, ref, exact, err=None):
    """One table row: errors against the converged reference and the exact answer."""
    mean, mx = rel_errors(lux, ref)
    ex = (float("nan"),) * 3
    if exact is not None:
        ex = rel_errors(lux, exact) + (
            float("nan") if err is None else float(np.mean(np.abs(lux - exact) <= 2 * err)),)
    se = float("nan") if err is None else float(np.median(err / np.maximum(ref, 1e-9)))
    return (name, label, samp, sec, mean, mx, se) + ex


def trade(scenes, quick, use_radiance):
    rows, points = [], []
    n_ref = 1024 if quick else 4096
    for name, sc, mesh, exact_rgb in scenes:
        exact = None if exact_rgb is None else exact_rgb @ LUMA
        t_ref, ref = timed(predict_at_fidelity, sc, mesh, "bounce", samples=n_ref,
                           bounce_samples=n_ref, seed=12345)
        rows.append(row(name, "reference", f"{n_ref}/{n_ref}", t_ref, ref.lux, ref.lux, exact,
                        ref.lux_err))
        for label, samp, kw in our_runs(quick):
            sec, p = timed(predict_at_fidelity, sc, mesh, seed=7, **kw)
            shown = label if "auto" not in label else f"{label} → {p.fidelity}"
            rows.append(row(name, shown, samp, sec, p.lux, ref.lux, exact, p.lux_err))
            points.append((name, label.split()[0], sec,
                           rel_errors(p.lux, ref.lux if exact is None else exact)[0]))
        if use_radiance:  # against the same light in Radiance's own RGB weights of lux
            rad_exact = None if exact_rgb is None else exact_rgb @ RADIANCE_RGB
            rad_ref = ref.rgb @ RADIANCE_RGB
            with tempfile.TemporaryDirectory() as tmp:
                for label, params in radiance_runs(name, quick):
                    sec, lux = radiance_run(sc, mesh, params, tmp)
                    rows.append(row(name, f"Radiance {label}", "-", sec, lux, rad_ref,
                                    rad_exact))
                    points.append((name, "radiance", sec,
                                   rel_errors(lux, rad_ref if exact is None else rad_exact)[0]))
    return rows, points


def _pct(x: float, digits: int = 2) -> str:
    return "-" if not np.isfinite(x) else f"{100 * x:.{digits}f}%"


def print_trade(rows):
    print("| scene | level | samples (disc/paths) | seconds | mean rel. err vs reference | "
          "max | median lux_err/lux | mean rel. err vs exact | max | exact within 2 lux_err |")
    print("|---|---|---|---:|---:|---:|---:|---:|---:|---:|")
    for name, label, samp, sec, mean, mx, se, emean, emx, cover in rows:
        print(f"| {name} | {label} | {samp} | {sec:.3f} | {_pct(mean)} | {_pct(mx, 1)} "
              f"| {_pct(se)} | {_pct(emean)} | {_pct(emx, 1)} | {_pct(cover, 0)} |")


def plot(points, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(7, 4.5))
    markers = {"direct": "o", "shadows": "s", "soft": "^", "bounce": "D", "auto": "*",
               "radiance": "x"}
    colors = {}
    for name, kind, sec, err in points:
        c = colors.setdefault(name, f"C{len(colors)}")
        ax.loglog(max(sec, 1e-4), max(err, 1e-5), markers.get(kind, "."), color=c,
                  markersize=9 if kind == "auto" else 6)
    for name, c in colors.items():
        ax.plot([], [], "-", color=c, label=name)
    for kind, m in markers.items():
        ax.plot([], [], m, color="k", linestyle="none", label=kind)
    ax.set_xlabel("seconds")
    ax.set_ylabel("mean relative error (vs exact where known, else vs reference)")
    ax.set_title("Fidelity trade: error falls with time")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8, ncol=2)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    print(f"\nwrote {path}")


# -- speed goal ------------------------------------------------------------------------------
def speed(quick, repeats=None):
    rng = np.random.default_rng(0)
    n_t = 20000 if quick else 50000
    xy = rng.uniform(-3, 3, (n_t, 2))
    pts = np.column_stack([xy, np.zeros(n_t)])
    nrm = np.tile([0.0, 0.0, 1.0], (n_t, 1))
    lamps = [lamp("a", (2.5, -2, 3.2), (0, 0, 0), 12000.0, 0.0),
             lamp("b", (-2.8, -2.5, 2.6), (0, 0, 0), 4000.0, 0.0),
             lamp("c", (0.5, 3, 3.8), (0, 0, 0), 8000.0, 0.0),
             lamp("d", (0, 2, 4), (0, 0, 0), 3000.0, 0.0)]
    pack = pack_lamps(lamps)
    e = unit_contributions(pts, nrm, pack)
    ti, li = np.nonzero(e > 0)
    order = np.argsort(li, kind="stable")  # the raw floor gets the rays lamp by lamp too
    ti, li = ti[order], li[order]
    print(f"\nspeed goal: {len(ti)} lit lamp–target pairs ({n_t} targets × {len(lamps)} lamps); "
          "shadow stage (twin.shadows.lamp_visibility) vs raw embreex OCCLUDED on the same rays")
    reps = repeats or (5 if quick else 15)
    print(f"best of {reps} interleaved repeats; per-repeat ratios (ours / the raw run next to "
          "it): median [min–max]; CPU ratio: best process CPU seconds, ours / raw (a check on "
          "the wall-clock ratio when other processes share the cores; the goal is wall clock)")
    print("| scene triangles | threads | raw embreex Mrays/s | shadows level Mpairs/s | "
          "time ratio (goal ≤ 1.25) | per-repeat ratio | CPU ratio |")
    print("|---:|---:|---:|---:|---:|---:|---:|")
    for sub in (0, 5):
        parts = [g.quad((12, 12), name="floor"),
                 g.transformed(g.box((1.4, 0.7, 0.04)), g.transform_matrix((0, -0.6, 0.73))),
                 g.transformed(g.quad((0.6, 0.6)), g.transform_matrix((-1.3, -1.2, 1.6),
                                                                      (0, 45, 0)))]
        if sub:
            parts.append(g.transformed(g.sphere(0.4, sub), g.transform_matrix((1, 0.5, 0.4))))
        mesh = g.combine(parts)
        eps = ray_offset(scene_size(mesh.vertices, pts, pack.pos))
        for threads in (1, 2):
            occ = prepare(mesh, "embree")
            occ.opaque = EmbreeCaster(occ.opaque.mesh, threads=threads)
            # the raw floor: the same rays, pre-built as float32, straight into embreex
            p_off = pts + eps * nrm
            l_off = pack.pos + eps * pack.frame[:, 2, :]
            o32 = (p_off[ti] - occ.opaque.center).astype(np.float32)
            d32 = ((l_off[li] - occ.opaque.center).astype(np.float32) - o32)
            one = np.ones(len(ti), np.float32)
            raw = occ.opaque.raw_occluded if threads > 1 else (
                lambda o, d, t, s=occ.opaque._scene: s.run(o, d, dists=t, query="OCCLUDED"))
            args_ours = (occ, pts, nrm, pack.pos, pack.frame[:, 2, :], ti, li, eps)
            runs = {"raw": (raw, (o32, d32, one)), "ours": (lamp_visibility, args_ours)}
            times = {"raw": [], "ours": []}  # (wall, cpu) per repeat
            for k in range(reps):  # interleaved, alternating who goes first: the machine is shared
                for key in (("ours", "raw") if k % 2 else ("raw", "ours")):
                    fn, fargs = runs[key]
                    times[key].append(timed_cpu(fn, *fargs))
            t_raw, c_raw = np.array(times["raw"]).T
            t_ours, c_ours = np.array(times["ours"]).T
            a, b = min(t_raw), min(t_ours)
            r = np.array(t_ours) / np.array(t_raw)
            n = len(ti)
            print(f"| {mesh.n_faces} | {threads} | {n / a / 1e6:.2f} | {n / b / 1e6:.2f} | "
                  f"{b / a:.2f} | {np.median(r):.2f} [{r.min():.2f}–{r.max():.2f}] | "
                  f"{min(c_ours) / min(c_raw):.2f} |")
    # soft: time against samples on one scene (pairs fixed)
    name, sc, mesh, _ = scene_flag(30)
    print(f"\nsoft sampling on '{name}' ({len(sc.targets)} targets × {len(sc.lamps)} lamps): "
          "seconds against samples")
    print("| samples | seconds | seconds per sample relative to 64 |")
    print("|---:|---:|---:|")
    base = None
    for n in (16, 32, 64, 128, 256):
        sec = min(timed(predict_at_fidelity, sc, mesh, "soft", samples=n)[0]
                  for _ in range(3))
        if n == 64:
            base = sec / 64
        rel = "-" if base is None else f"{sec / n / base:.2f}"
        print(f"| {n} | {sec:.3f} | {rel} |")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--speed-only", action="store_true", help="only the speed-goal tables")
    ap.add_argument("--quick", action="store_true", help="fewer targets and samples")
    ap.add_argument("--repeats", type=int, default=None,
                    help="interleaved repeats of each speed row (default 15, --quick 5)")
    ap.add_argument("--no-radiance", action="store_true")
    ap.add_argument("--plot", default=os.path.join(ROOT, "docs", "fidelity-error-vs-time.png"))
    args = ap.parse_args()
    if args.speed_only:
        speed(args.quick, args.repeats)
        return
    use_rad = not args.no_radiance
    if use_rad:
        try:
            import pyradiance  # noqa: F401
        except ImportError:
            print("pyradiance is not installed (pip install pyradiance): Radiance rows skipped")
            use_rad = False
    n = 5 if args.quick else 8
    scenes = [scene_open(n), scene_flag(n), scene_room(n - 3), scene_sphere((0.7,) * 3, n),
              scene_sphere((0.5,) * 3, n), scene_sphere((0.9, 0.1, 0.1), n)]
    for name, sc, mesh, _ in scenes:
        print(f"scene '{name}': {len(sc.targets)} targets, {len(sc.lamps)} lamps, "
              f"{mesh.n_faces} triangles")
    print()
    rows, points = trade(scenes, args.quick, use_rad)
    print_trade(rows)
    plot(points, args.plot)
    speed(args.quick, args.repeats)


if __name__ == "__main__":
    main()
