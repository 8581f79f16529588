"""A compiled kernel older than the Python beside it (its packed lamp row has another width
than twin.direct.PACKED_K) is named at import as a stale build, with the remedy, in one
line: an error under LAMPRIG_NATIVE=require, the numpy kernel and a warning under auto;
never the kernel's first call failing with "pairs: bad lamp index or packed lamp row"."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from twin import native
from twin.direct import PACKED_K

pytest.importorskip("twin._native.shade")
STUDIO = Path(__file__).resolve().parents[2] / "configs" / "studio.toml"
REMEDY = "run `python setup.py build_ext --inplace`"


@pytest.mark.parametrize("name", ["warn", "shade"])
def test_the_built_kernels_read_this_row_width(name, monkeypatch):
    monkeypatch.setenv("LAMPRIG_NATIVE", "require")
    mod = native.load(name, packed_k=PACKED_K)
    assert mod is not None and mod.K == PACKED_K == 44  # warn_kernel.h: TWIN_WARN_K = 44


@pytest.mark.parametrize("name", ["warn", "shade"])
def test_a_stale_build_is_an_error_under_require(name, monkeypatch):
    monkeypatch.setenv("LAMPRIG_NATIVE", "require")
    with pytest.raises(native.StaleBuild) as info:
        native.load(name, packed_k=PACKED_K + 1)  # the Python side grew a column
    msg = str(info.value)
    assert "\n" not in msg and msg.startswith("stale build: ") and REMEDY in msg, msg
    assert f"twin._native.{name} reads packed lamp rows of {PACKED_K} values" in msg
    assert f"twin.direct.PACKED_K is {PACKED_K + 1}" in msg


def test_a_stale_build_falls_back_to_numpy_under_auto(monkeypatch):
    monkeypatch.setenv("LAMPRIG_NATIVE", "auto")
    monkeypatch.setattr(native, "STALE", {})
    with pytest.warns(native.StaleBuildWarning, match="stale build: twin._native.warn"):
        assert native.load("warn", packed_k=PACKED_K - 1) is None
    assert list(native.STALE) == ["twin._native.warn"]


def run(code: str, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True,
                          timeout=300, env={**os.environ,
                                            "LAMPRIG_NATIVE": "require"})


def test_the_import_time_check_names_the_stale_module():
    """The constant changed under an installed build (as after a pull that added a column
    without a rebuild): the render path's import says so, not its first call."""
    p = run("import twin.direct as d; d.PACKED_K += 1; import twin.render.native_path")
    assert p.returncode != 0
    last = p.stderr.strip().splitlines()[-1]
    assert last.startswith("twin.native.StaleBuild: stale build: twin._native.shade"), last
    assert REMEDY in last


def test_the_cli_says_it_in_one_line(tmp_path):
    code = ("import sys, twin.direct as d; d.PACKED_K += 1; from rig.cli import main; "
            "sys.exit(main(sys.argv[1:]))")
    p = run(code, "render", str(STUDIO), "--out", str(tmp_path / "x.png"),
            "--resolution", "8x6")
    err = p.stderr.strip()
    assert p.returncode == 2 and "\n" not in err and "Traceback" not in err, err
    assert err.startswith("rig: error: stale build: twin._native.shade") and REMEDY in err
    assert not (tmp_path / "x.png").exists()


def test_the_cli_notes_a_stale_build_left_for_numpy(monkeypatch, capsys):
    from rig.cli import main

    monkeypatch.setenv("LAMPRIG_NATIVE", "auto")
    monkeypatch.setattr(native, "STALE", {})
    with pytest.warns(native.StaleBuildWarning):
        native.load("warn", packed_k=PACKED_K + 1)
    assert main(["predict", str(STUDIO)]) == 0
    notes = [ln for ln in capsys.readouterr().err.splitlines() if "stale build" in ln]
    assert notes == [f"rig: note: {native.STALE['twin._native.warn']}; running the numpy "
                     "fallback meanwhile"], notes
