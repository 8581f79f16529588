"""`rig apply` of a settings file that names some lamps leaves the others as the rig holds
them, on the DMX universe too (the frame last sent, kept in $LAMPRIG_STATE_DIR), as on the
Modbus line; a lamp the file names gets the state the file gives it over the config (its
unnamed fields at the config's values, as `rig predict --settings` reads the file).
configs/studio.toml served by `rig sim` on two pseudo-terminals, `rig apply` run twice."""

from __future__ import annotations

import json
import urllib.request

from rig.apply_dmx import memory_path
from rig.cli import main
from tests.support.servers import RigSim

from .test_cli import STUDIO


def test_a_second_cue_keeps_the_lamps_it_does_not_name(tmp_path, capsys):
    with RigSim(STUDIO, "modbus-rtu:pty", "dmx:pty", args=("--control", "127.0.0.1:0")) as sim:
        def apply(lamps: dict) -> None:
            cue = tmp_path / "cue.json"
            cue.write_text(json.dumps({"version": 1, "lamps": lamps}))
            assert main(["apply", str(cue), "--config", STUDIO, "--backend", sim.where["RTU"],
                         "--backend", sim.where["DMX"]]) == 0, capsys.readouterr().err

        def state() -> dict:
            with urllib.request.urlopen(sim.where["CONTROL"] + "/units", timeout=30) as r:
                return json.loads(r.read())

        # B first, nothing sent before: fill (16-bit DMX at ch 1) at its configured 0.6 =
        # 39321 = 153·256 + 153; cyc (8-bit at ch 3) round(0.4·255) = 102
        apply({"key": {"level": 0.6}, "cyc": {"level": 0.4}})
        assert state()["dmx"][0]["channels"][:3] == [153, 153, 102]
        # A: fill at 0.8 = 52428 = 204·256 + 204; key at 0.25 with its cone at 20°
        apply({"fill": {"level": 0.8}, "key": {"level": 0.25, "cone_deg": 20.0}})
        # B again: fill keeps A's 0.8 (it used to go back to its configured 0.6)
        apply({"key": {"level": 0.6}, "cyc": {"level": 0.4}})
        got = state()
        assert got["dmx"][0]["channels"][:3] == [204, 204, 102]
        saved = memory_path(sim.where["DMX"]).read_bytes()  # what the next apply starts from
        assert list(saved[:3]) == [204, 204, 102]
        node = got["units"]["1"]["state"]
        assert node["level"] == 39321  # round(0.6 · 65535)
        # key is named: its cone is the file's state over the config, 25° · 100 steps/°
        assert node["targets"]["cone"] == 2500
        assert got["units"]["2"]["state"]["commit_seq"] == 0  # back never named: never sent
