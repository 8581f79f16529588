"""The shared starter itself: a child that cannot start is reported with its own error and
is gone; a child whose test fails inside its ``with`` block is stopped all the same."""

from __future__ import annotations

import pytest

from tests.support.servers import REPO, RigSim

STUDIO = REPO / "configs" / "studio.toml"


def test_a_child_that_cannot_start_is_reported_and_gone(tmp_path):
    with pytest.raises(AssertionError) as info:
        RigSim(STUDIO, "modbus-tcp:127.0.0.1:99999", tmp=tmp_path)
    text = str(info.value)
    assert "exited with 2" in text and "port 0..65535" in text, text  # rig sim's own line
    assert list(tmp_path.glob("rig-sim-*.err"))


def test_a_failing_test_still_stops_its_child(tmp_path):
    box = {}
    with pytest.raises(ZeroDivisionError), RigSim(STUDIO, "modbus-tcp:127.0.0.1:0",
                                                  tmp=tmp_path) as sim:
        box["sim"] = sim
        assert sim.where["TCP"].startswith("modbus-tcp:127.0.0.1:")
        assert sim.say("state 1").startswith("STATE {\"units\": {\"1\"")
        1 / 0  # noqa: B018 (the failing test)
    proc = box["sim"].proc
    assert proc.poll() == 0  # stopped by SIGINT: rig sim's clean exit
    assert "simulated rig stopped" in box["sim"].stderr
