"""An output file gets the format its extension names, or a one-line refusal before any work:
`--out x.txt` used to get PNG bytes (render, map) or a traceback (fixture --plot)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from PIL import Image

from rig.cli import main

ROOT = Path(__file__).resolve().parents[2]
SET = str(ROOT / "configs" / "studio-set.toml")
STUDIO = str(ROOT / "configs" / "studio.toml")
IES = str(ROOT / "configs" / "fixtures" / "cyc-asym.ies")
RENDER = ["render", SET, "--camera", "main", "--resolution", "48x27"]
MAP = ["map", SET, "--surface", "stage", "--spacing", "1.0"]


def refused(capsys, argv: list[str], option: str, ext: str, out: Path) -> None:
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    assert f"key '{option}'" in err and ext in err, err
    assert not out.exists()


@pytest.mark.parametrize("name,ext", [("x.txt", ".txt"), ("preview", "no extension"),
                                      ("x.json", ".json")])
def test_render_refuses_a_name_that_is_no_picture_format(tmp_path, capsys, name, ext):
    out = tmp_path / name
    refused(capsys, [*RENDER, "--out", str(out)], "--out", ext, out)


def test_render_writes_the_format_the_extension_names(tmp_path, capsys):
    for name, fmt in (("p.jpg", "JPEG"), ("p.PNG", "PNG"), ("p.tif", "TIFF")):
        out = tmp_path / name
        assert main([*RENDER, "--out", str(out)]) == 0
        with Image.open(out) as im:
            assert im.format == fmt and im.size == (48, 27)
            text = {"JPEG": lambda: im.info.get("comment", b"").decode(),
                    "PNG": lambda: im.text.get("Description", ""),
                    "TIFF": lambda: im.tag_v2.get(270, "")}[fmt]()
            assert "white = " in text and "camera main" in text  # the exposure stated
    assert "p.jpg: 48x27" in capsys.readouterr().out


def test_map_figure_formats_and_refusals(tmp_path, capsys):
    pdf, svg = tmp_path / "m.pdf", tmp_path / "m.svg"
    assert main([*MAP, "--out", str(pdf)]) == 0 and main([*MAP, "--out", str(svg)]) == 0
    assert pdf.read_bytes().startswith(b"%PDF-")
    assert b"<svg" in svg.read_bytes()[:2000]
    capsys.readouterr()
    refused(capsys, [*MAP, "--out", str(tmp_path / "m.txt")], "--out", ".txt",
            tmp_path / "m.txt")
    refused(capsys, [*MAP, "--csv", str(tmp_path / "m.json")], "--csv", "JSON",
            tmp_path / "m.json")


def test_fixture_plot_refuses_in_one_line_and_writes_svg(tmp_path, capsys):
    refused(capsys, ["fixture", IES, "--plot", str(tmp_path / "p.txt")], "--plot", ".txt",
            tmp_path / "p.txt")
    assert main(["fixture", IES, "--plot", str(tmp_path / "p.svg")]) == 0
    assert b"<svg" in (tmp_path / "p.svg").read_bytes()[:2000]


@pytest.mark.parametrize("argv,option,ext", [
    (["plan", SET, "--out", "{d}/plan.png"], "--out", "PNG"),
    (["plan", SET, "--report", "{d}/r.json"], "--report", "JSON"),
    (["calibrate", STUDIO, "--sequence", "--out", "{d}/s.csv"], "--out", "CSV"),
    (["sim", STUDIO, "--listen", "modbus-tcp:127.0.0.1:0", "--log", "{d}/t.json"], "--log",
     "JSON"),
    (["serve", STUDIO, "--listen", "127.0.0.1:0", "--cues", "{d}/c.toml"], "--cues", "TOML"),
])
def test_data_outputs_refuse_another_formats_extension(tmp_path, capsys, argv, option, ext):
    argv = [a.format(d=tmp_path) for a in argv]
    refused(capsys, argv, option, ext, Path(argv[argv.index(option) + 1]))


def test_data_outputs_take_text_names_without_a_format(tmp_path, capsys):
    out = tmp_path / "plan"  # no extension: text is text (so is /dev/stdout)
    assert main(["plan", SET, "--out", str(out)]) == 0
    assert "lamps" in json.loads(out.read_text())


def test_api_save_refuses_too(tmp_path):
    import rig

    img = rig.render(rig.load(SET), camera="main", resolution="16x9")
    with pytest.raises(rig.ConfigError, match=r"\.txt is not a picture format"):
        img.save(tmp_path / "x.txt")
    assert not (tmp_path / "x.txt").exists()
