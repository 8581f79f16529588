"""`rig fixture FILE` (photometric files) and `rig fixtures import DIR` (OFL profiles) point
to each other when given the other's input, and their help says which is which."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from rig.cli import main

ROOT = Path(__file__).resolve().parents[2]
FIXTURES = ROOT / "configs" / "fixtures"
OFL = FIXTURES / "ofl"


def _error(capsys, argv) -> str:
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "Traceback" not in err
    return err


@pytest.mark.parametrize("what", ["folder", "profile"])
def test_rig_fixture_points_to_fixtures_import(capsys, what):
    target = OFL if what == "folder" else OFL / "arri-l7-c.json"
    err = _error(capsys, ["fixture", str(target)])
    assert err.startswith(f"rig: error: {target}: ")
    assert "use `rig fixtures import DIR`" in err and "Open Fixture Library" in err


@pytest.mark.parametrize("name", ["fresnel-2k.ies", "flood-wide.ldt"])
def test_fixtures_import_points_to_fixture(capsys, name):
    err = _error(capsys, ["fixtures", "import", str(FIXTURES / name)])
    assert f"{FIXTURES / name}: is a photometric file, not a folder of OFL profiles" in err
    assert "use `rig fixture FILE`" in err


def test_fixtures_import_of_a_folder_of_photometric_files(tmp_path, capsys):
    shutil.copy(FIXTURES / "fresnel-2k.ies", tmp_path)
    err = _error(capsys, ["fixtures", "import", str(tmp_path)])
    assert "holds no *.json fixture profile" in err and "use `rig fixture FILE`" in err


def test_the_right_inputs_still_work(capsys):
    assert main(["fixture", str(FIXTURES / "fresnel-2k.ies")]) == 0
    assert main(["fixtures", "import", str(OFL)]) == 0
    capsys.readouterr()


@pytest.mark.parametrize(("argv", "other"), [(["fixture", "--help"], "rig fixtures import DIR"),
                                             (["fixtures", "import", "--help"],
                                              "rig fixture FILE")])
def test_help_names_the_other_command(capsys, argv, other):
    with pytest.raises(SystemExit) as e:
        main(argv)
    assert e.value.code == 0
    out = " ".join(capsys.readouterr().out.split())  # argparse wraps lines
    assert other in out
