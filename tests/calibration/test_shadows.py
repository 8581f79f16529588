"""The fit under a set that casts shadows: a flag that hides part of the floor from one lamp,
a blue gel in the other's light, a cover that hides one place from both.

The truth is computed here by hand: each lamp's direct light (the Warn model, which the
other tests check against published formulas) times its visibility from the segment test
below — a segment from a floor place to a lamp crosses a horizontal square where it meets
the square's plane inside it — not with twin.shadows, so the fit is compared with shadows
it did not cast itself.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from rig.config import parse_config
from tests.calibration.truth import truth_scene
from twin.calibration import Measurement, Readings, fit
from twin.direct import LUMA
from twin.prediction import predict
from twin.scene import LampSetting, Target

BLUE = (0.1, 0.3, 0.85)  # the gel's k_t per RGB channel
#: horizontal squares: (centre [m], half side [m], k_t per channel)
SQUARES = {"flag": ((1.0, -1.0, 1.5), 0.3, (0.0, 0.0, 0.0)),      # hides |x|,|y| < 0.6 from a
           "gel": ((-1.0, -0.5, 1.75), 0.3, BLUE),                # tints the same from b
           "cover": ((1.45, 1.3, 0.2), 0.3, (0.0, 0.0, 0.0))}     # hides (1.5, 1.5) from both


def set_config(fidelity: str = "shadows", colour=(0.3, 0.5, 1.0)) -> dict:
    meshes = [{"name": n, "primitive": "quad", "size": [2 * h, 2 * h], "translate": list(c),
               "reflectance": 0.05, **({"transmittance": list(kt)} if any(kt) else {})}
              for n, (c, h, kt) in SQUARES.items()]
    return {
        "scene": {"ambient_lux": 15.0, "fidelity": fidelity, "samples": 64, "meshes": meshes},
        "lamps": [
            {"name": "a", "position": [2.0, -2.0, 3.0], "aim_at": [0.0, 0.0, 0.0],
             "intensity_cd": 9000.0, "beam_deg": 40.0, "dimmer_curve": "square"},
            {"name": "b", "position": [-2.0, -1.0, 3.5], "aim_at": [0.0, 0.0, 0.0],
             "intensity_cd": 5000.0, "concentration": 6.0, "color": list(colour)},
        ],
        "targets": [{"name": "t1", "position": [0.0, 0.0, 0.0]}],
    }


GRID = [(x, y) for x in (-1.2, -0.8, -0.4, 0.0, 0.4, 0.8, 1.2)
        for y in (-1.2, -0.8, -0.4, 0.0, 0.4, 0.8, 1.2)] + [(1.5, 1.5)]
STATES = [{"a": 0.0, "b": 0.0}, {"a": 1.0, "b": 0.0}, {"a": 0.5, "b": 0.0},
          {"a": 0.25, "b": 0.0}, {"a": 0.0, "b": 1.0}, {"a": 0.0, "b": 0.5},
          {"a": 0.0, "b": 0.25}, {"a": 0.8, "b": 0.6}]


def hand_visibility(cfg, places) -> np.ndarray:
    """(P, L) luminous visibility [1] of each lamp from each floor place, by the segment
    test; asserts that no segment passes within 1 cm of a square's edge."""
    out = np.ones((len(places), len(cfg.scene.lamps)))
    for li, lp in enumerate(cfg.scene.lamps):
        q = np.asarray(lp.position, float)
        col = np.asarray(lp.color, float)
        rgb = col / (col @ LUMA)
        for k, (x, y) in enumerate(places):
            p = np.array([x, y, 0.0])
            kt = np.ones(3)
            for c, h, t in SQUARES.values():
                s = (c[2] - p[2]) / (q[2] - p[2])
                hit = p + s * (q - p)
                off = np.abs(hit[:2] - np.asarray(c[:2])) - h  # < 0 inside, per axis
                assert abs(max(off)) > 0.01, ("a place within 1 cm of a shadow edge", x, y)
                if max(off) < 0:
                    kt = kt * np.asarray(t, float)
            out[k, li] = float((rgb * kt) @ LUMA)
    return out


def readings(cfg, gains, u, rng, ambient=40.0) -> tuple[Readings, np.ndarray]:
    """Meter readings of the truth (gains on the config's lamps, ``ambient`` [lx]) at GRID
    in STATES, relative noise u; and the hand visibility (P, L)."""
    truth = truth_scene(cfg.scene, gains=gains, ambient=ambient)
    vis = hand_visibility(cfg, GRID)
    tg = tuple(Target(f"p{k}", (x, y, 0.0), (0.0, 0.0, 1.0)) for k, (x, y) in enumerate(GRID))
    states, ms = [], []
    for k, st in enumerate(STATES):
        settings = {n: LampSetting(level=v) for n, v in st.items()}
        states.append(settings)
        pr = predict(replace(truth.with_settings(settings), targets=tg))
        lux = ambient + np.sum(pr.per_lamp * vis, axis=1)
        noisy = np.maximum(lux * (1 + u * rng.standard_normal(len(lux))), 0.0)
        ms += [Measurement(k, t.name, t.position, t.normal, float(v), u)
               for t, v in zip(tg, noisy, strict=True)]
    return Readings(tuple(states), tuple(ms)), vis


def _p(res):
    return {(p.lamp, p.name): p for p in res.parameters}


def test_the_hand_shadows_are_where_the_set_says():
    cfg = parse_config(set_config(), "set.toml")
    vis = hand_visibility(cfg, GRID)
    inner = [k for k, (x, y) in enumerate(GRID) if abs(x) < 0.6 and abs(y) < 0.6]
    assert len(inner) == 9 and np.all(vis[inner, 0] == 0.0)       # the flag, for a
    col = np.array([0.3, 0.5, 1.0])
    # blue light through a blue gel: (0.3·0.1·0.2126 + 0.5·0.3·0.7152 + 1·0.85·0.0722)
    # / (0.3·0.2126 + 0.5·0.7152 + 1·0.0722) = 0.17503 / 0.49358
    assert float((col / (col @ LUMA) * BLUE) @ LUMA) == pytest.approx(0.35461, abs=1e-5)
    assert np.allclose(vis[inner, 1], 0.17503 / 0.49358, atol=1e-4)
    assert np.all(vis[-1] == 0.0)                                  # the cover, for both
    assert set(np.flatnonzero(np.any(vis < 1, axis=1))) == {*inner, len(GRID) - 1}


def test_gains_under_shadows_come_back_and_the_direct_fit_was_biased():
    cfg = parse_config(set_config(), "set.toml")
    gains = {"a": 0.7, "b": 1.25}
    r, vis = readings(cfg, gains, 0.05, np.random.default_rng(3))
    shaded = {f"p{k}" for k in range(len(GRID)) if np.any(vis[k] < 1)}
    res = fit(cfg.scene, r, geometry=cfg.geometry)
    assert res.success, res.message
    p = _p(res)
    for lamp, g in gains.items():
        got = p[(lamp, "gain")]
        assert got.fitted and abs(got.value - g) <= 2 * got.std, (lamp, got.value, got.std)
    amb = p[(None, "ambient_lux")]
    assert abs(amb.value - 40.0) <= 2 * amb.std
    assert not [x for x in res.residuals if x.outlier and x.place in shaded]
    assert not res.outliers, res.outliers
    # the place under the cover sees the ambient alone, and nothing is NaN
    dark = [x for x in res.residuals if x.place == f"p{len(GRID) - 1}"]
    assert all(np.isfinite(x.predicted) and x.predicted == pytest.approx(amb.value)
               for x in dark)
    # the same readings, fitted as if there were no set: shadowed readings are thrown out
    # as outliers, or the gains bend to them
    old = fit(cfg.scene, r)
    po = _p(old)
    bad = [x for x in old.residuals if x.outlier and x.place in shaded]
    biased = [lamp for lamp, g in gains.items()
              if abs(po[(lamp, "gain")].value - g) > 3 * po[(lamp, "gain")].std]
    assert len(bad) >= 9 or biased, (len(bad), biased)
    assert len(bad) + 20 * len(biased) > len(res.outliers)


@pytest.mark.parametrize("fidelity", ["shadows", "soft"])
def test_a_reading_in_every_lamps_shadow_is_the_ambient(fidelity):
    cfg = parse_config(set_config(fidelity), "set.toml")
    r, _ = readings(cfg, {"a": 1.0, "b": 1.0}, 0.05, np.random.default_rng(4))
    only = Readings(r.states, tuple(m for m in r.measurements if m.place == f"p{len(GRID) - 1}"))
    res = fit(cfg.scene, only, geometry=cfg.geometry)
    p = _p(res)
    assert res.success and p[(None, "ambient_lux")].fitted
    assert not p[("a", "gain")].fitted and "never on at a measured place" in \
        p[("a", "gain")].reason
    assert all(np.isfinite(x.predicted) and np.isfinite(x.normalised) for x in res.residuals)
    assert abs(p[(None, "ambient_lux")].value - 40.0) <= 2 * p[(None, "ambient_lux")].std


@pytest.mark.parametrize("gains, u, draws", [
    ({"a": 0.6, "b": 1.3}, 0.05, 40),     # class B
    ({"a": 2.0, "b": 0.25}, 0.10, 36),    # class C, extreme gains; b blue through the gel
])
def test_the_reported_std_covers_under_shadows(gains, u, draws):
    """Over seeded noise draws the truth lies within 2σ about 95 % of the time, every fitted
    parameter pooled, on the set with shadows and a gel."""
    cfg = parse_config(set_config(), "set.toml")
    true = {**{(k, "gain"): v for k, v in gains.items()}, (None, "ambient_lux"): 40.0}
    inside = total = 0
    for seed in range(draws):
        r, _ = readings(cfg, gains, u, np.random.default_rng(500 + seed))
        res = fit(cfg.scene, r, geometry=cfg.geometry)
        assert res.success, res.message
        for p in res.parameters:
            if p.fitted:
                want = true.get((p.lamp, p.name), 1.0 if p.name == "dimmer_exponent" else 0.0)
                inside += abs(p.value - want) <= 2 * p.std
                total += 1
    assert total >= draws * 5
    assert 0.91 <= inside / total <= 0.99, (inside, total)
