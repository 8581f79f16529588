"""Every command that reads a user file refuses a bad one with one line naming the file (and
the object and key where there is one), rc 2, no traceback (issue 11 §6): nesting that would
overflow the parser's stack, integers no float holds, directories, FIFOs, devices, non-UTF-8.
All go through rig.userfile, so the same cases are run through every command."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from rig.cli import main
from tests.inputs.conftest import GOOD, assert_one_line_error

LEVEL = "cone_deg = 30.0"  # the line of GOOD's lamp that the bad values replace


def config_commands(cfg: str, good: tuple, out: str) -> dict[str, list[str]]:
    """Every command, reading the config ``cfg``."""
    return {"predict": ["predict", cfg], "plan": ["plan", cfg],
            "apply": ["apply", str(good[1]), "--config", cfg], "run": ["run", cfg],
            "render": ["render", cfg, "--out", out],
            "map": ["map", cfg, "--surface", "g", "--json"],
            "sim": ["sim", cfg, "--listen", "modbus-tcp:127.0.0.1:0"]}


def settings_commands(st: str, good: tuple, out: str) -> dict[str, list[str]]:
    """Every command that reads a settings file, reading ``st``."""
    cfg = str(good[0])
    return {"predict": ["predict", cfg, "--settings", st],
            "apply": ["apply", st, "--config", cfg],
            "render": ["render", cfg, "--settings", st, "--out", out],
            "map": ["map", cfg, "--surface", "g", "--settings", st, "--json"]}


COMMANDS = ("predict", "plan", "apply", "run", "render", "map", "sim")
SETTINGS_COMMANDS = ("predict", "apply", "render", "map")
BIG = "9" * 400

CONFIG_CASES = {  # name: (GOOD with the lamp's LEVEL line replaced, words in the error)
    "toml nested 5000 deep": (LEVEL.replace("30.0", "[" * 5000 + "]" * 5000),
                              ("key 'lamps.cone_deg'", "nested more than 64 levels deep",
                               "line 15, column 76")),
    "inline tables nested 5000 deep": ("flaps = " + "{a = " * 5000 + "1" + "}" * 5000,
                                       ("key 'lamps.flaps'", "nested more than 64")),
    "dotted key 5000 deep": (LEVEL + "\n" + ".".join(["flaps"] * 5000) + " = 1",
                             ("key 'lamps.flaps.flaps.flaps.…'", "nested more than 64")),
    "400-digit integer": (f"cone_deg = {BIG}", ("lamp 'key'", "key 'cone_deg'",
                                                "within ±1.8e308", "an integer of 400 digits")),
    "5000-digit integer": ("cone_deg = " + "9" * 5000, ("not valid TOML", "4300 digits")),
}


@pytest.mark.parametrize("command", COMMANDS)
@pytest.mark.parametrize("case", CONFIG_CASES)
def test_bad_config_in_every_command(tmp_path, capsys, good, command, case):
    line, words = CONFIG_CASES[case]
    cfg = tmp_path / "bad.toml"
    cfg.write_text(GOOD.replace(LEVEL, line))
    out = tmp_path / "x.png"
    code = main(config_commands(str(cfg), good, str(out))[command])
    assert_one_line_error(code, capsys.readouterr().err, "bad.toml", *words)
    assert not out.exists()


SETTINGS_CASES = {
    "json nested 100000 deep": ('{"lamps": {"key": {"level": ' + "[" * 100000 + "]" * 100000
                                + "}}}", ("key 'lamps.key.level'", "nested more than 64",
                                          "line 1, column 90")),
    "400-digit level": ('{"lamps": {"key": {"level": ' + BIG + "}}}",
                        ("lamp 'key'", "key 'level'", "within ±1.8e308")),
    "1e400 level": ('{"lamps": {"key": {"level": 1e400}}}',
                    ("lamp 'key'", "key 'level'", "must be finite")),
    "5000-digit level": ('{"lamps": {"key": {"level": ' + "9" * 5000 + "}}}",
                         ("not valid JSON", "4300 digits")),
    "a string hiding brackets": ('{"lamps": {"key": {"leve[[[[": ' + "[" * 70 + "]" * 70
                                 + "}}}", ("key 'lamps.key.leve[[[['", "nested more")),
}


@pytest.mark.parametrize("command", SETTINGS_COMMANDS)
@pytest.mark.parametrize("case", SETTINGS_CASES)
def test_bad_settings_in_every_command(tmp_path, capsys, good, command, case):
    text, words = SETTINGS_CASES[case]
    st = tmp_path / "bad.json"
    st.write_text(text)
    out = tmp_path / "x.png"
    code = main(settings_commands(str(st), good, str(out))[command])
    assert_one_line_error(code, capsys.readouterr().err, "bad.json", *words)
    assert not out.exists()


def test_nesting_within_the_limit_is_read(tmp_path, capsys, good):
    """64 levels parse and reach the ordinary checks (the limit is not off by one)."""
    st = tmp_path / "deep.json"
    st.write_text('{"lamps": {"key": {"level": ' + "[" * 61 + "]" * 61 + "}}}")
    code = main(["predict", str(good[0]), "--settings", str(st)])
    assert_one_line_error(code, capsys.readouterr().err, "deep.json", "lamp 'key'",
                          "key 'level'", "must be a number, got a list of 1")


def special_files(tmp_path) -> dict[str, tuple[str, str]]:
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    (tmp_path / "dir").mkdir()
    latin = tmp_path / "latin1"
    latin.write_bytes(GOOD.replace('"wall"', '"Wand \xe4"').encode("latin-1"))
    return {"fifo": (str(fifo), "is a FIFO (named pipe), not a file"),
            "directory": (str(tmp_path / "dir"), "is a directory, not a file"),
            "/dev/zero": ("/dev/zero", "is a character device, not a file"),
            "not utf-8": (str(latin), "is not UTF-8 text (byte 0xe4 at offset"),
            "missing": (str(tmp_path / "nope"), "no such file")}


def run_rig(args: list[str], tmp_path) -> tuple[int, str]:
    """A real process, bounded in time: a FIFO must not hang it."""
    return run_rigs([args], tmp_path)[0]


def run_rigs(runs: list[list[str]], tmp_path) -> list[tuple[int, str]]:
    """Real processes started together (the machine's cores share their start-up), each
    bounded in time: a FIFO or /dev/zero must not hang one. (status, stderr) of each."""
    env = {**os.environ, "PYTHONPATH": os.getcwd()}
    procs = [subprocess.Popen([sys.executable, "-m", "rig.cli", *args], stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True, env=env, cwd=tmp_path)
             for args in runs]
    out = []
    try:
        for p in procs:
            _, err = p.communicate(timeout=300)
            out.append((p.returncode, err))
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
                p.wait()
    return out


@pytest.mark.parametrize("kind", ["fifo", "directory", "/dev/zero", "not utf-8", "missing"])
def test_special_files_in_every_command(tmp_path, capsys, good, kind):
    """A FIFO and /dev/zero (which could hang a reader) in real processes; the other kinds
    through rig.cli.main in this one (the same code and message, without 11 start-ups)."""
    path, words = special_files(tmp_path)[kind]
    out = str(tmp_path / "x.png")
    runs = [config_commands(path, good, out)[c] for c in COMMANDS]
    runs += [settings_commands(path, good, out)[c] for c in SETTINGS_COMMANDS]
    if kind in ("fifo", "/dev/zero"):
        for code, err in run_rigs(runs, tmp_path):
            assert_one_line_error(code, err, path, words)
        return
    for args in runs:
        code = main(args)
        assert_one_line_error(code, capsys.readouterr().err, path, words)


def json_file_commands(path: str, good: tuple) -> dict[str, list[str]]:
    """The other JSON files a user gives: readings to calibrate from, a calibration."""
    cfg = str(good[0])
    return {"calibrate --readings": ["calibrate", cfg, "--readings", path],
            "predict --calibration": ["predict", cfg, "--calibration", path]}


@pytest.mark.parametrize("command", ["calibrate --readings", "predict --calibration"])
@pytest.mark.parametrize("case", ["json nested 100000 deep", "5000-digit level"])
def test_bad_readings_and_calibration_files(tmp_path, capsys, good, command, case):
    text, words = SETTINGS_CASES[case]
    st = tmp_path / "bad.json"
    st.write_text(text)
    code = main(json_file_commands(str(st), good)[command])
    assert_one_line_error(code, capsys.readouterr().err, "bad.json", *words)


@pytest.mark.parametrize("command", ["calibrate --readings", "predict --calibration"])
def test_readings_and_calibration_fifo(tmp_path, good, command):
    path, words = special_files(tmp_path)["fifo"]
    code, err = run_rig(json_file_commands(path, good)[command], tmp_path)
    assert_one_line_error(code, err, path, words)
