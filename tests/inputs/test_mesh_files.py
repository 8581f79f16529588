"""A mesh path that is not a regular file says what it is, without opening it (a FIFO must
not hang the command); an OBJ of random bytes is one line, with or without the optional
charset_normalizer module (issue 11 §6)."""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest

from rig.cli import main
from rig.config import load_config
from tests.inputs.conftest import assert_one_line_error

HEAD = """
[[lamps]]
name = "bulb"
position = [0.0, 0.0, 3.0]
aim = [0.0, 0.0, -1.0]
intensity_cd = 900.0

[[targets]]
name = "under"
position = [0.0, 0.0, 0.0]
"""


def config(tmp_path, mesh_path: str):
    p = tmp_path / "set.toml"
    p.write_text(f'[[scene.meshes]]\nname = "prop"\nfile = "{mesh_path}"\n' + HEAD)
    return p


def special(tmp_path, kind: str) -> tuple[str, str]:
    if kind == "fifo":
        os.mkfifo(tmp_path / "pipe.obj")
        return str(tmp_path / "pipe.obj"), "is a FIFO (named pipe), not a file"
    if kind == "directory":
        (tmp_path / "dir.obj").mkdir()
        return str(tmp_path / "dir.obj"), "is a directory, not a file"
    if kind == "device":
        return "/dev/zero", "is a character device, not a file"
    return str(tmp_path / "nope.obj"), "does not exist"


@pytest.mark.parametrize("kind", ["fifo", "directory", "device", "missing"])
def test_a_mesh_path_that_is_not_a_file_says_what_it_is(tmp_path, kind):
    path, words = special(tmp_path, kind)
    cfg = config(tmp_path, path)
    env = {**os.environ, "PYTHONPATH": os.getcwd()}
    p = subprocess.run([sys.executable, "-m", "rig.cli", "predict", str(cfg)], timeout=60,
                       capture_output=True, text=True, env=env)  # a hang fails, not blocks
    assert_one_line_error(p.returncode, p.stderr, "set.toml", "mesh 'prop'", "key 'file'",
                          f"mesh file '{path}' {words}")


def random_obj(tmp_path) -> None:
    rng = np.random.default_rng(11)
    (tmp_path / "noise.obj").write_bytes(rng.integers(0, 256, 4096, np.uint8).tobytes())


@pytest.mark.parametrize("without_charset_normalizer", [False, True])
def test_an_obj_of_random_bytes_is_one_line(tmp_path, capsys, monkeypatch,
                                            without_charset_normalizer):
    if without_charset_normalizer:  # as on a machine without the optional module
        monkeypatch.setitem(sys.modules, "charset_normalizer", None)
    random_obj(tmp_path)
    code = main(["predict", str(config(tmp_path, "noise.obj"))])
    err = capsys.readouterr().err
    assert_one_line_error(code, err, "set.toml", "mesh 'prop'", "key 'file'", "noise.obj",
                          "is not text (byte 0x", "a .obj file is text")
    assert "charset_normalizer" not in err and "ModuleNotFoundError" not in err


def test_a_latin1_obj_loads_without_charset_normalizer(tmp_path, monkeypatch):
    """Legacy 8-bit text (an accented name in a comment) is still an OBJ; with a material
    library beside it, found relative to the mesh file."""
    monkeypatch.setitem(sys.modules, "charset_normalizer", None)
    (tmp_path / "m").mkdir()
    (tmp_path / "m" / "tri.mtl").write_text("newmtl grey\nKd 0.5 0.5 0.5\n")
    (tmp_path / "m" / "tri.obj").write_bytes(
        "# Tisch f\xfcr die B\xfchne\nmtllib tri.mtl\nv 0 0 0\nv 2 0 0\nv 0 1 0\n"
        "usemtl grey\nf 1 2 3\n".encode("latin-1"))
    geo = load_config(config(tmp_path, "m/tri.obj")).geometry
    assert geo.mesh.n_faces == 1
    tri = geo.mesh.vertices[geo.mesh.faces[0]]
    assert sorted(map(tuple, tri.tolist())) == [(0, 0, 0), (0, 1, 0), (2, 0, 0)]
