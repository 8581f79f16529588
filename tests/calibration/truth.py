"""Simulated meter readings of a known truth, for the calibration tests.

The truth is built here by hand (scaled intensities, a dimmer exponent, an aim turned by a
rotation written out below), not with twin.calibration's own helpers, so the tests compare
the fit with parameters it did not construct.
"""

from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path

import numpy as np

from rig.settings import parse_settings
from twin.calibration import Measurement, Readings
from twin.prediction import predict
from twin.scene import Scene, Target

ROOT = Path(__file__).resolve().parents[2]
STUDIO = ROOT / "configs" / "studio.toml"


def rotate(v, axis, deg):
    """Rodrigues: ``v`` turned about unit ``axis`` by ``deg`` [°]."""
    v, k = np.asarray(v, float), np.asarray(axis, float) / np.linalg.norm(axis)
    t = math.radians(deg)
    return v * math.cos(t) + np.cross(k, v) * math.sin(t) + k * (k @ v) * (1 - math.cos(t))


def truth_scene(scene: Scene, gains=None, exponents=None, tilt=None, ambient=None) -> Scene:
    """``scene`` with intensities × gains, dimmer exponents, and aims tilted: ``tilt`` maps
    a lamp to (axis, deg) about a world axis."""
    lamps = []
    for lp in scene.lamps:
        ch = {}
        if gains and lp.name in gains:
            ch["intensity_cd"] = lp.intensity_cd * gains[lp.name]
        if exponents and lp.name in exponents:
            ch["dimmer"] = replace(lp.dimmer, exponent=exponents[lp.name])
        if tilt and lp.name in tilt:
            axis, deg = tilt[lp.name]
            ch["aim"] = tuple(rotate(lp.aim, axis, deg))
        lamps.append(replace(lp, **ch))
    return replace(scene, lamps=tuple(lamps),
                   ambient_lux=scene.ambient_lux if ambient is None else ambient)


def true_lux(truth: Scene, settings, places) -> np.ndarray:
    """The truth's illuminance [lx] at ``places`` (name, position, normal) in ``settings``."""
    st = truth.with_settings(settings)
    tg = tuple(Target(n, tuple(p), tuple(nm)) for n, p, nm in places)
    return predict(replace(st, targets=tg)).lux


def readings_from_steps(truth: Scene, steps, u: float, rng) -> Readings:
    """Readings of ``truth`` at the places of a sequence, with relative Gaussian noise u."""
    states, ms = [], []
    for k, st in enumerate(steps):
        states.append(st.settings)
        places = [(p.name, p.position, p.normal) for p in st.places]
        lux = true_lux(truth, st.settings, places)
        noisy = lux * (1 + u * rng.standard_normal(len(lux)))
        ms += [Measurement(k, p.name, p.position, p.normal, float(max(v, 0.0)), u)
               for p, v in zip(st.places, noisy, strict=True)]
    return Readings(tuple(states), tuple(ms))


def fill_template(template: dict, scene: Scene, truth: Scene, u: float, rng) -> dict:
    """A sequence's readings template (rig calibrate --sequence --out) filled in with what
    a meter of relative uncertainty u shows in the truth."""
    obj = json.loads(json.dumps(template))
    targets = {t.name: t for t in scene.targets}
    for r in obj["readings"]:
        settings = parse_settings(r["settings"], "template", scene)
        names = list(r["lux"])
        pts = r.get("points", [])
        places = [(n, targets[n].position, targets[n].normal) for n in names] + \
            [(p["name"], p["position"], p["normal"]) for p in pts]
        lux = true_lux(truth, settings, places) * (1 + u * rng.standard_normal(len(places)))
        lux = np.maximum(lux, 0.0)
        for n, v in zip(names, lux, strict=False):
            r["lux"][n] = float(v)
        for p, v in zip(pts, lux[len(names):], strict=True):
            p["lux"] = float(v)
    return obj
