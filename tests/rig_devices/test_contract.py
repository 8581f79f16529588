"""One contract, every backend: the same cue over the in-process sim, Modbus RTU on a pty,
Modbus TCP (our simulator's server), DMX through a simulated Enttec widget on a pty, and
DMX over sACN and Art-Net to loopback, received by the sacn and stupidArtnet libraries.

Each test checks what the *receiving* side holds (simulated node registers, the widget's
universe) against hand-derived device values, not only what the controller believes."""

from __future__ import annotations

import os
import time

import pytest

from rig.devices.dmx import enttec_frame
from rig.devices.sim import SIM_LINES, SIM_UNIVERSES
from rig.errors import LimitError
from tests.rig_devices.conftest import SPEED
from tests.rig_devices.helpers import CUE_DMX, CUE_NODES, EXPECT_DMX, EXPECT_NODES, apply_cue

BACKENDS = ["sim", "modbus-rtu", "modbus-tcp", "sim-dmx", "dmx", "sacn", "artnet"]


class Rig:
    """A config patched onto one backend and a view of what the receivers hold."""

    def __init__(self, cfg, kind, read, traffic, backends=()):
        self.cfg, self.kind, self.read, self.traffic = cfg, kind, read, traffic
        self.backends = backends

    def apply(self, cue: dict):
        return apply_cue(self.cfg, cue, backends=self.backends)


@pytest.fixture(params=BACKENDS)
def rig(request, write_config, nodes):
    name = request.param
    if name == "sim":
        cfg = write_config(f"sim?speed={SPEED:g}")

        def read():
            return {u: n.state() for u, n in SIM_LINES[f"sim?speed={SPEED:g}"].items()}
        yield Rig(cfg, "modbus", read, lambda: sum(
            n.faults.requests_seen for n in SIM_LINES.get(f"sim?speed={SPEED:g}", {}).values()))
    elif name in ("modbus-rtu", "modbus-tcp"):
        srv = request.getfixturevalue("rtu" if name == "modbus-rtu" else "tcp")
        url = (f"modbus-rtu:{srv.path}?baud=115200" if name == "modbus-rtu" else srv.url)
        cfg = write_config(url)
        yield Rig(cfg, "modbus", lambda: {u: n.state() for u, n in nodes.items()},
                  lambda: sum(n.faults.requests_seen for n in nodes.values()))
    elif name == "sim-dmx":
        cfg = write_config("sim", kind="dmx")
        yield Rig(cfg, "dmx", lambda: SIM_UNIVERSES["sim"].channels,
                  lambda: SIM_UNIVERSES["sim"].frames if "sim" in SIM_UNIVERSES else 0)
    elif name in ("sacn", "artnet"):
        yield from _net_rig(name, write_config)
    else:
        w = request.getfixturevalue("widget")
        cfg = write_config(f"dmx:{w.path}", kind="dmx")

        marks = [0]  # the frames universe() wrote, left out of the traffic count

        def universe():
            # The widget parses in its own thread, in order: once a frame written after the
            # apply (label 3: not a DMX packet, counted as bad) is counted, the frame flushed
            # at commit has been parsed. (A fixed 0.1 s was all a loaded machine got.)
            bad, marks[0] = w.bad, marks[0] + 1
            fd = os.open(w.path, os.O_RDWR | os.O_NOCTTY)
            try:
                os.write(fd, enttec_frame(3, b""))
                end = time.monotonic() + 30.0
                while w.bad == bad:
                    assert time.monotonic() < end, "the widget did not parse a frame in 30 s"
                    time.sleep(0.01)
            finally:
                os.close(fd)
            return w.universe
        yield Rig(cfg, "dmx", universe, lambda: w.packets + w.bad - marks[0])


class _Heard:
    """What an independent receiver library heard: the last universe and a packet count."""

    def __init__(self) -> None:
        self.data, self.n, self.seen = bytearray(512), 0, 0

    def take(self, data) -> None:
        self.data = bytearray(data) + bytearray(512 - len(data))
        self.n += 1

    def read(self) -> bytearray:
        """The universe once the packets after the last read have arrived and stopped."""
        deadline = time.monotonic() + 20.0
        while self.n == self.seen and time.monotonic() < deadline:
            time.sleep(0.02)
        last = -1
        while last != self.n and time.monotonic() < deadline:
            last = self.n
            time.sleep(0.3)
        self.seen = self.n
        return self.data


def _net_rig(name: str, write_config):
    from tests.netdmx.conftest import artnet_bound, free_udp_port

    port, heard = free_udp_port(), _Heard()
    if name == "sacn":
        sacn = pytest.importorskip("sacn")
        rx = sacn.sACNreceiver(bind_address="127.0.0.1", bind_port=port)
        rx.register_listener("universe", lambda p: heard.take(p.dmxData), universe=1)
        rx.start()
        url = f"sacn:127.0.0.1:{port}?universe=1"
    else:
        stupid = pytest.importorskip("stupidArtnet")
        rx = stupid.StupidArtnetServer(port=port)
        rx.register_listener(universe=0, callback_function=lambda data: heard.take(data))
        artnet_bound(rx, port)
        url = f"artnet:127.0.0.1:{port}?universe=0"
    try:
        yield Rig(write_config(url, kind="dmx"), "dmx", heard.read, lambda: heard.n)
    finally:
        rx.stop() if name == "sacn" else rx.close()


def expect(rig: Rig, state) -> None:
    if rig.kind == "modbus":
        for unit, exp in EXPECT_NODES.items():
            got = {k: state[unit][k] for k in exp}
            assert got == exp, f"unit {unit}"
    else:
        assert {ch: state[ch - 1] for ch in EXPECT_DMX} == EXPECT_DMX


def cue(rig: Rig) -> dict:
    return CUE_NODES if rig.kind == "modbus" else CUE_DMX


def test_cue_reaches_the_devices(rig):
    res = rig.apply(cue(rig))
    assert res.success, res.message
    expect(rig, rig.read())
    for name, o in res.lamps.items():
        assert o.reported == o.commanded, name
        assert o.state == "new cue"


def test_second_cue_moves_on_and_commits_again(rig):
    assert rig.apply(cue(rig)).success
    res = rig.apply({"key": {"level": 1.0}})
    assert res.success, res.message
    st = rig.read()
    if rig.kind == "modbus":
        assert st[1]["level_out"] == 65535 and st[1]["commit_seq"] == 2
        # fields the cue leaves alone take the config's values: cone 25°, doors -20°...
        assert st[1]["cone_pos"] == 2500 and st[1]["door_x_min_pos"] == -2000
        assert st[2]["commit_seq"] == 1  # back was not part of the second cue
    else:
        # DMX has no read-back, but the frame last sent is known (this host's memory of
        # the bus, the simulated universe's own): a lamp outside the cue keeps the previous
        # cue's 0.25 -> 64, as a Modbus node does, not its configured 0.7 -> 178
        assert st[0] == 0xFF and st[1] == 0xFF and st[4] == 64


def assert_counter_counts(rig: Rig, before: int) -> None:
    """The traffic counter is live: a real apply moves it (so "nothing sent" means it)."""
    assert rig.apply(cue(rig)).success
    deadline = time.monotonic() + 2.0
    while rig.traffic() == before and time.monotonic() < deadline:
        time.sleep(0.02)  # the pty widget's thread parses the frame
    assert rig.traffic() > before


def test_limits_refused_before_anything_is_sent(rig):
    before = rig.traffic()
    bad = {"key": {"level": 0.5, "cone_deg": 75.0}}
    with pytest.raises(LimitError, match="lamp 'key'.*cone_deg"):
        rig.apply(bad)
    time.sleep(0.1)
    assert rig.traffic() == before
    assert_counter_counts(rig, before)


def test_dry_run_sends_nothing_and_lists_requests(rig):
    before = rig.traffic()
    res = apply_cue(rig.cfg, cue(rig), backends=rig.backends, dry_run=True)
    time.sleep(0.1)
    assert rig.traffic() == before
    text = "\n".join(res.requests)
    if rig.kind == "modbus":
        # key: level 32768, doors -1000 (=64536) 1200 -800 (=64736) 900, cone 3000, then
        # fade 200, speed 20000, accel 60000 from [rig]
        assert "unit 1 (key): FC16 write holding 0..8 = [32768, 64536, 1200, 64736, 900, " \
               "3000, 200, 20000, 60000]" in text
        assert "FC06 write holding 9" in text
    else:
        assert "ch 1..4 = [128, 0, 128, 0] (key); ch 5..5 = [64] (back)" in text
    assert_counter_counts(rig, before)
