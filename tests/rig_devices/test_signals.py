"""SIGTERM (what a service manager sends) and Ctrl-C sent to a real `rig apply` process.

The rig is the TCP simulator in this process with slow replies, so each phase lasts long
enough to be hit; the signal is sent when the nodes themselves show the phase has begun."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tests.rig_devices.helpers import CUE_NODES

ROOT = Path(__file__).resolve().parents[2]


def start_apply(tcp, nodes, write_config, tmp_path):  # noqa: ANN001, ANN201
    for n in nodes.values():
        n.faults.delay_s = 0.4  # every reply late (timeout 2 s): the commit phase lasts
    cfg = write_config(tcp.url + "?timeout=2")
    cue = tmp_path / "cue.json"
    cue.write_text(json.dumps({"lamps": CUE_NODES}), encoding="utf-8")
    return subprocess.Popen([sys.executable, "-m", "rig.cli", "apply", str(cue), "--config",
                             cfg.path, "--json"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, cwd=ROOT)


def wait_for(cond, what: str, timeout: float = 60.0) -> None:  # noqa: ANN001
    deadline = time.monotonic() + timeout
    while not cond():
        assert time.monotonic() < deadline, f"never saw {what}"
        time.sleep(0.002)


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGINT], ids=["SIGTERM", "SIGINT"])
def test_a_signal_during_commit_is_held_until_every_commit_is_sent(tcp, nodes, write_config,
                                                                   tmp_path, signum):
    proc = start_apply(tcp, nodes, write_config, tmp_path)
    wait_for(lambda: nodes[1].commit_seq == 1, "key's commit")  # back's is not sent yet
    assert nodes[2].commit_seq == 0
    proc.send_signal(signum)
    out, err = proc.communicate(timeout=60)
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
    proc = start_apply(tcp, nodes, write_config, tmp_path)
    wait_for(lambda: nodes[1].writes >= 1, "key's staging write")
    proc.send_signal(signal.SIGTERM)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 143, err
    assert "interrupted (SIGTERM) before commit: nothing changed on the rig" in err
    assert "Traceback" not in err
    time.sleep(0.5)  # a request already on the wire is answered: still no commit
    assert nodes[1].commit_seq == 0 and nodes[2].commit_seq == 0
    assert {o["state"] for o in json.loads(out)["lamps"].values()} == {
        "unchanged (cue abandoned before commit)"}
