"""Two controllers at once: two real `rig apply` processes on one rig. The second is refused
before it sends anything; the lock goes with its holder, even on kill -9."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from rig.buslock import BusBusy, bus_identity, bus_locks, session_locks
from tests.rig_devices.helpers import CUE_NODES
from tests.rig_devices.test_signals import wait_for

ROOT = Path(__file__).resolve().parents[2]
CUE_B = {"key": {"level": 1.0}, "back": {"level": 1.0}}


def apply_proc(cfg, tmp_path: Path, cue: dict, tag: str) -> subprocess.Popen:
    f = tmp_path / f"cue-{tag}.json"
    f.write_text(json.dumps({"lamps": cue}), encoding="utf-8")
    return subprocess.Popen([sys.executable, "-m", "rig.cli", "apply", str(f), "--config",
                             cfg.path, "--json"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, cwd=ROOT)


@contextmanager
def first_apply_held(tcp, nodes, write_config, tmp_path) -> Iterator[tuple]:
    """A first apply, held at its first request (key's identify) until the block ends,
    however slow the machine: it holds its lock meanwhile. Yields (config, process)."""
    gate = threading.Event()
    nodes[1].faults.gate, nodes[1].faults.gate_fc = gate, 4
    cfg = write_config(tcp.url + "?timeout=60")
    a = apply_proc(cfg, tmp_path, CUE_NODES, "a")
    try:
        wait_for(lambda: nodes[1].faults.requests_seen >= 1, "the first apply's identify")
        yield cfg, a
    finally:
        gate.set()


def test_a_second_controller_is_refused_and_sends_nothing(tcp, nodes, write_config, tmp_path):
    with first_apply_held(tcp, nodes, write_config, tmp_path) as (cfg, a):
        b = apply_proc(cfg, tmp_path, CUE_B, "b")
        out_b, err_b = b.communicate(timeout=120)
        seen = [n.faults.requests_seen for n in nodes.values()]
    assert seen == [1, 0]  # b sent nothing: only a's first request reached the rig
    assert b.returncode == 1 and out_b == "", err_b
    err_b = err_b.strip()
    assert err_b.count("\n") == 0 and "Traceback" not in err_b
    assert err_b.startswith(f"rig: error: bus '{tcp.url}?timeout=60' is in use by another "
                            f"controller (pid {a.pid} on ")
    assert ", rig apply, since " in err_b
    assert err_b.endswith("; nothing was sent")
    out_a, err_a = a.communicate(timeout=120)
    assert a.returncode == 0, err_a
    assert json.loads(out_a)["success"]
    assert nodes[1].commit_seq == 1 and nodes[2].commit_seq == 1  # a's cue, committed once
    assert nodes[1].state()["level_target"] == 32768
    assert nodes[2].state()["level_target"] == 16384
    c = apply_proc(cfg, tmp_path, CUE_B, "c")  # once a is done, the next one may go
    c.communicate(timeout=120)
    assert c.returncode == 0
    assert nodes[1].commit_seq == 2 and nodes[1].state()["level_target"] == 65535


def test_the_lock_goes_with_a_killed_holder(tcp, nodes, write_config, tmp_path):
    with first_apply_held(tcp, nodes, write_config, tmp_path) as (cfg, a):
        os.kill(a.pid, signal.SIGKILL)
        a.communicate(timeout=60)
    b = apply_proc(cfg, tmp_path, CUE_B, "b")
    _, err_b = b.communicate(timeout=120)
    assert b.returncode == 0, err_b
    assert nodes[1].commit_seq == 1 and nodes[1].state()["level_target"] == 65535


def test_one_bus_spelled_two_ways_is_one_lock(tmp_path, rtu):
    link = tmp_path / "line"
    link.symlink_to(rtu.path)
    a, b = f"modbus-rtu:{rtu.path}?baud=115200", f"modbus-rtu:{link}?baud=9600"
    assert bus_identity(a) == bus_identity(b)
    assert bus_identity("modbus-tcp:localhost:5020") == bus_identity(
        "modbus-tcp:127.0.0.1:5020?timeout=1") or bus_identity(
        "modbus-tcp:localhost:5020").endswith("::1:5020")
    assert bus_identity("sim?speed=5") is None
    with bus_locks([a]):
        t0 = time.monotonic()
        try:
            with bus_locks([b]):
                raise AssertionError("the second lock was granted")
        except Exception as exc:  # noqa: BLE001
            assert type(exc).__name__ == "BusBusy" and f"bus '{b}' is in use" in str(exc)
        assert time.monotonic() - t0 < 0.5  # refused at once, not after waiting
    with bus_locks([b]):  # released with the block
        pass


def _refused_elsewhere(url: str) -> bool:
    """Whether another thread's apply on ``url`` is refused now (BusBusy)."""
    got = []

    def other():
        try:
            with bus_locks([url]):
                got.append(False)
        except BusBusy:
            got.append(True)

    t = threading.Thread(target=other)
    t.start()
    t.join(30)
    return got == [True]


def test_sessions_and_applies_nest_in_one_thread(tmp_path):
    """bus_locks and session_locks (one context manager since the fold): a session inside
    an apply's block, an apply inside a session and a session inside a session take no lock
    twice (a second flock of one file in one process would refuse itself); every lock is
    held by the outermost block and dropped with it."""
    a, b = "modbus-tcp:127.0.0.1:5901", "modbus-tcp:127.0.0.1:5902"
    with bus_locks([a]):
        with session_locks([a, b], "calibration"):
            with bus_locks([a, b]), session_locks([b], "closed loop"):
                assert _refused_elsewhere(a) and _refused_elsewhere(b)
            assert _refused_elsewhere(b)
        assert _refused_elsewhere(a) and not _refused_elsewhere(b)  # b was the session's
    assert not _refused_elsewhere(a)
    with session_locks([a], "calibration"):
        with bus_locks([a]):
            pass
        assert _refused_elsewhere(a)  # the apply inside did not drop the session's lock
    assert not _refused_elsewhere(a)
