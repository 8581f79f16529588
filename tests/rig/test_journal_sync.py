"""The apply journal reaches the disk before it counts: its data fsynced before the rename
that makes it the journal, the directory fsynced after the rename and after a removal (the
system calls observed through os, the file's content read back at each)."""

from __future__ import annotations

import json
import os

from rig.journal import read_journal, write_journal


def _observe(monkeypatch) -> list[tuple]:
    log: list[tuple] = []
    real_fsync, real_replace, real_unlink = os.fsync, os.replace, os.unlink

    def fsync(fd):
        where = os.readlink(f"/proc/self/fd/{fd}")
        size = os.path.getsize(where) if os.path.isfile(where) else None
        log.append(("fsync", where, size))
        real_fsync(fd)

    def replace(src, dst, *args, **kwargs):
        log.append(("replace", str(src), str(dst)))
        real_replace(src, dst, *args, **kwargs)

    def unlink(p, *args, **kwargs):
        log.append(("unlink", str(p)))
        real_unlink(p, *args, **kwargs)

    monkeypatch.setattr(os, "fsync", fsync)
    monkeypatch.setattr(os, "replace", replace)
    monkeypatch.setattr(os, "unlink", unlink)
    return log


def test_the_journal_is_synced_before_and_after_its_rename(tmp_path, monkeypatch):
    path = tmp_path / "state" / "journal-0123.json"
    lamps = {"key": {"address": 1, "commanded": {"level": 0.8}}}
    log = _observe(monkeypatch)
    write_journal(path, lamps, "studio.toml")
    assert [e[0] for e in log] == ["fsync", "replace", "fsync"], log
    tmp = log[0][1]
    assert tmp.endswith(".tmp") and log[1] == ("replace", tmp, str(path))
    assert log[0][2] == path.stat().st_size > 0  # the whole journal was in it when synced
    assert log[2][1] == str(path.parent)  # the rename made durable
    assert read_journal(path) == lamps
    assert json.loads(path.read_text())["config"] == "studio.toml"
    log.clear()
    write_journal(path, {}, "studio.toml")  # every lamp confirmed: the journal goes
    assert [e[0] for e in log] == ["unlink", "fsync"] and log[1][1] == str(path.parent)
    assert not path.exists()
    log.clear()
    write_journal(path, {}, "studio.toml")  # none to remove: nothing to sync
    assert log == []
