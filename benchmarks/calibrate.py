"""Calibration: error at unmeasured places against the number of readings and the meter
class, and the time to fit a 24-lamp rig.

Part 1 — configs/studio.toml against its truth configs/studio-truth.toml (gains 0.6-1.3,
a dimmer exponent 20 % off, +40 lx ambient, the key 4° off): the sequence thinned (levels per
lamp, places per lamp) and read with meters of class L/A/B/C (seeded noise, several draws);
the twin calibrated from it predicts six places nobody measured at five random settings.
The baseline row is the uncalibrated twin, in the same run.

Part 2 — a 24-lamp grid rig, its full sequence read at class B: the time of the fit
(twin.calibration.fit: 97 parameters) against the linear non-negative gains-only solve
(scipy lsq_linear) on the same readings, interleaved, best of N.

Part 3 — the same rig under a set (a floor, eight flags over the acting area, a sphere),
read in its truth at the fidelity "shadows" and at "soft" (disc lamps of 10 cm, 64 samples
per pair): the fit with the set's visibility in its design against the direct-only fit of
the same readings, interleaved, best of N; with the visibility's own share of the time and
the gains' worst error in σ of each fit.

    python benchmarks/calibrate.py [--draws 3] [--repeat 5]
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import replace
from functools import partial
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from rig.config import load_config, parse_config  # noqa: E402
from tests.calibration.truth import readings_from_steps, truth_scene  # noqa: E402
from twin.calibration import Design, calibrated_scene, fit  # noqa: E402
from twin.prediction import predict  # noqa: E402
from twin.scene import LampSetting, Target  # noqa: E402
from twin.sequence import Step, design_sequence  # noqa: E402

UNMEASURED = [((0.3, -0.2, 1.3), (0.3, -1.0, 0.0)), ((-0.3, 0.2, 1.1), (0.0, 0.0, 1.0)),
              ((0.2, 0.3, 1.8), (0.0, 0.4, 1.0)), ((-0.2, -0.4, 0.9), (0.0, 0.0, 1.0)),
              ((0.0, 0.0, 1.45), (-0.5, -1.0, 0.0)), ((0.4, 0.1, 1.6), (0.2, -1.0, 0.3))]
CLASSES = {"L": 0.015, "A": 0.025, "B": 0.05, "C": 0.10}


def _at(scene, settings):
    tg = tuple(Target(f"u{i}", p, n) for i, (p, n) in enumerate(UNMEASURED))
    return predict(replace(scene.with_settings(settings), targets=tg)).lux


def _error(twin, truth, rng) -> float:
    errs = []
    for _ in range(5):
        st = {lp.name: LampSetting(level=float(rng.uniform(0.35, 1.0))) for lp in twin.lamps}
        errs += list(np.abs(_at(twin, st) / _at(truth, st) - 1))
    return float(np.max(errs))


def _thin(steps, levels: int, places: int) -> list[Step]:
    keep = {1: ("level 1",), 2: ("level 1", "level 0.5"), 3: ("level 1", "level 0.5",
                                                                 "level 0.25")}[levels]
    out = []
    for s in steps:
        if "alone" in s.title:
            if not s.title.endswith(keep):
                continue
            beam = [p for p in s.places if not p.target][:places]
            s = Step(s.title, s.settings, tuple(beam + [p for p in s.places if p.target]))
        out.append(s)
    return out


def part1(draws: int) -> None:
    cfg = load_config(ROOT / "configs" / "studio.toml")
    truth = load_config(ROOT / "configs" / "studio-truth.toml").scene
    steps = design_sequence(cfg.scene)
    rng = np.random.default_rng(1)
    base = _error(cfg.scene, truth, rng)
    print(f"uncalibrated twin: max error at unmeasured places {100 * base:.1f} %\n")
    print("| levels per lamp | places per lamp | readings | L (3 %) | A (5 %) | B (10 %) "
          "| C (20 %) |")
    print("|---|---|---|---|---|---|---|")
    for levels, places in ((1, 1), (1, 5), (2, 5), (3, 1), (3, 5)):
        sub = _thin(steps, levels, places)
        n = sum(len(s.places) for s in sub)
        cells = []
        for u in CLASSES.values():
            worst = []
            for d in range(draws):
                r = readings_from_steps(truth, sub, u, np.random.default_rng(100 + d))
                res = fit(cfg.scene, r)
                worst.append(_error(calibrated_scene(cfg.scene, res.parameters), truth,
                                    np.random.default_rng(7)))
            cells.append(f"{100 * float(np.median(worst)):.1f} %")
        print(f"| {levels} | {places} | {n} | " + " | ".join(cells) + " |")
    print("\n(median over draws of the largest relative error at 6 unmeasured places x 5 "
          "random settings)")


def grid_rig(n: int = 24):
    lamps, targets = [], []
    for i in range(n):
        x, y = (i % 6) * 1.5 - 3.75, (i // 6) * 1.5 - 2.25
        lamps.append({"name": f"l{i}", "position": [x, y, 4.0], "aim_at": [x, y, 0.0],
                      "intensity_cd": 5000.0 + 200 * i, "beam_deg": 40.0,
                      "dimmer_curve": "square"})
        targets.append({"name": f"t{i}", "position": [x + 0.2, y - 0.1, 0.8]})
    return parse_config({"scene": {"ambient_lux": 10.0}, "lamps": lamps, "targets": targets},
                        "grid")


def part2(repeat: int) -> None:
    from scipy.optimize import lsq_linear

    cfg = grid_rig()
    rng = np.random.default_rng(3)
    gains = {lp.name: float(g) for lp, g in zip(cfg.scene.lamps, rng.uniform(0.6, 1.3, 24),
                                                strict=True)}
    truth = truth_scene(cfg.scene, gains=gains)
    r = readings_from_steps(truth, design_sequence(cfg.scene), 0.05, rng)
    t_fit, t_lin = [], []
    for _ in range(repeat):
        t0 = time.perf_counter()
        res = fit(cfg.scene, r)
        t_fit.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        d = Design(cfg.scene, r)
        A = np.column_stack([d.O * d.U0, np.ones(d.n)]) / d.sigma[:, None]
        lsq_linear(A, d.lux / d.sigma, bounds=(0, np.inf), method="bvls")
        t_lin.append(time.perf_counter() - t0)
    err = max(abs(p.value - gains[p.lamp]) / p.std for p in res.parameters
              if p.name == "gain" and p.fitted)
    nfit = sum(p.fitted for p in res.parameters)
    print(f"\n24 lamps, {len(r.measurements)} readings, {nfit} parameters fitted: "
          f"fit {1000 * min(t_fit):.0f} ms (best of {repeat}); linear gains-only "
          f"{1000 * min(t_lin):.0f} ms; ratio {min(t_fit) / min(t_lin):.1f}x; "
          f"largest |gain - truth| = {err:.2f} sigma")


SET = [{"name": "floor", "primitive": "quad", "size": [14.0, 10.0], "reflectance": 0.2},
       {"name": "ball", "primitive": "sphere", "radius": 0.4, "translate": [0.4, 0.3, 1.2]}] \
    + [{"name": f"flag{k}", "primitive": "quad", "size": [0.5, 0.5],
        "translate": [-3.0 + 1.8 * (k % 4), -1.6 + 3.0 * (k // 4), 2.2]} for k in range(8)]


def set_rig(level: str):
    base = grid_rig()
    raw = dict(base.raw)
    raw["scene"] = {"ambient_lux": 10.0, "fidelity": level, "samples": 64, "meshes": SET}
    raw["lamps"] = [{**lp, "radius_m": 0.1} for lp in raw["lamps"]]
    return parse_config(raw, f"grid under a set ({level})")


def set_readings(cfg, truth, rng):
    """The full sequence read in ``truth`` (a scene) among the config's set, class B."""
    from twin.calibration import Measurement, Readings
    from twin.fidelity import predict_at_fidelity

    states, ms = [], []
    geo = cfg.geometry
    for k, st in enumerate(design_sequence(cfg.scene)):
        states.append(st.settings)
        tg = tuple(Target(p.name, p.position, p.normal) for p in st.places)
        sc = replace(truth.with_settings(st.settings), targets=tg)
        lux = predict_at_fidelity(sc, geo, geo.fidelity, samples=256, seed=99 + k).lux
        lux = np.maximum(lux * (1 + 0.05 * rng.standard_normal(len(lux))), 0.0)
        ms += [Measurement(k, t.name, t.position, t.normal, float(v), 0.05)
               for t, v in zip(tg, lux, strict=True)]
    return Readings(tuple(states), tuple(ms))


def worst_gain(res, gains: dict[str, float]) -> str:
    """The largest |fitted − true| gain in the fit's own σ."""
    z = [abs(p.value - gains[p.lamp]) / p.std for p in res.parameters
         if p.name == "gain" and p.fitted and p.std > 0]
    return f"{max(z):.1f} σ" if z else "-"


def part3(repeat: int) -> None:
    from twin.calmodel import reading_visibility

    print("\n| level | readings | lit pairs in shade | fit with the set | of it: visibility "
          "| direct-only fit, no set | ratio | worst gain error | direct-only fit of the "
          "shaded readings |")
    print("|---|---|---|---|---|---|---|---|---|")
    for level in ("shadows", "soft"):
        cfg = set_rig(level)
        rng = np.random.default_rng(5)
        gains = {lp.name: float(g) for lp, g in
                 zip(cfg.scene.lamps, rng.uniform(0.6, 1.3, 24), strict=True)}
        truth = truth_scene(cfg.scene, gains=gains)
        r = set_readings(cfg, truth, rng)
        bare = readings_from_steps(truth, design_sequence(cfg.scene), 0.05, rng)
        pts = np.array([m.position for m in r.measurements])
        nrm = np.array([m.normal for m in r.measurements], float)
        nrm /= np.linalg.norm(nrm, axis=1)[:, None]
        t_set, t_dir, t_vis = [], [], []
        for _ in range(repeat):
            t0 = time.perf_counter()
            new = fit(cfg.scene, r, geometry=cfg.geometry)
            t_set.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            fit(cfg.scene, bare)
            t_dir.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            vis, _, _ = reading_visibility(cfg.scene, pts, nrm, cfg.geometry)
            t_vis.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        old = fit(cfg.scene, r)
        t_old = time.perf_counter() - t0
        d = Design(cfg.scene, r)
        lit = d.U0 > 0
        shade = int(np.sum(lit & (vis < 0.999)))
        worst = partial(worst_gain, gains=gains)

        print(f"| {level} | {len(r.measurements)} | {shade} of {int(lit.sum())} | "
              f"{1000 * min(t_set):.0f} ms | {1000 * min(t_vis):.0f} ms | "
              f"{1000 * min(t_dir):.0f} ms | {min(t_set) / min(t_dir):.2f}x | {worst(new)} | "
              f"{1000 * t_old:.0f} ms: " + (f"{len(old.outliers)} outliers, worst gain "
                                            f"{worst(old)}" if old.success else
                                            f"failed ({old.message})") + " |")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--draws", type=int, default=3)
    ap.add_argument("--repeat", type=int, default=5)
    a = ap.parse_args()
    part1(a.draws)
    part2(a.repeat)
    part3(a.repeat)


if __name__ == "__main__":
    main()
