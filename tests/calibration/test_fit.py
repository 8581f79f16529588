"""The fit against known answers: readings simulated from a truth built by hand."""

from __future__ import annotations

import numpy as np
import pytest

from rig.config import load_config, parse_config
from tests.calibration.truth import STUDIO, readings_from_steps, truth_scene
from twin.calibration import Measurement, Readings, fit
from twin.scene import DimmerCurve, LampSetting
from twin.sequence import design_sequence

SMALL = {
    "scene": {"ambient_lux": 15.0},
    "lamps": [
        {"name": "a", "position": [2.0, -2.0, 3.0], "aim_at": [0.0, 0.0, 1.0],
         "intensity_cd": 9000.0, "beam_deg": 40.0, "dimmer_curve": "square"},
        {"name": "b", "position": [-2.0, -1.0, 3.5], "aim_at": [0.0, 0.0, 1.0],
         "intensity_cd": 5000.0, "concentration": 6.0},
    ],
    "targets": [{"name": "t1", "position": [0.0, 0.0, 1.0]},
                {"name": "t2", "position": [0.5, 0.3, 1.0], "normal": [0.0, -1.0, 0.0]}],
}


def _params(res):
    return {(p.lamp, p.name): p for p in res.parameters}


def test_dimmer_exponent_by_hand():
    sq = DimmerCurve(kind="square", exponent=1.2)
    assert float(sq.output(0.5)) == pytest.approx(0.5 ** 2.4, rel=1e-12)  # 0.18946
    assert float(sq.level_for(0.5 ** 2.4)) == pytest.approx(0.5, rel=1e-9)
    tab = DimmerCurve(kind="table", levels=(0.0, 1.0), outputs=(0.0, 1.0), exponent=2.0)
    assert float(tab.output(0.3)) == pytest.approx(0.09, rel=1e-9)


def test_known_gains_come_back_within_their_std():
    cfg = load_config(STUDIO)
    gains = {"key": 0.72, "fill": 1.21, "back": 0.93, "cyc": 0.64}
    truth = truth_scene(cfg.scene, gains=gains)
    r = readings_from_steps(truth, design_sequence(cfg.scene), 0.05,
                            np.random.default_rng(7))
    res = fit(cfg.scene, r)
    assert res.success, res.message
    p = _params(res)
    for lamp, g in gains.items():
        got = p[(lamp, "gain")]
        assert got.fitted and got.std > 0
        assert abs(got.value - g) <= 2 * got.std, (lamp, got.value, got.std, g)
        assert got.std < 0.05 * g  # 95 readings at 5 %: the gain is known to a few %
    amb = p[(None, "ambient_lux")]
    assert abs(amb.value - 20.0) <= 2 * amb.std
    assert not res.outliers


@pytest.mark.parametrize("u, gains, draws", [
    (0.05, {"a": 0.6, "b": 1.3}, 120),     # class B, the rig's usual spread
    (0.10, {"a": 0.25, "b": 2.0}, 70),     # class C, extreme gains
])
def test_reported_std_covers_the_truth_95_percent(u, gains, draws):
    """Over many seeded noise draws the truth lies within 2σ about 95 % of the time, for
    every fitted parameter (gains, dimmer exponents, aims, ambient) pooled."""
    cfg = parse_config(SMALL, "small")
    steps = design_sequence(cfg.scene)
    truth = truth_scene(cfg.scene, gains=gains)
    true = {**{(k, "gain"): v for k, v in gains.items()}, (None, "ambient_lux"): 15.0}
    inside = total = 0
    for seed in range(draws):
        res = fit(cfg.scene, readings_from_steps(truth, steps, u,
                                                 np.random.default_rng(1000 + seed)))
        assert res.success
        for p in res.parameters:
            if p.fitted:
                want = true.get((p.lamp, p.name), 1.0 if p.name == "dimmer_exponent" else 0.0)
                inside += abs(p.value - want) <= 2 * p.std
                total += 1
    assert total >= draws * 9
    assert 0.91 <= inside / total <= 0.99, inside / total


def test_an_unlit_lamp_and_a_single_level_stay_nominal_with_reasons():
    cfg = parse_config(SMALL, "small")
    truth = truth_scene(cfg.scene, gains={"a": 0.8})
    steps = [s for s in design_sequence(cfg.scene) if "'b'" not in s.title
             and "0.25" not in s.title and "0.5" not in s.title]
    # b is never on in what remains except the cue; keep only readings with b off
    steps = [s for s in steps if s.settings.get("b", LampSetting()).level == 0.0]
    res = fit(cfg.scene, readings_from_steps(truth, steps, 0.05, np.random.default_rng(2)))
    p = _params(res)
    assert res.success and p[("a", "gain")].fitted
    assert abs(p[("a", "gain")].value - 0.8) <= 3 * p[("a", "gain")].std
    b = p[("b", "gain")]
    assert not b.fitted and b.value == 1.0 and "never on" in b.reason
    d = p[("a", "dimmer_exponent")]
    assert not d.fitted and d.value == 1.0 and "two non-zero levels" in d.reason


def test_a_shadowed_reading_is_an_outlier_and_bends_nothing():
    cfg = load_config(STUDIO)
    gains = {"key": 0.8, "fill": 1.1, "back": 0.9, "cyc": 1.0}
    truth = truth_scene(cfg.scene, gains=gains)
    r = readings_from_steps(truth, design_sequence(cfg.scene), 0.05,
                            np.random.default_rng(11))
    ms = list(r.measurements)
    k = next(i for i, m in enumerate(ms) if m.place == "key beam centre")
    ms[k] = Measurement(**{**ms[k].__dict__, "lux": ms[k].lux * 0.35})  # the holder's shadow
    res = fit(cfg.scene, Readings(r.states, tuple(ms)))
    assert len(res.outliers) == 1 and "key beam centre" in res.outliers[0]
    assert [x.outlier for x in res.residuals].count(True) == 1
    p = _params(res)
    for lamp, g in gains.items():
        assert abs(p[(lamp, "gain")].value - g) <= 2.5 * p[(lamp, "gain")].std


def test_a_dead_lamp_gets_gain_zero_and_its_other_parameters_say_why():
    cfg = load_config(STUDIO)
    truth = truth_scene(cfg.scene, gains={"key": 0.0})
    res = fit(cfg.scene, readings_from_steps(truth, design_sequence(cfg.scene), 0.05,
                                             np.random.default_rng(5)))
    p = _params(res)
    assert res.success
    assert p[("key", "gain")].value < 0.01
    for n in ("dimmer_exponent", "aim_x_deg", "aim_y_deg"):
        assert not p[("key", n)].fitted and "no measurable light" in p[("key", n)].reason
    assert p[("fill", "gain")].fitted
    assert all(np.isfinite(x.predicted) for x in res.residuals)


@pytest.mark.parametrize("declared, draws", [(0.03, 40), (0.0, 12)])
def test_a_meters_systematic_error_is_in_the_std_when_declared(declared, draws):
    """One handheld meter reads (1 + b) times the light, b ~ N(0, 3 %) drawn per draw, with
    2 % read-to-read noise: every gain and the ambient scale with it. Declared in the
    readings (``systematic``), the 2σ of gains and ambient cover the truth about 95 % of the
    time; undeclared, they cover it far less (the gains are known to ~1 %, b is 3 %)."""
    cfg = parse_config(SMALL, "small")
    steps = design_sequence(cfg.scene)
    gains = {"a": 0.7, "b": 1.2}
    truth = truth_scene(cfg.scene, gains=gains)
    want = {**{(k, "gain"): v for k, v in gains.items()}, (None, "ambient_lux"): 15.0}
    inside = total = 0
    for seed in range(draws):
        rng = np.random.default_rng(2000 + seed)
        r = readings_from_steps(truth, steps, 0.02, rng)
        b = 0.03 * rng.standard_normal()
        ms = tuple(Measurement(**{**m.__dict__, "lux": m.lux * (1 + b),
                                  "systematic": declared, "meter": "hand"})
                   for m in r.measurements)
        res = fit(cfg.scene, Readings(r.states, ms))
        for p in res.parameters:
            if p.fitted and (p.lamp, p.name) in want:
                inside += abs(p.value - want[(p.lamp, p.name)]) <= 2 * p.std
                total += 1
    assert total == 3 * draws
    print(f"\nsystematic 3 %, declared {declared}: 2 sigma covers {inside}/{total}")
    if declared:
        assert 0.9 <= inside / total <= 0.99, inside / total
    else:
        assert inside / total < 0.6, inside / total


# -- readings too few to tell which one is wrong ------------------------------------------------
# One bare lamp 3 m above the place: E = A + g · 900 cd / 9 m² · o(level) = A + 100 g level
# (linear dimmer; truth g = 0.8, A = 10 lx, exponent 1).
ONE = {"scene": {"ambient_lux": 10.0},
       "lamps": [{"name": "a", "position": [0.0, 0.0, 3.0], "aim": [0.0, 0.0, -1.0],
                  "intensity_cd": 900.0, "concentration": 0.0}],
       "targets": [{"name": "t1", "position": [0.0, 0.0, 0.0]}]}


def _one_lamp_fit(levels_and_factors):
    """Readings at t1 (2 % meter) at each (level, factor): the true lux times the factor."""
    cfg = parse_config(ONE, "one")
    states = tuple({"a": LampSetting(level=lv)} for lv, _ in levels_and_factors)
    ms = tuple(Measurement(reading=i, place="t1", position=(0.0, 0.0, 0.0),
                           normal=(0.0, 0.0, 1.0), lux=(10.0 + 80.0 * lv) * f,
                           uncertainty=0.02)
               for i, (lv, f) in enumerate(levels_and_factors))
    return fit(cfg.scene, Readings(states, ms))


def test_two_readings_that_disagree_with_one_to_spare_do_not_pick_a_curve():
    """Levels 1, 0, ½ and ½ again, the last read at half its light (a hand in the way): 4
    readings for gain, exponent and ambient. Leaving either ½ reading out fits the other
    exactly, so the readings cannot say which is wrong; the fit once left the good one out
    and reported the exponent 2.415 ± 0.06 (truth 1). Now no curve is claimed from them,
    and with the exponent given up the ½ reading at half light is the outlier."""
    res = _one_lamp_fit([(1.0, 1.0), (0.0, 1.0), (0.5, 1.0), (0.5, 0.5)])
    assert res.success, res.message
    p = _params(res)
    ex = p[("a", "dimmer_exponent")]
    assert not ex.fitted or abs(ex.value - 1.0) <= 2 * ex.std, (ex.value, ex.std)
    g, amb = p[("a", "gain")], p[(None, "ambient_lux")]
    assert abs(g.value - 0.8) <= 2 * g.std and abs(amb.value - 10.0) <= 2 * amb.std
    assert [r.reading for r in res.residuals if r.outlier] in ([], [3])
    assert "(1 outlier left out)" in res.message or not res.outliers  # not "1 outliers"


def test_a_disagreement_with_no_reading_to_spare_widens_the_error_bars():
    """Full level twice (the second read at 60 %) and dark once: gain and ambient from 3
    readings. Left out, either full-level reading leaves 2 readings for 2 parameters, which
    nothing checks; so none is left out, the message says so, and the gain's error bar,
    widened by chi2/dof, covers the truth 0.8 (the fit once left the good one out: 0.44 ± 0.01)."""
    res = _one_lamp_fit([(1.0, 1.0), (1.0, 0.6), (0.0, 1.0)])
    assert res.success and not res.outliers
    assert "1 reading disagrees" in res.message and "cannot show which" in res.message
    g = _params(res)[("a", "gain")]
    assert abs(g.value - 0.8) <= 2 * g.std and g.std > 0.1  # 0.62 ± 0.19


def test_as_many_readings_as_parameters_says_nothing_checks_them():
    res = _one_lamp_fit([(1.0, 1.0), (0.0, 0.5)])  # the dark reading is wrong, unseen
    assert res.success and res.dof == 0
    assert "2 readings for 2 parameters: no reading checks another" in res.message


def test_widened_error_bars_cover_the_truth_when_no_reading_can_be_left_out():
    """The promise of the widened error bars, over 60 draws: full level twice, one of the two
    read 0.3–0.8 or 1.25–2 times its light (a hand, a reflection), and dark once, 2 % meter
    noise. None can be left out, and the gain and ambient must still lie within 2σ of the
    truth (0.8, 10 lx) in at least 95 % of the fitted values (measured: all of 264 in 200
    draws)."""
    cfg = parse_config(ONE, "one")
    rng = np.random.default_rng(3)
    inside = total = held = 0
    for _ in range(60):
        bad = rng.uniform(0.3, 0.8) if rng.random() < 0.5 else rng.uniform(1.25, 2.0)
        cases = [(1.0, 1.0), (1.0, 1.0), (0.0, 1.0)]
        cases[int(rng.integers(0, 2))] = (1.0, bad)
        states = tuple({"a": LampSetting(level=lv)} for lv, _ in cases)
        ms = tuple(Measurement(reading=i, place="t1", position=(0.0, 0.0, 0.0),
                               normal=(0.0, 0.0, 1.0), uncertainty=0.02,
                               lux=(10.0 + 80.0 * lv) * f * (1 + 0.02 * rng.standard_normal()))
                   for i, (lv, f) in enumerate(cases))
        res = fit(cfg.scene, Readings(states, ms))
        held += "cannot show which" in res.message and not res.outliers
        p = _params(res)
        for key, want in ((("a", "gain"), 0.8), ((None, "ambient_lux"), 10.0)):
            if p[key].fitted:
                total += 1
                inside += abs(p[key].value - want) <= 2 * p[key].std
    assert held == 60 and total >= 60  # a loose gain or ambient is given up, not fitted
    assert inside / total >= 0.95, (inside, total)
