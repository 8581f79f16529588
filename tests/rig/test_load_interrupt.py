"""Ctrl-C or SIGTERM while `rig predict/plan/render/run` reads its config: held until the
config is read, then one line, exit 2, nothing done — as `rig apply` does.

The signal has to land inside the read: the real `rig` runs in a subprocess whose
``trimesh.load`` (what reads the set's mesh files, inside the config read) first says so on
a pipe and waits for a byte on another; the test sends the signal there, waits until the
kernel has delivered it, and lets the read go on. (Before, SIGINT raised inside the mesh
read, exit 130, a half-read library left behind; SIGTERM killed the process.)"""

from __future__ import annotations

import os
import select
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
CONFIG = ROOT / "configs" / "set-with-flag.toml"  # a mesh from a file: meshes/stool.obj

WRAPPER = """
import os, sys
import trimesh
real = trimesh.load
def paused(*args, **kwargs):
    os.write(int(sys.argv[1]), b"in")
    os.read(int(sys.argv[2]), 1)
    return real(*args, **kwargs)
trimesh.load = paused
from rig.cli import main
sys.exit(main(sys.argv[3:]))
"""


def _pending(pid: int, signum: int) -> bool:
    """Whether ``signum`` is still pending (not yet delivered) in process ``pid``."""
    try:
        status = Path(f"/proc/{pid}/status").read_text()
    except OSError:
        return False
    bits = 0
    for line in status.splitlines():
        if line.startswith(("SigPnd:", "ShdPnd:")):
            bits |= int(line.split()[1], 16)
    return bool(bits >> (signum - 1) & 1)


def _interrupt_during_read(argv: list[str], signum: int) -> tuple[int, str, str]:
    to_test, from_child = os.pipe()
    to_child, from_test = os.pipe()
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    proc = subprocess.Popen([sys.executable, "-c", WRAPPER, str(from_child), str(to_child),
                             *argv], pass_fds=(from_child, to_child), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, cwd=ROOT, env=env)
    os.close(from_child)
    os.close(to_child)
    try:
        ready, _, _ = select.select([to_test], [], [], 300)
        assert ready and os.read(to_test, 2) == b"in", "the config read never began"
        proc.send_signal(signum)
        deadline = time.monotonic() + 120
        while _pending(proc.pid, signum):  # delivered (to a handler, or the default action)
            assert time.monotonic() < deadline, "the signal was never delivered"
            time.sleep(0.002)
        try:
            os.write(from_test, b"g")
        except BrokenPipeError:  # the signal ended it (the old behaviour for SIGTERM)
            pass
        out, err = proc.communicate(timeout=300)
    finally:
        for fd in (to_test, from_test):
            os.close(fd)
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    return proc.returncode, out, err


@pytest.mark.parametrize("command,signum", [
    (["predict"], signal.SIGINT),
    (["predict"], signal.SIGTERM),
    (["plan"], signal.SIGTERM),
    (["render", "--out", "never.png"], signal.SIGINT),
    (["run"], signal.SIGINT),
], ids=["predict-SIGINT", "predict-SIGTERM", "plan-SIGTERM", "render-SIGINT", "run-SIGINT"])
def test_a_signal_while_reading_the_config_is_one_line(command, signum, tmp_path):
    argv = [command[0], str(CONFIG), *[str(tmp_path / a) if a.endswith(".png") else a
                                       for a in command[1:]]]
    code, out, err = _interrupt_during_read(argv, signum)
    assert code == 2, err
    assert err.strip() == (f"rig: error: {CONFIG}: interrupted while reading the config; "
                           "nothing was done")
    assert out == ""
    assert not (tmp_path / "never.png").exists()
