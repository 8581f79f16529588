"""The CLI and the compiled kernels: a bad LAMPRIG_NATIVE is one line and exit 2; a kernel
that was not built is said (the numpy fallback runs, slower), not hidden."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

from rig.cli import main
from twin import native

STUDIO = Path(__file__).resolve().parents[2] / "configs" / "studio.toml"


def test_bad_native_setting_is_one_line_naming_the_variable():
    env = dict(os.environ, LAMPRIG_NATIVE="fast")
    r = subprocess.run([sys.executable, "-m", "rig.cli", "predict", str(STUDIO)], env=env,
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 2
    assert r.stdout == ""
    assert r.stderr.strip().splitlines() == [
        "rig: error: environment LAMPRIG_NATIVE='fast': expected one of auto, off, require"]


def test_a_kernel_not_built_is_noted_and_the_fallback_still_answers(monkeypatch, capsys):
    monkeypatch.setenv("LAMPRIG_NATIVE", "auto")
    monkeypatch.setattr(native, "MODULES", ("warn", "not_built"))
    assert main(["predict", str(STUDIO)]) == 0
    out, err = capsys.readouterr()
    assert "twin._native.not_built" in err and "numpy fallback" in err
    assert "twin._native.warn" not in err or native.load("warn") is None
    assert "face" in out  # the prediction is printed all the same


def test_no_note_when_the_numpy_path_is_asked_for(monkeypatch, capsys):
    monkeypatch.setenv("LAMPRIG_NATIVE", "off")
    monkeypatch.setattr(native, "MODULES", ("not_built",))
    assert main(["predict", str(STUDIO)]) == 0
    assert "note" not in capsys.readouterr().err
