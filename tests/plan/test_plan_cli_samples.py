"""`rig plan --samples/--seed/--tolerance` reach the fidelity levels, and a brief without wishes
changes nothing."""

from __future__ import annotations

import json

import pytest

from rig.cli import main

#: a disc lamp of radius 0.5 m, 2 m above the target, and an opaque plane at 1 m whose straight
#: edge passes over the target: the plane through the target and the edge bisects the disc
EDGE = """
[scene]
fidelity = "soft"

[[scene.meshes]]
name = "flag"
primitive = "quad"
size = [20.0, 20.0]
translate = [-10.0, 0.0, 1.0]

[[lamps]]
name = "disc"
position = [0.0, 0.0, 2.0]
aim = [0.0, 0.0, -1.0]
intensity_cd = 1000.0
concentration = 1.0
radius_m = 0.5
level = {level}

[[targets]]
name = "edge"
position = [0.0, 0.0, 0.0]
"""
#: unshadowed: I0 cos^1(0) / (h² + r²) = 1000 / 4.25 [lx] (the disc on its axis)
FULL = 1000.0 / 4.25


def plan_json(tmp_path, capsys, *extra, level=1.0):
    cfg = tmp_path / "edge.toml"
    cfg.write_text(EDGE.format(level=level))
    assert main(["plan", str(cfg), "--json", *extra]) == 0
    return json.loads(capsys.readouterr().out)


@pytest.mark.parametrize("seed", ["0", "7"])
def test_many_samples_give_half_under_the_edge(tmp_path, capsys, seed):
    d = plan_json(tmp_path, capsys, "--samples", "1024", "--seed", seed)
    (t,) = d["targets"]
    assert d["fidelity"] == "soft"
    assert t["lux"] == pytest.approx(FULL / 2, rel=0.03)
    assert 0.0 < t["lux_err"] < 0.02 * FULL


def test_one_sample_sees_the_disc_or_not(tmp_path, capsys):
    """One sample per pair: the visibility is 0 or 1, never the half that many give."""
    (t,) = plan_json(tmp_path, capsys, "--samples", "1")["targets"]
    assert min(abs(t["lux"]), abs(t["lux"] - FULL)) < 0.01 * FULL


def test_bad_sample_count_is_one_line_naming_the_option(tmp_path, capsys):
    cfg = tmp_path / "edge.toml"
    cfg.write_text(EDGE.format(level=1.0))
    assert main(["plan", str(cfg), "--samples", "0"]) == 2
    err = capsys.readouterr().err
    assert "--samples" in err and "Traceback" not in err and len(err.strip().splitlines()) == 1


def test_no_wishes_leaves_the_levels_where_they_are(tmp_path, capsys):
    """Nothing asked is nothing changed: the lamp keeps its 60 % (it is not switched off)."""
    d = plan_json(tmp_path, capsys, "--fidelity", "direct", level=0.6)
    assert d["status"] == 3
    assert d["settings"]["lamps"]["disc"]["level"] == pytest.approx(0.6)
    (t,) = d["targets"]
    assert t["lux"] == pytest.approx(0.6 * FULL, rel=1e-3)


def test_tolerance_plans_at_the_soft_level_in_a_penumbra(tmp_path, capsys):
    """Under the edge the chooser needs the disc: soft, with enough samples for 2 %."""
    d = plan_json(tmp_path, capsys, "--tolerance", "0.02")
    assert d["fidelity_choice"]["level"] == "soft" == d["fidelity"]
    assert d["fidelity_choice"]["samples"] >= 64
    (t,) = d["targets"]
    assert t["lux"] == pytest.approx(FULL / 2, rel=0.02)


def test_tolerance_plans_direct_where_nothing_can_shadow(tmp_path, capsys):
    """The same plane moved below the target cannot lie between it and the lamp: the chooser
    casts no ray and plans at the direct level, the full unshadowed value."""
    cfg = tmp_path / "below.toml"
    cfg.write_text(EDGE.format(level=1.0).replace("translate = [-10.0, 0.0, 1.0]",
                                                  "translate = [-10.0, 0.0, -1.0]"))
    assert main(["plan", str(cfg), "--json", "--tolerance", "0.02"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["fidelity_choice"]["level"] == "direct" == d["fidelity"]
    assert d["targets"][0]["lux"] == pytest.approx(FULL, rel=1e-3)
    assert any("need no rays" in line for line in d["fidelity_choice"]["why"])


def test_bad_tolerance_is_one_line_naming_the_option(tmp_path, capsys):
    cfg = tmp_path / "edge.toml"
    cfg.write_text(EDGE.format(level=1.0))
    assert main(["plan", str(cfg), "--tolerance", "1.5"]) == 2
    err = capsys.readouterr().err
    assert "--tolerance" in err and "Traceback" not in err and len(err.strip().splitlines()) == 1
