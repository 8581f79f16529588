"""SIGTERM (what a service manager sends) and Ctrl-C sent to a real `rig apply` process.

The rig is the TCP simulator in this process; a gate holds one reply, so the apply waits at
a chosen request however loaded the machine, and the signal is sent when the nodes
themselves show that the phase has begun."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from tests.rig_devices.helpers import CUE_NODES

ROOT = Path(__file__).resolve().parents[2]


def start_apply(tcp, write_config, tmp_path):
    cfg = write_config(tcp.url + "?timeout=60")
    cue = tmp_path / "cue.json"
    cue.write_text(json.dumps({"lamps": CUE_NODES}), encoding="utf-8")
    return subprocess.Popen([sys.executable, "-m", "rig.cli", "apply", str(cue), "--config",
                             cfg.path, "--json"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, cwd=ROOT)


def wait_for(cond, what: str, timeout: float = 120.0) -> None:
    deadline = time.monotonic() + timeout
    while not cond():
        assert time.monotonic() < deadline, f"never saw {what}"
        time.sleep(0.002)


def gate(node, fc: int) -> threading.Event:
    """Hold ``node``'s replies to function ``fc`` (acted on, not answered) until set."""
    g = threading.Event()
    node.faults.gate, node.faults.gate_fc = g, fc
    return g


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGINT], ids=["SIGTERM", "SIGINT"])
def test_a_signal_during_commit_is_held_until_every_commit_is_sent(tcp, nodes, write_config,
                                                                   tmp_path, signum):
    g = gate(nodes[1], 6)  # key's commit acts, its reply waits: back's commit is not sent
    proc = start_apply(tcp, write_config, tmp_path)
    try:
        wait_for(lambda: nodes[1].commit_seq == 1, "key's commit")
        proc.send_signal(signum)
        time.sleep(0.3)  # the signal is in; the process is still waiting for key's reply
        assert nodes[2].commit_seq == 0
    finally:
        g.set()
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 128 + signum, err
    name = "SIGTERM" if signum == signal.SIGTERM else "Ctrl-C"
    assert f"interrupted ({name}) during commit: every commit was sent first; " \
           "new cue: key, back" in err
    assert "Traceback" not in err
    assert nodes[2].commit_seq == 1  # sent although the signal came first
    lamps = json.loads(out)["lamps"]
    for lamp in lamps.values():  # each lamp's real state, read back after the commits
        assert lamp["state"].startswith("new cue committed")
        assert lamp["reported"] is not None  # filled only from a read-back


def test_sigterm_while_staging_changes_nothing(tcp, nodes, write_config, tmp_path):
    g = gate(nodes[1], 16)  # key's staging write is held
    proc = start_apply(tcp, write_config, tmp_path)
    try:
        wait_for(lambda: nodes[1].writes >= 1, "key's staging write")
        proc.send_signal(signal.SIGTERM)
        out, err = proc.communicate(timeout=120)
    finally:
        g.set()
    assert proc.returncode == 143, err
    assert "interrupted (SIGTERM) before commit: nothing changed on the rig" in err
    assert "Traceback" not in err
    assert nodes[1].commit_seq == 0 and nodes[2].commit_seq == 0
    assert {o["state"] for o in json.loads(out)["lamps"].values()} == {
        "unchanged (cue abandoned before commit)"}


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGINT], ids=["SIGTERM", "SIGINT"])
def test_a_signal_while_reading_the_config_is_one_line(tcp, write_config, tmp_path, signum):
    """rig.cli holds signals from its start; `rig apply` goes on holding them while it
    imports and reads the config: the signal ends it there, one line, exit 2."""
    from tests.rig_devices.test_sim_command import wait_holding

    proc = start_apply(tcp, write_config, tmp_path)
    wait_holding(proc)
    proc.send_signal(signum)
    out, err = proc.communicate(timeout=120)
    if proc.returncode == 2:
        assert out == "" and "Traceback" not in err
        assert err.strip() in ("rig: error: interrupted during start-up; nothing was done",
                               "rig: error: rig apply: interrupted while reading the config; "
                               "nothing was sent")
    else:  # a very fast machine: already applying, the signal handled there
        assert proc.returncode == 128 + signum and "Traceback" not in err
