"""The one shared executor: its thread count (LAMPRIG_THREADS, --threads), results in the
order of the items, work really spread over threads, nested loops inline (no deadlock), and
the same numbers from one thread as from two."""

from __future__ import annotations

import os
import subprocess
import sys
import threading
from pathlib import Path

import numpy as np
import pytest

from rig.cli import main
from twin import executor

STUDIO = Path(__file__).resolve().parents[2] / "configs" / "studio.toml"


@pytest.fixture(autouse=True)
def _restore():
    yield
    executor.set_thread_count(None)


def test_thread_count_from_the_environment_and_the_override(monkeypatch):
    monkeypatch.setenv(executor.ENV, "3")
    assert executor.thread_count() == 3
    executor.set_thread_count(1)
    assert executor.thread_count() == 1
    executor.set_thread_count(None)
    monkeypatch.delenv(executor.ENV)
    assert executor.thread_count() == len(os.sched_getaffinity(0))
    for bad in ("0", "two", "-1"):
        monkeypatch.setenv(executor.ENV, bad)
        with pytest.raises(ValueError, match="LAMPRIG_THREADS"):
            executor.thread_count()


def test_items_run_at_once_on_two_threads_and_come_back_in_order():
    executor.set_thread_count(2)
    both = threading.Barrier(2, timeout=20)  # passes only if two items run at the same time
    seen = set()

    def fn(i: int) -> int:
        if i < 2:
            both.wait()
        seen.add(threading.get_ident())
        return i * i

    assert list(executor.map_ordered(fn, range(40))) == [i * i for i in range(40)]
    assert len(seen) == 2 and threading.get_ident() not in seen


def test_one_thread_or_a_worker_runs_inline():
    executor.set_thread_count(2)
    me = threading.get_ident()
    assert set(executor.map_ordered(lambda _: threading.get_ident(), range(5), 1)) == {me}

    def nested(_: int) -> bool:  # a work item's own loop stays on its thread
        mine = threading.get_ident()
        inner = set(executor.map_ordered(lambda _: threading.get_ident(), range(8)))
        return executor.in_worker() and inner == {mine}

    assert all(executor.map_ordered(nested, range(6)))
    executor.set_thread_count(1)
    assert set(executor.map_ordered(lambda _: threading.get_ident(), range(5))) == {me}


def test_a_window_of_fewer_threads_than_the_pool_keeps_order():
    executor.set_thread_count(3)
    running, peak, lock = [0], [0], threading.Lock()

    def fn(i: int) -> int:
        with lock:
            running[0] += 1
            peak[0] = max(peak[0], running[0])
        threading.Event().wait(0.002)
        with lock:
            running[0] -= 1
        return -i

    assert list(executor.map_ordered(fn, range(30), threads=2)) == [-i for i in range(30)]
    assert peak[0] <= 2


def test_the_kernel_and_a_render_give_the_same_numbers_on_one_thread_and_on_two():
    from twin import geometry as geo
    from twin.direct import pack_lamps, unit_contributions
    from twin.render import Camera, RenderOptions, render
    from twin.scene import Lamp, Scene

    rng = np.random.default_rng(3)
    lamps = [Lamp(f"l{i}", tuple(rng.uniform(-3, 3, 3) + [0, 0, 5]), (0.0, 0.0, -1.0), 500.0)
             for i in range(6)]
    pts = rng.uniform(-4, 4, (60_000, 3))
    cam = Camera("c", (0.0, -6.0, 3.0), (0.0, 0.0, 0.0), width=96, height=64)
    floor = geo.quad((20.0, 20.0), geo.SurfaceMaterial(), "floor")
    out = []
    for n in (1, 2):
        executor.set_thread_count(n)
        e = unit_contributions(pts, None, pack_lamps(lamps))
        img = render(Scene(tuple(lamps), ()), floor, cam, RenderOptions(level="shadows"))
        out.append((e, img.luminance))
    assert out[0][0].max() > 0 and out[0][1].max() > 0
    np.testing.assert_array_equal(out[0][0], out[1][0])
    np.testing.assert_array_equal(out[0][1], out[1][1])


def test_cli_threads_option_and_bad_values_are_one_line(capsys, monkeypatch):
    monkeypatch.delenv(executor.ENV, raising=False)
    assert main(["predict", str(STUDIO), "--json", "--threads", "1"]) == 0
    one = capsys.readouterr().out
    assert executor.thread_count() == 1
    executor.set_thread_count(None)
    assert main(["predict", str(STUDIO), "--json"]) == 0
    assert capsys.readouterr().out == one
    assert main(["predict", str(STUDIO), "--threads", "0"]) == 2
    out, err = capsys.readouterr()
    assert out == "" and err.strip().splitlines() == ["rig: error: --threads: must be >= 1, got 0"]
    env = dict(os.environ, LAMPRIG_THREADS="many")
    r = subprocess.run([sys.executable, "-m", "rig.cli", "predict", str(STUDIO)], env=env,
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and r.stdout == ""
    assert r.stderr.strip().splitlines() == [
        "rig: error: environment LAMPRIG_THREADS='many': expected an integer >= 1 "
        "(worker threads)"]
