"""`rig sim` binding and start-up: every unusable --listen address, a port in use, two
simulators on one port, and Ctrl-C or SIGTERM during start-up each give one line on stderr,
exit status 2 and no traceback. Servers bind 127.0.0.1 only."""

from __future__ import annotations

import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from rig.cli import main

ROOT = Path(__file__).resolve().parents[2]
STUDIO = str(ROOT / "configs" / "studio.toml")
SIM = [sys.executable, "-m", "rig.cli", "sim", STUDIO, "--listen"]


def one_line_error(err: str, *words: str) -> None:
    err = err.strip()
    assert err.count("\n") == 0 and err.startswith("rig: error:"), err
    assert "Traceback" not in err
    for w in words:
        assert w in err, err


@pytest.mark.parametrize("listen,words", [
    ("modbus-tcp:127.0.0.1:99999", ("port 0..65535",)),
    ("modbus-tcp:127.0.0.1:x", ("port 0..65535",)),
    ("modbus-tcp:5020", ("modbus-tcp:HOST:PORT",)),
    ("modbus-tcp:bad..host:5020", ("cannot resolve host 'bad..host'",)),
    ("modbus-tcp:0.0.0.0:5020", ("'0.0.0.0' is not a loopback address", "--allow-remote")),
    ("modbus-tcp:[::]:5020", ("'::' is not a loopback address",)),
    ("modbus-rtu:/dev/ttyS0", ("must be modbus-tcp:HOST:PORT, modbus-rtu:pty or dmx:pty",)),
])
def test_unusable_listen_addresses_are_one_line(capsys, listen, words):
    assert main(["sim", STUDIO, "--listen", listen]) == 2
    one_line_error(capsys.readouterr().err, f"--listen: key '{listen}'", *words)


def test_a_port_in_use_is_one_line(capsys):
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        port = s.getsockname()[1]
        assert main(["sim", STUDIO, "--listen", f"modbus-tcp:127.0.0.1:{port}"]) == 2
    one_line_error(capsys.readouterr().err, f"cannot listen on 127.0.0.1:{port}",
                   "in use")


def holding_signals(pid: int) -> bool:
    """Whether the process catches SIGTERM: Python itself does not, so it does once
    rig.cli's start-up has begun holding signals (before that, the interpreter's own
    start-up cannot be helped: a signal there ends it as Python does)."""
    try:
        status = Path(f"/proc/{pid}/status").read_text()
    except OSError:
        return False
    caught = int(next(ln for ln in status.splitlines() if ln.startswith("SigCgt:")).split()[1],
                 16)
    return bool(caught >> (signal.SIGTERM - 1) & 1)


def wait_holding(proc: subprocess.Popen) -> float:
    """Wait until ``proc`` holds signals; the time it took [s]."""
    t0 = time.monotonic()
    while not holding_signals(proc.pid):
        assert proc.poll() is None and time.monotonic() - t0 < 120
        time.sleep(0.002)
    return time.monotonic() - t0


def start_sim(*listen: str) -> tuple[subprocess.Popen, str, float]:
    """A `rig sim` subprocess serving TCP on a free port: (process, its URL, the time from
    holding signals to serving [s])."""
    proc = subprocess.Popen([*SIM, *listen], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, cwd=ROOT)
    wait_holding(proc)
    t0 = time.monotonic()
    line = proc.stdout.readline().split()
    assert line[:1] == ["TCP"], line
    return proc, line[1], time.monotonic() - t0


def stop(proc: subprocess.Popen) -> str:
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=10)
    assert proc.returncode == 0
    return err


def test_two_simulators_on_one_port():
    first, url, _ = start_sim("modbus-tcp:127.0.0.1:0")
    try:
        second = subprocess.run([*SIM, url], capture_output=True, text=True, timeout=60,
                                cwd=ROOT)
        assert second.returncode == 2 and second.stdout == ""
        one_line_error(second.stderr, f"cannot listen on {url.partition(':')[2]}", "in use")
    finally:
        assert "simulated rig stopped" in stop(first)


def test_allow_remote_on_loopback_serves_without_a_warning():
    proc, url, _ = start_sim("modbus-tcp:127.0.0.1:0", "--allow-remote")
    assert url.startswith("modbus-tcp:127.0.0.1:")
    assert "warning" not in stop(proc)


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_a_signal_during_start_up_is_one_line(signum):
    """Signalled at 10..90 % of a measured start-up (imports, config, binding): each run
    ends in one of two clean ways — still starting: one line, exit 2, nothing served; up
    already (a loaded machine varies): the usual stop. At least 3 land in start-up: if a
    start-up measured at a busy moment made too few of the five do, runs signalled as soon
    as the process holds signals are added (at most 10) until 3 have."""
    proc, _, startup = start_sim("modbus-tcp:127.0.0.1:0")
    stop(proc)
    in_start_up, extra = 0, 10
    fracs = [0.1, 0.3, 0.5, 0.7, 0.9]
    while fracs:
        frac = fracs.pop(0)
        p = subprocess.Popen([*SIM, "modbus-tcp:127.0.0.1:0"], stdout=subprocess.PIPE,
                             stderr=subprocess.PIPE, text=True, cwd=ROOT)
        wait_holding(p)
        time.sleep(frac * startup)
        p.send_signal(signum)
        out, err = p.communicate(timeout=30)
        if out == "":
            assert p.returncode == 2, (frac, p.returncode, err)
            one_line_error(err, "interrupted during start-up")
            in_start_up += 1
        else:
            assert out.startswith("TCP ") and p.returncode == 0, (frac, out, err)
            assert err.strip() == "simulated rig stopped"
        if not fracs and in_start_up < 3 and extra:
            fracs, extra = [0.0], extra - 1
    assert in_start_up >= 3
