"""`rig plan --report`: a single self-contained HTML file with the plan's numbers and the
pictures embedded; and the progress bar's terminal rules."""

from __future__ import annotations

import base64
import io
import json
import re

from rig.cli import main
from rig.progress import Progress

CONFIG = """
[scene]
fidelity = "shadows"

[[scene.meshes]]
name = "floor"
primitive = "quad"
size = [4.0, 4.0]
reflectance = 0.4

[[lamps]]
name = "top"
position = [0.0, 0.0, 3.0]
aim = [0.0, 0.0, -1.0]
intensity_cd = 1000.0
concentration = 2.0

[[lamps]]
name = "side"
position = [2.0, 0.0, 2.0]
aim_at = [0.0, 0.0, 0.0]
intensity_cd = 1000.0

[[targets]]
name = "centre"
position = [0.0, 0.0, 0.0]
lux = 150.0

[[targets]]
name = "edge"
position = [1.0, 0.0, 0.0]
lux = 120.0

[[cameras]]
name = "cam"
position = [0.0, -3.0, 2.0]
look_at = [0.0, 0.0, 0.0]
resolution = [48, 32]
exposure = "auto"

[[grids]]
name = "patch"
mesh = "floor"
spacing = 0.5
"""


def test_report_is_one_self_contained_file(tmp_path, capsys):
    cfg = tmp_path / "p.toml"
    cfg.write_text(CONFIG)
    rep = tmp_path / "r.html"
    out = tmp_path / "s.json"
    assert main(["plan", str(cfg), "--out", str(out), "--report", str(rep)]) == 0
    settings = json.loads(out.read_text())
    text = rep.read_text(encoding="utf-8")
    assert text.startswith("<!DOCTYPE html>")
    # nothing outside the file: no links, scripts or remote images
    assert not re.search(r"""(src|href)\s*=\s*["'](?!data:)""", text)
    assert "<script" not in text and "<link" not in text
    imgs = re.findall(r'src="data:image/png;base64,([A-Za-z0-9+/=]+)"', text)
    assert len(imgs) == 2  # one map, one preview
    for b in imgs:
        assert base64.b64decode(b)[:8] == b"\x89PNG\r\n\x1a\n"
    for name in ("centre", "edge", "150.0 lx", "120.0 lx"):  # targets and their wishes
        assert name in text
    for name, st in settings["lamps"].items():
        assert f"{100 * st['level']:.1f} %" in text and name in text
    assert "U<sub>0</sub>" in text and "cd/m²" in text


def test_report_write_error_is_one_line(tmp_path, capsys):
    cfg = tmp_path / "p.toml"
    cfg.write_text(CONFIG)
    assert main(["plan", str(cfg), "--report", str(tmp_path / "no" / "r.html")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "cannot write" in err


class FakeTTY(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_progress_only_on_a_terminal_and_only_when_slow():
    quiet = io.StringIO()
    p = Progress("x", stream=quiet, delay_s=0.0)
    p.update(1, 2)
    assert quiet.getvalue() == ""  # not a terminal
    tty = FakeTTY()
    p = Progress("x", stream=tty, delay_s=0.0, min_interval_s=0.0)
    p.update(1, 2)
    assert "50%" in tty.getvalue() and "#" in tty.getvalue()
    p.close()
    assert tty.getvalue().endswith("\r\033[K")
    tty2 = FakeTTY()
    p = Progress("x", stream=tty2, delay_s=60.0)
    p.update(1, 2)
    assert tty2.getvalue() == ""  # fast work shows no bar
    off = FakeTTY()
    Progress("x", stream=off, enabled=False, delay_s=0.0).update(1, 2)  # --json
    assert off.getvalue() == ""


def test_pictures_use_the_level_the_plan_was_predicted_at(tmp_path, capsys):
    """The table and the pictures compare like with like: --fidelity direct gives previews
    without shadow rays even though the config's [scene] asks for shadows."""
    cfg = tmp_path / "p.toml"
    cfg.write_text(CONFIG)
    for level in ("direct", "shadows"):
        rep = tmp_path / f"{level}.html"
        assert main(["plan", str(cfg), "--fidelity", level, "--report", str(rep)]) == 0
        text = rep.read_text(encoding="utf-8")
        assert f"fidelity {level};" in text
        assert f"predicts with the {level} model; the maps and previews below use the same" \
            in text
