"""`rig apply --recover`: a cue whose commit phase failed halfway is rolled forward on every
lamp it left behind, from the rig's journal; lamps already on the cue are not sent again."""

from __future__ import annotations

import json
import threading

import pytest

from rig.apply import Options, recover_cue
from rig.cli import main
from rig.journal import journal_path, read_journal
from tests.rig_devices.helpers import CUE_NODES, apply_cue
from tests.rig_devices.test_faults import assert_untouched, assert_whole_new, url_of
from tests.rig_devices.test_signals import wait_for


@pytest.fixture(params=["modbus-rtu", "modbus-tcp"])
def server(request):
    return request.getfixturevalue("rtu" if request.param == "modbus-rtu" else "tcp")


def recover(cfg):
    return recover_cue(cfg.sections["rig"], cfg.scene, Options())


def journal_of(cfg) -> dict:
    return read_journal(journal_path([lp.bus for lp in cfg.sections["rig"].lamps.values()]))


def test_a_refused_commit_is_rolled_forward(server, nodes, write_config):
    cfg = write_config(url_of(server))
    f = nodes[2].faults
    f.exception, f.exception_count, f.exception_fc = 4, 100, 6  # back refuses its commit
    res = apply_cue(cfg, CUE_NODES)
    assert not res.success
    assert res.lamps["back"].state == "old cue (commit refused)"
    assert "`rig apply --recover` (same --config and --backend) rolls back forward" \
        in res.message
    assert set(journal_of(cfg)) == {"back"}  # key reported the new cue: not in the journal
    assert_untouched(nodes[2])
    f.clear()  # the fault is mended
    seen_key = nodes[1].faults.requests_seen
    res = recover(cfg)
    assert res.success, res.message
    assert res.message == "recovered: rolled forward: back"
    assert nodes[1].faults.requests_seen == seen_key  # key is on its cue: left alone
    assert_whole_new(nodes[1])
    assert nodes[2].state()["commit_seq"] == 1
    assert {k: nodes[2].state()[k] for k in ("level_target", "cone_target")} == {
        "level_target": 16384, "cone_target": 1500}
    assert journal_of(cfg) == {}
    assert recover(cfg).message.startswith("nothing to recover")


def test_a_commit_lost_in_a_disconnect_is_rolled_forward(server, nodes, write_config):
    cfg = write_config(url_of(server))
    nodes[2].faults.disconnect_after = 4  # identify 2 + stage 2 answered; its commit is lost
    res = apply_cue(cfg, CUE_NODES)
    assert res.lamps["back"].state.startswith("unknown")
    assert set(journal_of(cfg)) == {"back"}
    nodes[2].faults.reconnect()
    res = recover(cfg)
    assert res.success, res.message
    assert_whole_new(nodes[1])
    assert nodes[2].state()["level_target"] == 16384 and nodes[2].state()["commit_seq"] == 1


def test_a_lamp_that_took_the_cue_unseen_is_only_verified(server, nodes, write_config):
    cfg = write_config(url_of(server))
    f = nodes[2].faults  # back acts on its commit, but neither that nor a read-back answers
    f.drop_replies, f.drop_fc = 100, 6
    done = []
    t = threading.Thread(target=lambda: done.append(apply_cue(cfg, CUE_NODES)))
    t.start()
    wait_for(lambda: nodes[2].commit_seq == 1, "back's commit")  # its retries come first
    f.exception, f.exception_count, f.exception_fc = 4, 100, 4
    t.join(60)
    res = done[0]
    assert res.lamps["back"].state == "unknown: the whole old cue or the whole new one"
    assert nodes[2].state()["commit_seq"] == 1  # it did take it
    f.clear()
    writes = nodes[2].writes
    res = recover(cfg)
    assert res.success and res.message == "recovered: already on the cue: back"
    assert nodes[2].writes == writes and nodes[2].state()["commit_seq"] == 1  # nothing sent
    assert res.lamps["back"].state == "new cue"
    assert journal_of(cfg) == {}


def test_rig_apply_recover_on_the_command_line(tcp, nodes, write_config, capsys):
    cfg = write_config(url_of(tcp))
    nodes[2].faults.exception, nodes[2].faults.exception_count = 4, 100
    nodes[2].faults.exception_fc = 6
    assert main(["apply", "--recover", "--config", cfg.path, "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["message"].startswith("nothing to recover")
    apply_cue(cfg, CUE_NODES)
    nodes[2].faults.clear()
    assert main(["apply", "--recover", "--config", cfg.path, "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["success"] and out["lamps"]["back"]["state"] == "new cue"
    assert out["lamps"]["back"]["reported"] == out["lamps"]["back"]["commanded"]


@pytest.mark.parametrize("argv", [["apply", "--config", "X"],
                                  ["apply", "cue.json", "--recover", "--config", "X"],
                                  ["apply", "--recover", "--dry-run", "--config", "X"]])
def test_recover_or_a_settings_file(argv, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert err == "rig: error: rig apply: give a settings file, or --recover (without " \
                  "--dry-run), or --blackout"
