"""`rig map` / `rig predict` on Dask (issue 17): the same CSV as in this process, bit for bit
(the bounce level included); a worker killed mid-run does not lose the map; an unreachable
scheduler is a one-line error; Ctrl-C leaves no process behind. One LocalCluster (real
worker processes on 127.0.0.1) serves the module; `--scheduler local:2` starts its own."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

pytest.importorskip("distributed")
import psutil  # noqa: E402  (comes with distributed)
from distributed import Client, LocalCluster  # noqa: E402

from rig import api  # noqa: E402
from rig.cli import main  # noqa: E402
from rig.config import load_config  # noqa: E402

#: under pytest-xdist (scripts/test: --dist loadgroup) on one worker: one dask LocalCluster in all
pytestmark = pytest.mark.xdist_group("scale.test_cluster")

ARENA = "configs/arena.toml"
COARSE = ["--surface", "arena-floor-coarse", "--fidelity", "bounce", "--samples", "4",
          "--bounces", "2"]
ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def wait_for(cond, timeout=120.0, what="condition"):
    t0 = time.monotonic()
    while not cond():
        if time.monotonic() - t0 > timeout:
            raise AssertionError(f"timed out waiting for {what}")
        time.sleep(0.05)


@pytest.fixture(scope="module")
def cluster():
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                      dashboard_address=":0") as lc, Client(lc) as client:
        yield lc.scheduler_address, client


@pytest.fixture(scope="module")
def in_process(tmp_path_factory):
    out = tmp_path_factory.mktemp("map") / "here.csv"
    assert main(["map", ARENA, *COARSE, "--csv", str(out)]) == 0
    text = out.read_text()
    rows = [r.split(",") for r in text.splitlines()[1:]]
    lux = np.array([float(r[7]) for r in rows])
    err = np.array([float(r[8]) for r in rows])
    assert len(rows) == 128 and lux.max() > 100 and np.mean(err > 0) > 0.5  # sampled
    assert np.all(np.isfinite(lux)) and np.all(np.isfinite(err))
    return text


def test_local_2_gives_the_in_process_csv(tmp_path, in_process):
    out = tmp_path / "dask.csv"
    assert main(["map", ARENA, *COARSE, "--csv", str(out), "--scheduler", "local:2",
                 "--chunk", "9"]) == 0
    assert out.read_text() == in_process


def test_a_killed_worker_does_not_lose_the_map(cluster):
    """Through an address (tcp://127.0.0.1:PORT), in 43 chunks of 3 points."""
    address, client = cluster
    cfg = load_config(ARENA)
    opts = dict(fidelity="bounce", samples=4, bounces=2)
    here = api.grid_map(cfg, "arena-floor-coarse", **opts)
    done: list[int] = []
    out: dict = {}

    def run():
        out["map"] = api.grid_map(cfg, "arena-floor-coarse", **opts, scheduler=address,
                                  chunk=3, progress=lambda d, t: done.append(d))

    th = threading.Thread(target=run)
    th.start()
    wait_for(lambda: len(done) >= 1, what="the first chunk")
    pids = list(client.run(os.getpid).values())
    assert len(done) < 43, "the map finished before a worker could be killed"
    os.kill(pids[0], signal.SIGKILL)
    th.join(timeout=600)
    assert not th.is_alive()
    res, ref = out["map"].result, here.result
    assert np.array_equal(res.lux, ref.lux, equal_nan=True)
    assert np.array_equal(res.lux_err, ref.lux_err, equal_nan=True)
    wait_for(lambda: not _alive(pids[0]), timeout=30, what="the killed worker to be gone")


def test_predict_on_the_cluster_gives_the_in_process_numbers(cluster, capsys):
    address, _ = cluster
    cfg = load_config("configs/cyc-room.toml")
    here = api.predict(cfg, fidelity="bounce", tolerance=0.1)
    there = api.predict(cfg, fidelity="bounce", tolerance=0.1, scheduler=address)
    assert np.array_equal(here.prediction.lux, there.prediction.lux)
    assert np.array_equal(here.prediction.lux_err, there.prediction.lux_err)
    assert there.prediction.fidelity == "bounce"


def test_an_unreachable_scheduler_is_a_one_line_error(capsys):
    assert main(["map", ARENA, *COARSE, "--csv", os.devnull,
                 "--scheduler", "tcp://127.0.0.1:9"]) == 1
    err = capsys.readouterr().err.strip()
    assert err.startswith("rig: error: cannot reach the Dask scheduler at tcp://127.0.0.1:9")
    assert "\n" not in err and "Traceback" not in err


@pytest.mark.parametrize("bad", ["local:0", "local:x", "somewhere"])
def test_a_bad_scheduler_names_the_option(capsys, bad):
    assert main(["map", ARENA, *COARSE, "--csv", os.devnull, "--scheduler", bad]) == 2
    err = capsys.readouterr().err
    assert "--scheduler" in err and "Traceback" not in err


def test_ctrl_c_cancels_and_leaves_no_process_behind(tmp_path):
    env = {**os.environ, "PYTHONPATH": ROOT}
    proc = subprocess.Popen(
        [sys.executable, "-m", "rig.cli", "map", ARENA, "--surface", "arena-floor",
         "--fidelity", "bounce", "--csv", str(tmp_path / "x.csv"), "--scheduler", "local:2",
         "--chunk", "64"], cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    me = psutil.Process(proc.pid)
    seen: set[int] = set()

    def workers_up() -> bool:
        kids = me.children(recursive=True)
        seen.update(k.pid for k in kids)
        busy = [k for k in kids if _cpu(k) > 0.05]
        return len(kids) >= 2 and len(busy) >= 1
    try:
        wait_for(workers_up, timeout=180, what="the local cluster's workers at work")
        seen.update(k.pid for k in me.children(recursive=True))
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, err.decode()[-2000:]
    assert b"rig: interrupted" in err
    wait_for(lambda: not [p for p in seen if _alive(p)], timeout=60,
             what="the cluster's processes to end")
    assert not (tmp_path / "x.csv").exists()


def _cpu(p: psutil.Process) -> float:
    try:
        t = p.cpu_times()
        return t.user + t.system
    except psutil.Error:
        return 0.0


def _alive(pid: int) -> bool:
    try:
        return psutil.Process(pid).status() != psutil.STATUS_ZOMBIE
    except psutil.Error:
        return False


def _square_or_fail(x: int) -> int:
    if x < 0:
        raise ValueError(f"chunk {x} failed")
    time.sleep(0.001 * (x % 7))  # finish out of order
    return x * x


def test_every_finished_chunk_comes_back_once_and_an_error_raises(cluster):
    """twin.cluster.finished: each of 300 futures exactly once with its own result (the
    as_completed(with_results=True) loop it replaces once yielded 48 of 49 and waited for
    ever; that race is not reproducible on demand, this pins the contract instead); a
    failed task raises its error."""
    from twin.cluster import finished

    _, client = cluster
    futures = [client.submit(_square_or_fail, i, pure=False) for i in range(300)]
    got = {f.key: r for f, r in finished(client, futures)}
    assert len(got) == 300
    assert sorted(got.values()) == [i * i for i in range(300)]
    assert all(got[f.key] == i * i for i, f in enumerate(futures))
    bad = [client.submit(_square_or_fail, i, pure=False) for i in (1, -1, 2)]
    with pytest.raises(ValueError, match="chunk -1 failed"):
        list(finished(client, bad))
