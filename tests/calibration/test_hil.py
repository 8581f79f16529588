"""Hardware in the loop without hardware: the simulated studio's
truth (configs/studio-truth.toml: gains 0.6-1.3, the key's dimmer exponent 20 % off, +40 lx
of ambient, the key aimed 4° off) against the twin (configs/studio.toml)."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from rig.cli import main
from rig.closed_loop import closed_loop
from rig.config import load_config
from rig.devices.sim import SIM_LINES, reset_sim
from rig.measure import simulated_truth
from tests.calibration.truth import STUDIO, fill_template
from twin.prediction import predict
from twin.scene import LampSetting, Target

TRUTH = STUDIO.with_name("studio-truth.toml")
SIM = ("sim?speed=50",)
#: places nobody measured, in the acting area: (position, normal)
UNMEASURED = [((0.3, -0.2, 1.3), (0.3, -1.0, 0.0)), ((-0.3, 0.2, 1.1), (0.0, 0.0, 1.0)),
              ((0.2, 0.3, 1.8), (0.0, 0.4, 1.0)), ((-0.2, -0.4, 0.9), (0.0, 0.0, 1.0)),
              ((0.0, 0.0, 1.45), (-0.5, -1.0, 0.0)), ((0.4, 0.1, 1.6), (0.2, -1.0, 0.3))]


@pytest.fixture(autouse=True)
def _fresh():
    reset_sim()
    yield
    reset_sim()


def _at(scene, settings, places):
    tg = tuple(Target(f"u{i}", p, n) for i, (p, n) in enumerate(places))
    return predict(replace(scene.with_settings(settings), targets=tg)).lux


def _other_settings(scene, rng):
    return {lp.name: LampSetting(level=float(rng.uniform(0.35, 1.0))) for lp in scene.lamps}


def test_calibration_from_its_own_sequence_predicts_unmeasured_places(tmp_path, capsys):
    twin, truth = load_config(STUDIO), load_config(TRUTH)
    seq = tmp_path / "seq.json"
    assert main(["calibrate", str(STUDIO), "--sequence", "--out", str(seq)]) == 0
    filled = fill_template(json.loads(seq.read_text()), twin.scene, truth.scene, 0.05,
                           np.random.default_rng(13))  # class B: 10 % as 2 sigma
    readings, cal = tmp_path / "readings.json", tmp_path / "cal.json"
    readings.write_text(json.dumps(filled))
    assert main(["calibrate", str(STUDIO), "--readings", str(readings), "--out",
                 str(cal)]) == 0
    capsys.readouterr()
    main(["predict", str(STUDIO), "--calibration", str(cal), "--json"])
    calibrated = load_config(STUDIO)
    from rig.calibration import apply_calibration
    calibrated = apply_calibration(calibrated, str(cal))
    rng = np.random.default_rng(5)
    before, after = [], []
    for _ in range(6):
        st = _other_settings(twin.scene, rng)
        t = _at(truth.scene, st, UNMEASURED)
        before += list(np.abs(_at(twin.scene, st, UNMEASURED) / t - 1))
        after += list(np.abs(_at(calibrated.scene, st, UNMEASURED) / t - 1))
    print(f"\nunmeasured places at other settings: max error before calibration "
          f"{100 * max(before):.1f} %, after {100 * max(after):.1f} % (class B: 10 %)")
    assert max(before) >= 0.20
    assert max(after) <= 0.10


def test_measure_through_the_simulated_sensors(tmp_path, capsys):
    cal = tmp_path / "cal.json"
    assert main(["calibrate", str(STUDIO), "--measure", "--truth", str(TRUTH), "--backend",
                 SIM[0], "--out", str(cal), "--json"]) == 0
    obj = json.loads(capsys.readouterr().out)
    by = {(p["lamp"], p["name"]): p for p in obj["parameters"]}
    # the truth's intensities over the twin's: 8400/12000, 5200/4000, 7200/8000, 1800/3000
    for lamp, g in {"fill": 1.3, "back": 0.9, "cyc": 0.6}.items():
        assert abs(by[(lamp, "gain")]["value"] - g) <= 3 * by[(lamp, "gain")]["std"]
    # the key's gain absorbs its 4° aim error at the sensors, which cannot see the aim
    assert 0.55 <= by[("key", "gain")]["value"] <= 0.8
    assert abs(by[(None, "ambient_lux")]["value"] - 60.0) <= 3 * by[(None, "ambient_lux")]["std"]
    assert by[("back", "aim_x_deg")]["fitted"] is False
    assert "do not sample its beam" in by[("back", "aim_x_deg")]["reason"]


def _feasible(tmp_path):
    """The studio with wishes the truth can meet."""
    text = STUDIO.read_text().replace("lux = 800.0", "lux = 520.0") \
        .replace("lux = 500.0", "lux = 420.0").replace("lux = 600.0", "lux = 520.0")
    p = tmp_path / "studio-feasible.toml"
    p.write_text(text)
    return load_config(p)


def _truth_at_end(world, cfg):
    places = [(t.name, t.position, t.normal) for t in cfg.scene.targets]
    return dict(zip([p[0] for p in places], world.true_lux(places), strict=True))


def test_closed_loop_meets_feasible_wishes_within_3_percent_of_the_truth(tmp_path):
    cfg = _feasible(tmp_path)
    world = simulated_truth(cfg, str(TRUTH), SIM)
    res = closed_loop(cfg, SIM, iterations=5)
    assert res.success, res.message
    assert len(res.iterations) <= 3
    true = _truth_at_end(world, cfg)
    first = {r["target"]: r["measured"] for r in res.iterations[0].rows}
    for t in cfg.scene.targets:
        assert abs(true[t.name] / t.lux - 1) <= 0.03, (t.name, true[t.name], t.lux)
    assert max(abs(first[t.name] / t.lux - 1) for t in cfg.scene.targets) > 0.1


def test_closed_loop_says_which_wishes_are_infeasible():
    cfg = load_config(STUDIO)  # face 800 lx needs more key than the truth's key has
    simulated_truth(cfg, str(TRUTH), SIM)
    res = closed_loop(cfg, SIM, iterations=5)
    assert not res.success
    assert any(s.startswith("'key' gives") and s.endswith("the wish on 'face' cannot be met")
               for s in res.infeasible), res.infeasible
    assert len(res.iterations) <= 5
    # consistent: no row met and infeasible, no wish met at the end called infeasible
    assert not [r for it in res.iterations for r in it.rows if r["met"] and not r["feasible"]]
    last = {r["target"]: r["met"] for r in res.iterations[-1].rows}
    assert not [s for s in res.infeasible for t, met in last.items()
                if met and f"the wish on '{t}' cannot" in s]


def test_a_dead_lamp_is_said_in_words(tmp_path):
    cfg = _feasible(tmp_path)
    dead = tmp_path / "dead.toml"
    dead.write_text(TRUTH.read_text().replace("intensity_cd = 8400.0", "intensity_cd = 0.0"))
    simulated_truth(cfg, str(dead), SIM)
    res = closed_loop(cfg, SIM, iterations=5)
    assert not res.success
    import re
    assert any(re.fullmatch(r"'key' gives [0-4] % of its nominal output: the wish on 'face' "
                            r"cannot be met", s) for s in res.infeasible), res.infeasible
    assert len(res.iterations) < 5 or "no longer improves" in res.message


def test_a_sensor_that_stops_answering_is_left_out(tmp_path):
    cfg = _feasible(tmp_path)
    world = simulated_truth(cfg, str(TRUTH), SIM)
    desk = next(s for s in world.sensors.values() if s.name == "desk")
    SIM_LINES[desk.bus][desk.unit].faults.disconnect_after = 4  # answers 4 reads, then silent
    res = closed_loop(cfg, SIM, iterations=5)
    assert any(n.startswith("sensor 'desk' did not answer") for n in res.notes), res.notes
    assert res.final["desk"] is None
    true = _truth_at_end(world, cfg)
    for t in ("face", "hair", "cyc-wall"):
        assert abs(true[t] / {"face": 520, "hair": 520, "cyc-wall": 150}[t] - 1) <= 0.03


def test_a_sensor_behind_a_flag_is_an_outlier_not_chased(tmp_path):
    cal = tmp_path / "cal.json"
    flag = tmp_path / "flag.toml"
    # a 10 cm box on the key's line to the face sensor, 90 % of the way
    flag.write_text(TRUTH.read_text().replace("[scene]", '[scene]\nfidelity = "shadows"', 1)
                    + """
[[scene.meshes]]
name = "flag"
primitive = "box"
extents = [0.1, 0.1, 0.1]
translate = [0.25, -0.2, 1.76]
""")
    cfg = _feasible(tmp_path)
    assert main(["calibrate", str(cfg.path), "--measure", "--truth", str(TRUTH),
                 "--backend", SIM[0], "--out", str(cal)]) == 0
    from rig.calibration import apply_calibration
    cal_cfg = apply_calibration(cfg, str(cal))
    world = simulated_truth(cal_cfg, str(flag), SIM)
    res = closed_loop(cal_cfg, SIM, iterations=5)
    assert any(n.startswith("sensor 'face' reads") for n in res.notes), res.notes
    true = _truth_at_end(world, cfg)
    for t in ("desk", "hair", "cyc-wall"):
        assert abs(true[t] / {"desk": 420, "hair": 520, "cyc-wall": 150}[t] - 1) <= 0.03
    # not chased: the key was not driven up to light a sensor in its shadow
    assert res.iterations[-1].settings["key"].level <= res.iterations[0].settings["key"].level \
        + 0.05


def test_rig_run_with_a_truth_shows_what_the_sensors_measure(capsys):
    assert main(["run", str(STUDIO), "--truth", str(TRUTH), "--backend", SIM[0],
                 "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    face = out["targets"]["face"]
    # the truth's key gives 70 % and hangs 4° off: the face gets far less than the twin says
    assert face["lux_measured"] < 0.85 * face["lux_from_devices"]
    assert all(t["lux_measured"] is not None for t in out["targets"].values())


#: a 40 cm flag on the fill's line to the desk sensor, half way, in the twin's set and the
#: truth's: the desk is in the fill's shadow (the face and the hair are not)
FLAG_SET = """
[[scene.meshes]]
name = "flag"
primitive = "box"
extents = [0.4, 0.4, 0.05]
translate = [-1.4, -1.55, 1.675]
"""


def _with_set(text, out):
    out.write_text(text.replace("[scene]", '[scene]\nfidelity = "shadows"', 1) + FLAG_SET)
    return out


def test_measure_and_loop_under_a_set_with_a_shadowed_sensor(tmp_path, capsys):
    """The fill's shadow on the desk sensor is in the twin's set: the fit knows it (gains
    within 3σ, no outlier), where a direct-only fit of the same readings calls it an outlier;
    the closed loop on that calibration meets the wishes within 3 % of the truth."""
    from rig.calibration import apply_calibration
    from rig.measure import measure_sequence
    from twin.calibration import fit

    # with the fill off the desk, the desk's wish comes down to what the others can give
    feasible = Path(_feasible(tmp_path).path).read_text().replace("lux = 420.0", "lux = 360.0")
    cfg = load_config(_with_set(feasible, tmp_path / "studio-set.toml"))
    truth = _with_set(TRUTH.read_text(), tmp_path / "truth-set.toml")
    world = simulated_truth(cfg, str(truth), SIM)
    assert world.level == "shadows"
    readings, _, _ = measure_sequence(cfg, SIM)
    fill_alone = [m for m in readings.measurements if m.place == "desk"
                  and readings.states[m.reading].get("fill", LampSetting()).level == 1.0
                  and readings.states[m.reading].get("key", LampSetting()).level == 0.0]
    assert fill_alone and all(m.lux < 75.0 for m in fill_alone)  # the ambient (60 lx) only
    new, old = fit(cfg.scene, readings, geometry=cfg.geometry), fit(cfg.scene, readings)
    p = {(x.lamp, x.name): x for x in new.parameters}
    for lamp, g in {"fill": 1.3, "back": 0.9, "cyc": 0.6}.items():
        assert abs(p[(lamp, "gain")].value - g) <= 3 * p[(lamp, "gain")].std, lamp
    assert not new.outliers, new.outliers
    assert any("at 'desk'" in o for o in old.outliers), old.outliers  # direct-only: "wrong"
    cal = tmp_path / "cal.json"
    reset_sim()
    assert main(["calibrate", cfg.path, "--measure", "--truth", str(truth), "--backend",
                 SIM[0], "--out", str(cal), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["outliers"] == []
    cal_cfg = apply_calibration(cfg, str(cal))
    world = simulated_truth(cal_cfg, str(truth), SIM)
    res = closed_loop(cal_cfg, SIM, iterations=5)
    assert res.success, res.message
    assert not any(" reads " in n for n in res.notes), res.notes
    true = _truth_at_end(world, cfg)
    for t in cfg.scene.targets:
        assert abs(true[t.name] / t.lux - 1) <= 0.03, (t.name, true[t.name], t.lux)


def test_evidence_std_by_hand():
    from twin.tracking import evidence_std

    # three readings, one per unknown, σ 1: the stds are 1/|row| (1, 0.5, 0.2)
    assert np.allclose(evidence_std(np.diag([1.0, 2.0, 5.0])), [1.0, 0.5, 0.2])
    # two sensors, two lamps and the ambient: the null direction (1, 0.5, -2) touches all
    assert np.all(np.isinf(evidence_std(np.array([[2.0, 0.0, 1.0], [0.0, 4.0, 1.0]]))))
    # a lamp alone on its own sensor, but the other lamp and the ambient only summed
    got = evidence_std(np.array([[3.0, 0.0, 0.0], [0.0, 1.0, 1.0]]))
    assert got[0] == pytest.approx(1 / 3) and np.all(np.isinf(got[1:]))


def test_the_loop_says_which_gains_its_sensors_determine(tmp_path, capsys):
    """4 sensors, 4 gains and the ambient: one setting cannot tell each lamp's share, and
    the loop says so; with --excite (each lamp alone) every gain is determined."""
    cfg = _feasible(tmp_path)
    simulated_truth(cfg, str(TRUTH), SIM)
    res = closed_loop(cfg, SIM, iterations=1)
    assert len(res.parameters) == 5
    assert all(p["source"] == "prior" and not p["determined"] and p["std_from_sensors"] is None
               for p in res.parameters), res.parameters
    assert "4 sensors at 1 setting fix 4 combinations of the 5 unknowns" in \
        res.parameters[0]["reason"]
    reset_sim()
    assert main(["run", cfg.path, "--truth", str(TRUTH), "--backend", SIM[0],
                 "--closed-loop", "--iterations", "1", "--excite", "--json"]) == 0
    obj = json.loads(capsys.readouterr().out)
    by = {p["lamp"]: p for p in obj["parameters"]}
    assert all(p["determined"] and p["source"] == "sensors" for p in by.values()), by
    # each lamp alone at full on the sensors: the truth's gains (the key's aim error and
    # dimmer exponent are not tracked: its gain is what its light at the sensors says)
    for lamp, g in {"fill": 1.3, "back": 0.9, "cyc": 0.6}.items():
        assert abs(by[lamp]["value"] - g) <= 0.1 * g, (lamp, by[lamp])
    assert abs(by[None]["value"] - 60.0) <= 6.0


def test_a_loosely_fixed_gain_is_not_called_unspanned():
    """The readings span every unknown but fix some only loosely: the reason said "fix 3
    combinations of the 3 unknowns (the light at each sensor, not each lamp's share)", which
    is no reason at all; it now says "only loosely" and the text shows the ± (session 5)."""
    from types import SimpleNamespace

    from rig.closed_loop import parameters, parameters_text
    from twin.tracking import initial_state

    st = initial_state(("a", "b"), 20.0)
    # one reading per unknown, σ 1: from the sensors alone ±0.1, ±0.01 and ±20 lx
    run = SimpleNamespace(state=st, evidence=[np.diag([10.0, 100.0, 0.05])],
                          cfg=SimpleNamespace(calibrated_by=None), sensors=(1, 2, 3))
    a, b, amb = parameters(run)
    assert b["determined"] and b["source"] == "sensors"
    assert not a["determined"] and a["std_from_sensors"] == pytest.approx(0.1)
    assert amb["std_from_sensors"] == pytest.approx(20.0) and not amb["determined"]
    for p in (a, amb):
        assert "only loosely" in p["reason"] and "combinations" not in p["reason"]
    text = parameters_text([a, b, amb])
    assert "gain of 'a' (±0.1 from the sensors)" in text
    assert "the ambient (±20 lx from the sensors)" in text and text.count("only loosely") == 1
    # one reading of a + b: a direction is left open, and that is what it says
    run.evidence = [np.array([[1.0, 1.0, 0.0]])]
    for p in parameters(run):
        assert "fix 1 combination of the 3 unknowns" in p["reason"], p
