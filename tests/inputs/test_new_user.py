"""What a new user meets first: `rig render` without --camera, and the plan
report's title."""

from __future__ import annotations

import json
import os
import re

from rig.cli import main

SCENE = """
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

[[targets]]
name = "centre"
position = [0.0, 0.0, 0.0]
lux = 50.0
"""
CAMERAS = """
[[cameras]]
name = "side"
position = [3.0, 0.0, 2.0]
look_at = [0.0, 0.0, 0.0]
resolution = [16, 12]

[[cameras]]
name = "top"
position = [0.0, -3.0, 3.0]
look_at = [0.0, 0.0, 0.0]
resolution = [20, 10]
"""


def test_render_without_camera_uses_the_first_and_says_which(tmp_path, capsys):
    cfg = tmp_path / "c.toml"
    cfg.write_text(SCENE + CAMERAS)
    out = tmp_path / "p.png"
    assert main(["render", str(cfg), "--out", str(out), "--json"]) == 0
    cap = capsys.readouterr()
    got = json.loads(cap.out)
    # the first [[cameras]] table, not the alphabetically first or the last
    assert got["camera"] == "side" and (got["width"], got["height"]) == (16, 12)
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "'side'" in cap.err and "--camera" in cap.err and cap.err.count("\n") == 1


def test_render_without_camera_and_without_cameras_is_one_line(tmp_path, capsys):
    cfg = tmp_path / "c.toml"
    cfg.write_text(SCENE)
    assert main(["render", str(cfg), "--out", str(tmp_path / "p.png")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "c.toml" in err and "key '--camera'" in err
    assert "[[cameras]]" in err and "Traceback" not in err
    assert not (tmp_path / "p.png").exists()


def _title(html: str) -> tuple[str, str]:
    t = re.search(r"<title>(.*?)</title>", html).group(1)
    h = re.search(r"<h1>(.*?)</h1>", html).group(1)
    return t, h


def test_report_title_is_relative_to_the_current_directory(tmp_path, capsys, monkeypatch):
    (tmp_path / "sets").mkdir()
    cfg = tmp_path / "sets" / "studio.toml"
    cfg.write_text(SCENE.split("[[lamps]]")[0].replace("[[scene.meshes]]", "[scene]").replace(
        'name = "floor"\nprimitive = "quad"\nsize = [4.0, 4.0]\nreflectance = 0.5\n', "")
        + "[[lamps]]" + SCENE.split("[[lamps]]")[1])
    monkeypatch.chdir(tmp_path)
    assert main(["plan", str(cfg.absolute()), "--report", "r.html"]) == 0
    title, h1 = _title((tmp_path / "r.html").read_text(encoding="utf-8"))
    assert title == h1 == "Lighting plan — sets/studio.toml"
    # outside the current directory: the file's name only, never the absolute path
    other = tmp_path / "elsewhere"
    other.mkdir()
    monkeypatch.chdir(other)
    assert main(["plan", os.path.join("..", "sets", "studio.toml"), "--report", "r.html"]) == 0
    title, h1 = _title((other / "r.html").read_text(encoding="utf-8"))
    assert title == h1 == "Lighting plan — studio.toml"
    assert str(tmp_path) not in (other / "r.html").read_text(encoding="utf-8")
    capsys.readouterr()


def test_rig_help_gives_each_command_a_whole_sentence():
    """`rig --help` summarises every command in its docstring's first paragraph, whole:
    `serve`'s was cut at its first line break ("... and shows what every change")."""
    from rig.cli import COMMANDS, build_parser

    sub = next(a for a in build_parser([])._actions if a.dest == "command")
    helps = {c.dest: c.help for c in sub._choices_actions}
    assert set(helps) == set(COMMANDS)
    for name, text in helps.items():
        assert text.endswith("."), (name, text)
    assert helps["serve"].endswith("shows what every change does to the light "
                                   "(docs/console.md).")
