"""Calculation grids and `rig map`: grid points, the EN 12464-1 spacing, and min / avg / max / U0
against the closed-form point-source illuminance E = I h / (h² + r²)^(3/2) at the cell centres."""

from __future__ import annotations

import csv
import json
import math

import numpy as np
import pytest
from matplotlib import image

from rig.cli import main
from twin import geometry as geo
from twin.maps import default_spacing, face_group_grid, grid_stats, plane_grid, rectangle_grid

I0, H = 2000.0, 2.5
CONFIG = f"""
[scene]
ambient_lux = 0.0
fidelity = "shadows"

[[scene.meshes]]
name = "floor"
primitive = "quad"
size = [6.0, 6.0]
reflectance = 0.3

[[lamps]]
name = "bulb"
position = [0.3, 0.2, {H}]
aim = [0.0, 0.0, -1.0]
intensity_cd = {I0}
concentration = 0.0

[[grids]]
name = "patch"
rectangle = {{ corner = [-1.0, -1.0, 0.0], u = [2.0, 0.0, 0.0], v = [0.0, 1.5, 0.0] }}
spacing = 0.25
levels = [100, 200, 300]
"""


def hand_grid():
    """Cell centres of the 2 m × 1.5 m patch at 0.25 m: 8 × 6 points, and their lux."""
    u = -1.0 + (np.arange(8) + 0.5) * 0.25
    v = -1.0 + (np.arange(6) + 0.5) * 0.25
    x, y = np.meshgrid(u, v)
    r2 = (x - 0.3) ** 2 + (y - 0.2) ** 2
    return x.ravel(), y.ravel(), (I0 * H / (H**2 + r2) ** 1.5).ravel()


def test_en12464_default_spacing():
    assert default_spacing(10.0) == pytest.approx(1.0)
    assert default_spacing(1.0) == pytest.approx(0.2)
    assert default_spacing(100.0) == pytest.approx(5.0)
    assert default_spacing(1e6) == 10.0
    g = rectangle_grid("g", (0, 0, 0), (10.0, 0, 0), (0, 4.0, 0))  # p = 1 m for d = 10 m
    assert g.shape == (4, 10)


def test_rectangle_points_are_cell_centres():
    g = rectangle_grid("g", (1.0, 2.0, 0.5), (0.0, 3.0, 0.0), (0.0, 0.0, 1.0), 0.4)
    assert g.shape == (3, 8)  # ⌈1/0.4⌉ = 3, ⌈3/0.4⌉ = 8
    assert g.spacing == pytest.approx((3.0 / 8, 1.0 / 3))
    np.testing.assert_allclose(g.points[0], (1.0, 2.0 + 3.0 / 16, 0.5 + 1.0 / 6))
    np.testing.assert_allclose(g.normal, (1.0, 0.0, 0.0))  # u × v = y × z = x


def test_face_group_masks_points_off_a_disc():
    d = geo.transformed(geo.disc(1.0, 64, name="table"), geo.transform_matrix((2.0, 0.0, 0.7)))
    g = face_group_grid("t", d, "table", 0.05)
    r = np.hypot(g.points[:, 0] - 2.0, g.points[:, 1])
    assert np.all(g.inside[r < 0.99])  # inscribed 64-gon: cos(π/64) > 0.998
    assert not np.any(g.inside[r > 1.0])
    np.testing.assert_allclose(g.points[:, 2], 0.7)


def test_face_group_of_a_box_is_its_top():
    b = geo.transformed(geo.box((1.6, 0.8, 0.04), name="desk"),
                        geo.transform_matrix((0.0, -0.6, 0.74)))
    g = face_group_grid("d", b, "desk", 0.1)
    np.testing.assert_allclose(g.points[:, 2], 0.76)
    assert g.shape == (8, 16) and g.inside.all()
    side = face_group_grid("s", b, "desk", 0.1, normal=(0.0, -1.0, 0.0))
    np.testing.assert_allclose(side.points[:, 1], -1.0)


def test_face_group_inside_a_room_is_its_floor():
    room = geo.transformed(geo.box((6.0, 5.0, 3.5), name="room"),
                           geo.transform_matrix((0.0, 0.0, 1.75)))
    g = face_group_grid("f", room, "room", 0.5, inside=True)
    np.testing.assert_allclose(g.points[:, 2], 0.0, atol=1e-12)
    np.testing.assert_allclose(g.normal, (0.0, 0.0, 1.0))
    assert g.shape == (10, 12)
    wall = face_group_grid("w", room, "room", 0.5, normal=(0.0, -1.0, 0.0), inside=True)
    np.testing.assert_allclose(wall.points[:, 1], 2.5)  # the back wall, seen from the room


def test_plane_grid_covers_the_box_inside_its_margin():
    g = plane_grid("wp", (0, 0, 0.75), (0, 0, 1), np.array([[-3, -2, 0], [3, 2, 3.0]]), 0.5,
                   margin=0.5)
    assert g.size == pytest.approx((5.0, 3.0))
    assert g.points[:, 0].min() == pytest.approx(-2.5 + 0.25)


def test_grid_stats_by_hand():
    st = grid_stats([100.0, 200.0, 300.0, np.nan])
    assert st == {"n": 3, "e_min": 100.0, "e_avg": 200.0, "e_max": 300.0, "u0": 0.5,
                  "ud": pytest.approx(1 / 3)}


def test_rig_map_numbers_match_the_closed_form(tmp_path, capsys):
    cfg = tmp_path / "m.toml"
    cfg.write_text(CONFIG)
    out, csv_path = tmp_path / "m.png", tmp_path / "m.csv"
    assert main(["map", str(cfg), "--surface", "patch", "--out", str(out), "--csv",
                 str(csv_path), "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    x, y, e = hand_grid()
    st = data["stats"]
    assert st["n"] == 48
    assert st["e_min"] == pytest.approx(e.min(), rel=1e-6)
    assert st["e_avg"] == pytest.approx(e.mean(), rel=1e-6)
    assert st["e_max"] == pytest.approx(e.max(), rel=1e-6)
    assert st["u0"] == pytest.approx(e.min() / e.mean(), rel=1e-6)
    np.testing.assert_allclose(data["lux"], e, rtol=1e-6)
    rows = list(csv.DictReader(csv_path.open()))
    assert len(rows) == 48
    np.testing.assert_allclose([float(r["x_m"]) for r in rows], x, atol=1e-6)
    np.testing.assert_allclose([float(r["y_m"]) for r in rows], y, atol=1e-6)
    np.testing.assert_allclose([float(r["lux"]) for r in rows], e, rtol=1e-5)
    img = image.imread(str(out))
    assert img.ndim == 3 and img.shape[1] > 400


def test_rig_map_text_and_errors(tmp_path, capsys):
    cfg = tmp_path / "m.toml"
    cfg.write_text(CONFIG)
    assert main(["map", str(cfg), "--surface", "floor", "--out", str(tmp_path / "f.png"),
                 "--spacing", "0.5"]) == 0
    text = capsys.readouterr().out
    assert "floor: 144 points" in text and "U0 = " in text
    assert main(["map", str(cfg), "--surface", "nope", "--out", str(tmp_path / "x.png")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "key '--surface'" in err and "'nope'" in err
    assert main(["map", str(cfg), "--surface", "patch", "--json", "--levels", "3,2"]) == 2
    assert "--levels" in capsys.readouterr().err


def test_uniform_grid_has_u0_of_one():
    """Sanity of U0 on a sphere centred on a bare bulb: E = I/R² everywhere, U0 = 1."""
    from twin.maps import grid_illuminance
    from twin.scene import Lamp, Scene

    lamp = Lamp("b", (0.0, 0.0, 0.0), (0.0, 0.0, -1.0), 100.0, concentration=0.0)
    # a rectangle tangent to nothing: points on a circle arc are not a grid, so use a tiny
    # square far away, where E varies by < 1e-6
    g = rectangle_grid("g", (-1e-4, -1e-4, 100.0), (2e-4, 0, 0), (0, 2e-4, 0), 1e-4,
                       normal=(0, 0, -1))
    res = grid_illuminance(Scene((lamp,), ()), g)
    assert res.stats["u0"] == pytest.approx(1.0, abs=1e-6)
    assert res.stats["e_avg"] == pytest.approx(100.0 / 100.0**2, rel=1e-6)
    assert math.isclose(res.stats["ud"], res.stats["e_min"] / res.stats["e_max"])


def test_batched_grid_matches_the_closed_form_and_reports_progress():
    from twin.maps import grid_illuminance
    from twin.scene import Lamp, Scene

    lamp = Lamp("bulb", (0.3, 0.2, H), (0.0, 0.0, -1.0), I0, concentration=0.0)
    g = rectangle_grid("patch", (-1.0, -1.0, 0.0), (2.0, 0, 0), (0, 1.5, 0), 0.25)
    seen = []
    res = grid_illuminance(Scene((lamp,), ()), g, geo.quad((6.0, 6.0), name="floor"),
                           "shadows", chunk=5, progress=lambda d, t: seen.append((d, t)))
    np.testing.assert_allclose(res.lux, hand_grid()[2], rtol=1e-12)
    assert seen[-1] == (48, 48) and len(seen) == 10
