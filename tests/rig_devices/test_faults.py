"""Every injected fault: the retry that rides it out, or the clear failure and a consistent rig.

"Consistent" is checked on the simulated nodes themselves: a lamp either acted on the commit
(commit_seq 1, every target the commanded one) or not at all (commit_seq 0, power-up
targets) — never part of a cue.
"""

from __future__ import annotations

import os
import signal
import time

import pytest

from rig.interrupts import held
from tests.rig_devices.helpers import CUE_NODES, EXPECT_NODES, apply_cue

DEFAULT_TARGETS = {"level_target": 0, "door_x_min_target": -9000, "cone_target": 3000}


def url_of(srv) -> str:
    return getattr(srv, "url", None) or f"modbus-rtu:{srv.path}?baud=115200"


def assert_whole_new(node) -> None:
    s = node.state()
    exp = EXPECT_NODES[node.unit]
    assert s["commit_seq"] == 1
    assert {k.replace("_pos", "_target").replace("level_out", "level_target"): s[
        k.replace("_pos", "_target").replace("level_out", "level_target")] for k in exp} == {
        k.replace("_pos", "_target").replace("level_out", "level_target"): v
        for k, v in exp.items()}


def assert_untouched(node) -> None:
    s = node.state()
    assert s["commit_seq"] == 0
    assert {k: s[k] for k in DEFAULT_TARGETS} == DEFAULT_TARGETS


@pytest.fixture(params=["modbus-rtu", "modbus-tcp"])
def server(request):
    return request.getfixturevalue("rtu" if request.param == "modbus-rtu" else "tcp")


@pytest.mark.parametrize("fault", [
    {"drop_replies": 1}, {"drop_requests": 2}, {"exception": 6, "exception_count": 2},
    {"exception": 4, "exception_count": 1, "exception_fc": 16},
    {"delay_s": 0.6, "delay_count": 1},
])
def test_transient_faults_are_retried(server, nodes, write_config, fault):
    for k, v in fault.items():
        setattr(nodes[1].faults, k, v)
    res = apply_cue(write_config(url_of(server)), CUE_NODES)
    assert res.success, res.message
    assert res.retries >= 1
    assert_whole_new(nodes[1])
    assert_whole_new(nodes[2])


def test_corrupt_crc_is_discarded_and_retried(rtu, nodes, write_config):
    nodes[2].faults.corrupt_crc = 2
    res = apply_cue(write_config(url_of(rtu)), CUE_NODES)
    assert res.success, res.message
    assert res.retries >= 2 and nodes[2].faults.corrupt_crc == 0
    assert_whole_new(nodes[2])


def test_a_node_that_keeps_refusing_fails_by_name_and_nothing_changes(server, nodes,
                                                                      write_config):
    nodes[2].faults.exception, nodes[2].faults.exception_count = 4, 100
    nodes[2].faults.exception_fc = 16
    res = apply_cue(write_config(url_of(server)), CUE_NODES)
    assert not res.success
    assert "lamp 'back' failed to stage its setpoints" in res.message
    assert "exception 4" in res.message and "no lamp was changed" in res.message
    assert nodes[2].faults.exception_count == 100 - 4  # bounded: 1 try + retries = 3
    assert_untouched(nodes[1])
    assert_untouched(nodes[2])


def test_illegal_value_is_not_retried(rtu, nodes, write_config):
    nodes[1].faults.exception, nodes[1].faults.exception_count = 3, 1
    res = apply_cue(write_config(url_of(rtu)), CUE_NODES)
    assert not res.success
    assert "lamp 'key' failed to identify" in res.message and "exception 3" in res.message
    assert nodes[1].faults.requests_seen == 1  # final: not retried
    assert_untouched(nodes[1])
    assert_untouched(nodes[2])


def test_silent_node_fails_by_name(rtu, nodes, write_config):
    faults = nodes[1].faults
    faults.drop_requests = 100
    seen: list[float] = []  # when each request reached key (all dropped)
    real = faults.classify

    def classify(fc):  # noqa: ANN001, ANN202
        seen.append(time.monotonic())
        return real(fc)

    faults.classify = classify
    res = apply_cue(write_config(url_of(rtu)), CUE_NODES)
    assert not res.success
    assert "lamp 'key' failed to identify" in res.message and "no valid reply" in res.message
    # bounded: 4 tries (retries = 3), each after the last one's 0.2 s timeout, then 0.01 +
    # 0.02 + 0.04 s backoff: 0.67 s from the first to the last. (The whole apply was once
    # held to < 2.0 s of wall time: with its imports and set-up a loaded machine took 2.1-2.4 s
    # in 3 of 4 runs.) The span's bound excludes those, and a 1 s timeout would break it.
    assert len(seen) == 4, seen
    gaps = [b - a for a, b in zip(seen, seen[1:], strict=False)]
    assert min(gaps) >= 0.2, gaps
    assert seen[-1] - seen[0] < 3.0, gaps
    assert_untouched(nodes[2])


def test_stalled_motor_is_reported_others_complete(server, nodes, write_config):
    nodes[1].faults.stall = {"door_x_min"}
    res = apply_cue(write_config(url_of(server)), CUE_NODES)
    assert not res.success
    key = res.lamps["key"]
    assert "failed to move door_x_min: motor stalled at -9000 steps (target -1000)" in key.error
    assert "stall_door_x_min" in key.faults
    assert res.lamps["back"].error is None and res.lamps["back"].state == "new cue"
    s = nodes[1].state()
    assert s["commit_seq"] == 1 and s["door_x_max_pos"] == 1200 and s["cone_pos"] == 3000


def test_disconnect_before_commit_abandons_the_cue(server, nodes, write_config):
    nodes[2].faults.disconnect_after = 2  # identify (FC04 + FC03) answered, then gone
    res = apply_cue(write_config(url_of(server)), CUE_NODES)
    assert not res.success and not res.committed
    assert "lamp 'back' failed to stage" in res.message
    assert_untouched(nodes[1])
    assert_untouched(nodes[2])


def test_disconnect_during_commit_leaves_each_lamp_whole(server, nodes, write_config):
    nodes[2].faults.disconnect_after = 4  # identify 2 + stage 2 answered; its commit is lost
    res = apply_cue(write_config(url_of(server)), CUE_NODES)
    assert not res.success and res.committed
    assert "lamp 'back' failed to commit" in res.message
    assert res.lamps["back"].state.startswith("unknown: the whole old cue or the whole new")
    assert res.lamps["key"].state == "new cue"
    assert_whole_new(nodes[1])
    nodes[2].faults.reconnect()
    assert_untouched(nodes[2])  # it never saw the commit: the whole old cue


def _sigint_on(node, method: str, when) -> list[bool]:  # noqa: ANN001
    """Send this process SIGINT from inside the simulated node (its server thread), the first
    time its ``method`` (write_holding / read_input) acts on a request for which
    ``when(address, words_or_count)`` holds: the interrupt lands at a chosen request of the
    apply. (A timer of 0.25 s did not: on a loaded machine it went off before the apply had
    begun, or in its commit phase.) Returns a list that holds True once it has fired."""
    fired: list[bool] = []
    real = getattr(node, method)

    def hooked(address, arg):  # noqa: ANN001, ANN202
        out = real(address, arg)
        if not fired and when(address, arg):
            fired.append(True)
            os.kill(os.getpid(), signal.SIGINT)
        return out

    setattr(node, method, hooked)
    return fired


def test_ctrl_c_before_commit_changes_nothing(rtu, nodes, write_config):
    cfg = write_config(url_of(rtu))
    key = nodes[1]
    # at key's staged setpoints (the first write that is not its commit): the stage phase
    fired = _sigint_on(key, "write_holding", lambda a, _: a != key.rm.h("commit"))
    with pytest.raises(KeyboardInterrupt, match="before commit: nothing changed on the rig"):
        apply_cue(cfg, CUE_NODES)
    assert fired
    assert_untouched(nodes[1])
    assert_untouched(nodes[2])


def test_ctrl_c_while_moving_leaves_the_whole_cue_committed(rtu, nodes, write_config):
    for n in nodes.values():
        n.time_scale = 0.1  # key's doors take ~5 s: still moving however slow the machine
        n.t = n.now()
    cfg = write_config(url_of(rtu))
    # at the first poll once both lamps have acted on their commits: the await phase (the
    # commit phase only writes)
    fired = _sigint_on(nodes[1], "read_input", lambda a, c: all(
        n.hold[n.rm.h("commit")] == 1 for n in nodes.values()))
    with pytest.raises(KeyboardInterrupt, match="whole new cue committed"):
        apply_cue(cfg, CUE_NODES)
    assert fired
    assert nodes[1].state()["status"] & 1  # still moving to its committed targets
    assert_whole_new(nodes[1])
    assert_whole_new(nodes[2])


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_signals_are_held_until_the_block_ends(signum):
    done = []
    with held() as hits:
        os.kill(os.getpid(), signum)
        time.sleep(0.05)
        done.append("commit of the last lamp")
    assert done == ["commit of the last lamp"] and hits == [signum]


def test_motion_timeout_is_reported(rtu, nodes, write_config):
    for n in nodes.values():
        n.time_scale = 0.01  # far too slow for timeout_s = 0.3
        n.t = n.now()
    cfg = write_config(url_of(rtu), extra="")
    patch = cfg.patch
    object.__setattr__(patch, "timeout_s", 0.3)
    res = apply_cue(cfg, CUE_NODES)
    assert not res.success
    assert "lamp 'key' failed to finish moving/fading within 0.3 s" in res.message
    assert res.lamps["key"].state == "new cue committed; still moving"


def test_a_stall_stays_the_cause_when_the_other_motors_run_out_of_time(rtu, nodes,
                                                                      write_config):
    # the MCU in QEMU under load showed it: a stall judged early was overwritten by the
    # timeout that came later, and the report said "slow" where the node said "stalled"
    for n in nodes.values():
        n.time_scale = 0.05  # the stall latches after 0.4 s; the doors need ~10 s
        n.t = n.now()
    nodes[1].faults.stall = {"door_x_min"}
    cfg = write_config(url_of(rtu), extra="")
    object.__setattr__(cfg.patch, "timeout_s", 1.5)
    res = apply_cue(cfg, CUE_NODES)
    err = res.lamps["key"].error
    assert err.startswith("failed to move door_x_min: motor stalled"), err
    assert err.endswith("failed to finish moving/fading within 1.5 s"), err


# -- a commit phase that fails halfway: each lamp labelled from its commit sequence read back
def test_a_refused_commit_is_the_old_cue(server, nodes, write_config):
    f = nodes[2].faults  # back refuses its commit (FC06) with exception 4, every try
    f.exception, f.exception_count, f.exception_fc = 4, 100, 6
    res = apply_cue(write_config(url_of(server)), CUE_NODES)
    assert not res.success and res.committed
    assert "lamp 'back' failed to commit" in res.message and "exception 4" in res.message
    assert res.lamps["back"].state == "old cue (commit refused)"
    assert res.lamps["key"].state == "new cue"
    assert "new cue: key" in res.message and "old cue: back" in res.message
    assert_whole_new(nodes[1])
    assert_untouched(nodes[2])
    # and what back reports is its real (old) state: power-up level 0, cone 3000 steps
    assert res.lamps["back"].reported["level"] == 0
    assert res.lamps["back"].reported["cone"] == 3000


def test_a_commit_whose_replies_are_all_lost_but_acted_is_the_new_cue(server, nodes,
                                                                       write_config):
    f = nodes[2].faults  # back acts on its commit, but no reply to it ever arrives
    f.drop_replies, f.drop_fc = 100, 6
    res = apply_cue(write_config(url_of(server)), CUE_NODES)
    assert f.drop_replies == 100 - 4  # 1 try + 3 retries, each acted on, none answered
    assert res.success, res.message  # the read-back shows commit 1: its cue is the new one
    assert res.lamps["back"].state == "new cue"
    assert res.lamps["back"].reported == res.lamps["back"].commanded
    assert_whole_new(nodes[2])


def test_an_acknowledged_commit_then_silence_is_the_new_cue(server, nodes, write_config):
    nodes[2].faults.disconnect_after = 5  # identify 2 + stage 2 + commit answered, then gone
    res = apply_cue(write_config(url_of(server)), CUE_NODES)
    assert not res.success
    assert res.lamps["back"].state == "new cue committed; its state could not be read back"
    assert "lamp 'back' failed to report its state after commit" in res.message
    nodes[2].faults.reconnect()
    assert_whole_new(nodes[2])
