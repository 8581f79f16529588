"""[[cameras]] and [[grids]] parsing (every bad key a one-line error naming file, object and
key) and `rig render` end to end on a small config."""

from __future__ import annotations

import json
import math

import pytest
from matplotlib import image

from rig.cli import main
from rig.config import load_config
from rig.errors import ConfigError

BASE = """
[[scene.meshes]]
name = "floor"
primitive = "quad"
size = [4.0, 4.0]
reflectance = 0.5

[[lamps]]
name = "bulb"
position = [0.0, 0.0, 2.0]
aim = [0.0, 0.0, -1.0]
intensity_cd = 400.0
concentration = 0.0
"""

CAMERA = """
[[cameras]]
name = "top"
position = [0.0, -3.0, 3.0]
look_at = [0.0, 0.0, 0.0]
fov_deg = 50.0
resolution = [64, 48]
exposure = 20.0
"""


def write(tmp_path, text):
    p = tmp_path / "c.toml"
    p.write_text(BASE + text)
    return p


@pytest.mark.parametrize("change, key, words", [
    ("fov_deg = 50.0", "fov_deg = 180.0", ("fov_deg", "< 180")),
    ("fov_deg = 50.0", "fov = 50.0", ("fov", "did you mean 'fov_deg'")),
    ("resolution = [64, 48]", "resolution = [64, 0]", ("resolution", "integers >= 1")),
    ("resolution = [64, 48]", "resolution = [64.5, 48]", ("resolution",)),
    ("exposure = 20.0", "exposure = -1.0", ("exposure", "cd/m²")),
    ("exposure = 20.0", "exposure = \"bright\"", ("exposure",)),
    ("look_at = [0.0, 0.0, 0.0]", "look_at = [0.0, -3.0, 3.0]", ("look_at", "own position")),
    ("look_at = [0.0, 0.0, 0.0]", "look_at = [0.0, -3.0, 0.0]", ("up", "parallel")),
    ("exposure = 20.0", "exposure = 20.0\ntone = \"filmic\"", ("tone", "reinhard")),
])
def test_bad_camera_keys_name_file_camera_key(tmp_path, change, key, words):
    p = write(tmp_path, CAMERA.replace(change, key))
    with pytest.raises(ConfigError) as ei:
        load_config(p)
    msg = str(ei.value)
    assert str(p) in msg and "camera 'top'" in msg
    for w in words:
        assert w in msg


def test_two_cameras_same_name(tmp_path):
    with pytest.raises(ConfigError, match="two cameras are named 'top'"):
        load_config(write(tmp_path, CAMERA + CAMERA))


def test_single_table_is_refused_with_a_hint(tmp_path):
    with pytest.raises(ConfigError, match=r"write \[\[cameras\]\]"):
        load_config(write(tmp_path, CAMERA.replace("[[cameras]]", "[cameras]")))


@pytest.mark.parametrize("grid, key, words", [
    ('name = "g"\nmesh = "nope"', "mesh", ("no [[scene.meshes]] named 'nope'", "floor")),
    ('name = "g"\nmesh = "floor"\nrectangle = { corner = [0,0,0], u = [1,0,0], v = [0,1,0] }',
     "rectangle", ("exactly one of",)),
    ('name = "g"', "mesh", ("exactly one of",)),
    ('name = "g"\nmesh = "floor"\nspacing = 0.0', "spacing", ("> 0",)),
    ('name = "g"\nmesh = "floor"\nspacing = 0.0001', "spacing", ("at most",)),
    ('name = "g"\nmesh = "floor"\nnormal = [1, 0, 0]', "normal", ("no face",)),
    ('name = "g"\nmesh = "floor"\nlevels = [200, 100]', "levels", ("increasing",)),
    ('name = "g"\nrectangle = { corner = [0,0,0], u = [1,0,0], v = [2,0,0] }', "rectangle",
     ("parallel",)),
    ('name = "g"\nrectangle = { corner = [0,0,0], u = [1,0,0], w = [0,1,0] }', "v",
     ("required",)),
    ('name = "g"\nmesh = "floor"\nspcing = 0.2', "spcing", ("did you mean 'spacing'",)),
])
def test_bad_grid_keys_name_file_grid_key(tmp_path, grid, key, words):
    p = write(tmp_path, "\n[[grids]]\n" + grid + "\n")
    with pytest.raises(ConfigError) as ei:
        load_config(p)
    msg = str(ei.value)
    assert str(p) in msg and "grid 'g'" in msg and f"key '{key}'" in msg
    for w in words:
        assert w in msg


def test_rig_render_writes_the_png_and_states_white(tmp_path, capsys):
    p = write(tmp_path, CAMERA)
    out = tmp_path / "p.png"
    assert main(["render", str(p), "--camera", "top", "--out", str(out), "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["white_cd_m2"] == 20.0 and data["fidelity"] == "direct"
    img = image.imread(str(out))
    assert img.shape[:2] == (48, 64)
    # the floor's brightest point is under the bulb: L = ρ I/(π h²) = 0.5·400/(4π) = 15.9
    # cd/m² < 20: not clipped, so the peak pixel is sRGB(15.9/20)
    peak = img[..., 1].max()
    from twin.render.tonemap import srgb_encode
    want = float(srgb_encode(0.5 * 400 / (math.pi * 4) / 20.0))
    assert abs(peak - want) < 0.03  # the nearest pixel centre is within a few cm of the foot
    assert main(["render", str(p), "--camera", "top", "--out", str(out), "--exposure", "auto",
                 "--resolution", "32x24", "--fidelity", "shadows"]) == 0
    text = capsys.readouterr().out
    assert "32x24" in text and "white = " in text and "fidelity shadows" in text


@pytest.mark.parametrize("args, key", [
    (["--camera", "nope"], "--camera"),
    (["--camera", "top", "--exposure", "-3"], "--exposure"),
    (["--camera", "top", "--resolution", "64by48"], "--resolution"),
    (["--camera", "top", "--aa", "0"], "--aa"),
])
def test_rig_render_bad_arguments_one_line(tmp_path, capsys, args, key):
    p = write(tmp_path, CAMERA)
    assert main(["render", str(p), *args, "--out", str(tmp_path / "x.png")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and f"key '{key}'" in err
    assert not (tmp_path / "x.png").exists()


def test_rig_render_without_geometry(tmp_path, capsys):
    p = tmp_path / "c.toml"
    p.write_text(BASE.split("[[lamps]]")[0].replace("[[scene.meshes]]", "[scene]").replace(
        'name = "floor"\nprimitive = "quad"\nsize = [4.0, 4.0]\nreflectance = 0.5\n', "")
        + "[[lamps]]" + BASE.split("[[lamps]]")[1] + CAMERA)
    assert main(["render", str(p), "--camera", "top", "--out", str(tmp_path / "x.png")]) == 2
    assert "[[scene.meshes]]" in capsys.readouterr().err


def test_lamp_markers_sit_on_the_projected_lamp():
    import numpy as np

    from rig.figures import annotate_lamps
    from tests.render.pinhole import project
    from twin.render.camera import Camera
    from twin.scene import Lamp

    cam = Camera("c", (0.0, -3.0, 1.0), (0.0, 0.0, 1.0), (0.0, 0.0, 1.0), math.radians(60),
                 120, 80, 100.0)
    lamp = Lamp("L", (0.5, 0.0, 1.4), (0.0, 0.0, -1.0), 1.0)
    out = annotate_lamps(np.zeros((80, 120, 3), np.uint8), cam, [lamp])
    assert out.shape == (80, 120, 3)
    j, i = project((0.0, -3.0, 1.0), (0.0, 0.0, 1.0), 60.0, 120, 80, (0.5, 0.0, 1.4))
    yellow = (out[..., 0] > 150) & (out[..., 1] > 150) & (out[..., 2] < 100)
    ys, xs = np.nonzero(yellow)
    ring = np.hypot(xs - j, ys - i) < 6  # the ring's pixels (the name is further away)
    assert ring.sum() > 8
    assert abs(xs[ring].mean() - j) < 1.0 and abs(ys[ring].mean() - i) < 1.0


def test_shipped_studio_set_renders_and_maps(tmp_path, capsys):
    """The example of docs/render.md stays valid: every camera and grid works."""
    from pathlib import Path

    cfg_path = Path(__file__).resolve().parents[2] / "configs" / "studio-set.toml"
    cfg = load_config(cfg_path)
    assert set(cfg.cameras) == {"main", "overview"}
    for name in cfg.cameras:
        assert main(["render", str(cfg_path), "--camera", name, "--resolution", "64x36",
                     "--out", str(tmp_path / f"{name}.png")]) == 0
    capsys.readouterr()
    for name in cfg.grids:
        assert main(["map", str(cfg_path), "--surface", name, "--json"]) == 0
        data = json.loads(capsys.readouterr().out)
        assert data["stats"]["n"] > 0 and 0 < data["stats"]["u0"] <= 1
