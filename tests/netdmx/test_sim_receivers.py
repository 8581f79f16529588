"""`rig sim --listen sacn:... --listen artnet:...` fed by independent senders: packets built
by the sacn library (DataPacket), ArtDmx sent by stupidArtnet; ArtPoll discovery."""

from __future__ import annotations

import socket

import pytest

from rig.devices import artnet
from tests.netdmx.conftest import write_config
from tests.netdmx.test_outputs import FRESNEL, WASH
from tests.support.servers import RigSim

sacn = pytest.importorskip("sacn")
stupid = pytest.importorskip("stupidArtnet")


def test_sim_receives_sacn_and_artnet_from_the_libraries(tmp_path):
    cfg = write_config(tmp_path, "sacn:127.0.0.1?universe=7", "artnet:127.0.0.1?universe=0")
    sim = RigSim(cfg, "sacn:127.0.0.1:0", "artnet:127.0.0.1:0", args=("--speed", "1"))
    try:
        s_line, a_line = sim.announced
        assert "universes [7]" in s_line and "universes [0]" in a_line
        sport = int(s_line.split()[1].rsplit(":", 1)[1])
        aport = int(a_line.split()[1].rsplit(":", 1)[1])
        tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        cid = tuple(range(16))
        pkt = sacn.DataPacket(cid=cid, sourceName="console", universe=7,
                              dmxData=tuple(WASH), priority=100, sequence=1)
        tx.sendto(bytes(pkt.getBytes()), ("127.0.0.1", sport))
        line = sim.line("RECV sacn universe 7")
        # by hand from the slots: 153/255 = 0.6; zoom 15 + 133/255 · 48 = 40.035° full →
        # 20.02°; pan 39321/65535 · 450 = 270°, tilt · 300 = 180°
        assert "from console seq 1" in line
        assert "wash: level 0.6000, cone 20.02°, pan 270.00°, tilt 180.00°" in line
        # the pan moves back to 0: the fixture slews (180°/s), it does not jump
        moved = list(WASH)
        moved[0:2] = [0, 0]
        pkt = sacn.DataPacket(cid=cid, sourceName="console", universe=7,
                              dmxData=tuple(moved), priority=100, sequence=2)
        tx.sendto(bytes(pkt.getBytes()), ("127.0.0.1", sport))
        assert "(→ 0.00°)" in sim.line("RECV sacn universe 7")
        tx.close()
        art = stupid.StupidArtnet("127.0.0.1", 0, 512, port=aport)
        art.set(bytearray(FRESNEL + [0] * (512 - len(FRESNEL))))
        art.show()
        line = sim.line("RECV artnet universe 0")
        # colour: W 64/255 = 0.251, R 191/255 + W = 1.000, G 64/255 + W = 0.502, B 0.251
        assert "fresnel: level 0.6000, color 1.000/0.502/0.251" in line
        art.close()
        nodes = artnet.discover("127.0.0.1", aport, timeout_s=3.0, reply_port=0)
        assert [(n.ip, n.port_addresses, n.short_name) for n in nodes] == \
            [("127.0.0.1", (0,), "lamprig sim")]
    finally:
        sim.stop()


def test_rig_run_moving_lights_example_aims_zooms_and_dims(capsys, monkeypatch):
    """configs/moving-lights.toml: the brief is met with the moving light re-aimed (it
    starts straight down), re-zoomed and dimmed, and the device report agrees."""
    import json
    from pathlib import Path

    from rig.cli import main

    monkeypatch.chdir(Path(__file__).resolve().parents[2])
    assert main(["run", "configs/moving-lights.toml", "--backend", "sim", "--json"]) == 0
    res = json.loads(capsys.readouterr().out)
    assert res["success"] and all(n.startswith("sim [") for n in res["notes"])
    wash = res["lamps"]["wash"]
    tw = wash["reported_twin"]
    assert tw == wash["commanded_twin"]
    assert abs(tw["tilt_deg"] - 150.0) > 5.0  # moved off straight down
    assert tw["cone_deg"] != 31.5 or tw["level"] != 0.5
    for name, t in res["targets"].items():
        assert abs(t["lux_from_devices"] - t["wish"]) <= 0.01 * t["wish"], name
