"""[[scene.meshes]] in configs, bad mesh input, and the fidelity options of `rig predict`."""

import json
import warnings
from pathlib import Path

import numpy as np
import pytest

from rig.cli import main
from rig.config import load_config
from rig.errors import ConfigError, ConfigWarning
from twin.fidelity import SetGeometry

HEAD = """
[[lamps]]
name = "bulb"
position = [0.0, 0.0, 3.0]
aim = [0.0, 0.0, -1.0]
intensity_cd = 900.0
concentration = 0.0

[[targets]]
name = "under"
position = [0.0, 0.0, 0.0]

[[targets]]
name = "beside"
position = [2.0, 0.0, 0.0]
"""


def write(tmp_path, scene, meshes="", name="c.toml"):
    p = tmp_path / name
    p.write_text(f"[scene]\n{scene}\n{meshes}\n{HEAD}")
    return p


FLAG = """
[[scene.meshes]]
name = "flag"
primitive = "quad"
size = [1.0, 1.0]
translate = [0.0, 0.0, 1.5]
reflectance = 0.05
"""


def test_primitive_and_file_meshes_load(tmp_path):
    (tmp_path / "m").mkdir()
    import trimesh
    trimesh.creation.box(extents=(1, 1, 1)).export(tmp_path / "m" / "cube.stl")
    meshes = FLAG + """
[[scene.meshes]]
name = "cube"
file = "m/cube.stl"
scale = 0.5
rotate_deg = [0.0, 0.0, 45.0]
translate = [5.0, 0.0, 0.25]
reflectance = [0.2, 0.3, 0.4]
"""
    cfg = load_config(write(tmp_path, 'fidelity = "shadows"\nsamples = 16', meshes))
    geo = cfg.geometry
    assert isinstance(geo, SetGeometry)
    assert geo.fidelity == "shadows" and geo.samples == 16
    assert geo.mesh.parts == ("flag", "cube") and geo.mesh.n_faces == 2 + 12
    cube = geo.mesh.vertices[geo.mesh.faces[2:]].reshape(-1, 3)
    # half-size 0.25 rotated 45° about z: x reaches 0.25·√2 from the centre at x = 5
    assert cube[:, 0].max() == pytest.approx(5 + 0.25 * np.sqrt(2), rel=1e-12)
    assert np.allclose(geo.mesh.face_reflectance[2:], [0.2, 0.3, 0.4])


@pytest.mark.parametrize("mesh, needle", [
    ('file = "nope.obj"', "does not exist"),
    ('file = "empty.obj"', "holds no triangles"),
    ('file = "garbage.stl"', "holds no triangles"),
    ('file = "flat.obj"', "no usable triangle"),
    ('primitive = "cone"', "must be one of"),
    ('primitive = "box"\nextents = [1, 0, 1]', "every extent must be > 0"),
    ('primitive = "quad"\nsize = [1, 1]\nreflectance = 1.2', "must be <= 1"),
    ('primitive = "quad"\nsize = [1, 1]\nreflectance = -0.1', "must be >= 0"),
    ('primitive = "quad"\nsize = [1, 1]\ntransmittance = [0, 0, 1.5]', "must be <= 1"),
    ('primitive = "quad"\nsize = [1, 1]\nreflectance = 0.5\ntransmittance = 0.6',
     "reflectance + transmittance must be <= 1"),
    ('primitive = "quad"\nsize = [1, 1]\nreflectence = 0.5', "did you mean 'reflectance'"),
    ('primitive = "quad"\nsize = [1, 1]\nfile = "x.obj"', "not both"),
])
def test_bad_mesh_input_is_a_clear_error(tmp_path, mesh, needle):
    (tmp_path / "empty.obj").write_text("")
    (tmp_path / "garbage.stl").write_bytes(b"this is not a mesh\x00\x01\x02")
    (tmp_path / "flat.obj").write_text("v 0 0 0\nv 1 0 0\nv 2 0 0\nf 1 2 3\n")
    p = write(tmp_path, "", f'[[scene.meshes]]\nname = "thing"\n{mesh}\n')
    with pytest.raises(ConfigError) as e:
        load_config(p)
    msg = str(e.value)
    assert needle in msg and str(p) in msg and "thing" in msg


def test_nan_vertices_and_degenerate_faces_warn_naming_what_was_dropped(tmp_path):
    (tmp_path / "part.obj").write_text(
        "v 0 0 0\nv 1 0 0\nv 0 1 0\nv nan 0 1\nv 1 1 0\nv 2 0 0\n"
        "f 1 2 3\nf 1 2 4\nf 1 2 2\nf 2 5 3\nf 1 2 6\n")
    p = write(tmp_path, "", '[[scene.meshes]]\nname = "prop"\nfile = "part.obj"\n')
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        cfg = load_config(p)
    msgs = [str(x.message) for x in w if issubclass(x.category, ConfigWarning)]
    assert len(msgs) == 1
    assert "part.obj" in msgs[0] and "1 face with NaN/inf vertices" in msgs[0]
    assert "2 degenerate faces" in msgs[0] and "kept 2 faces" in msgs[0]
    assert cfg.geometry.mesh.n_faces == 2


def test_bad_scene_fidelity_keys(tmp_path):
    for scene, needle in (('fidelity = "ultra"', "must be one of"),
                          ("samples = 0", "must be >= 1"),
                          ('bounces = "many"', "bounces"),
                          ("tolerance = 1.5", "tolerance")):
        with pytest.raises(ConfigError, match=needle):
            load_config(write(tmp_path, scene))


def test_cli_levels_and_json(tmp_path, capsys):
    p = write(tmp_path, "", FLAG)
    assert main(["predict", str(p), "--fidelity", "shadows", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    under, beside = out["targets"]
    assert under["lux"] == 0.0 and under["lux_err"] == 0.0
    # beside: point source on a plane, E = I h/(h² + r²)^(3/2) with h = 3, r = 2
    assert beside["lux"] == pytest.approx(900 * 3 / 13 ** 1.5, rel=1e-5)
    assert out["fidelity"] == "shadows" and out["explanation"]
    assert main(["predict", str(p), "--tolerance", "0.05", "--explain"]) == 0
    text = capsys.readouterr().out
    assert "chosen:" in text and "shadows:" in text


def test_cli_bad_values_one_line(tmp_path, capsys):
    p = write(tmp_path, "", FLAG)
    assert main(["predict", str(p), "--tolerance", "2"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--tolerance" in err[0]
    assert main(["predict", str(p), "--fidelity", "bounce", "--bounces", "x"]) == 2
    assert "--bounces" in capsys.readouterr().err


def test_cli_without_geometry_keeps_the_core_output(tmp_path, capsys):
    p = write(tmp_path, "")
    assert main(["predict", str(p), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert "explanation" not in out and out["fidelity"] == "direct"


def test_example_configs_load_and_run(capsys):
    root = Path(__file__).resolve().parents[2] / "configs"
    for name in ("set-with-flag.toml", "cyc-room.toml"):
        assert main(["predict", str(root / name), "--fidelity", "shadows", "--json"]) == 0
        out = json.loads(capsys.readouterr().out)
        assert all(np.isfinite(t["lux"]) and t["lux"] >= 0 for t in out["targets"])
