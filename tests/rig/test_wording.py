"""Counts in user-visible messages read as English: "1 lamp", "2 lamps", "1 retry"."""

from __future__ import annotations

import json
from pathlib import Path

from rig.apply_dmx import dmx_note
from rig.cli import main
from rig.devices import parse_url
from twin.wording import count

ROOT = Path(__file__).resolve().parents[2]
STUDIO = str(ROOT / "configs" / "studio.toml")


def test_count_singular_plural_and_irregular():
    assert count(1, "packet") == "1 packet"
    assert count(0, "packet") == "0 packets"
    assert count(2, "packet") == "2 packets"
    assert count(1, "retry", "retries") == "1 retry"
    assert count(3, "retry", "retries") == "3 retries"
    assert count(1, "light evaluation") == "1 light evaluation"


def test_dmx_note_says_one_packet():
    note = dmx_note("dmx:/dev/ttyUSB1", parse_url("dmx:/dev/ttyUSB1"), 1)
    assert "(1 packet)" in note and "packets" not in note
    assert "(2 packets)" in dmx_note("dmx:/dev/ttyUSB1", parse_url("dmx:/dev/ttyUSB1"), 2)


def test_apply_of_one_lamp_says_one_lamp(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("LAMPRIG_STATE_DIR", str(tmp_path / "state"))
    cue = tmp_path / "cue.json"
    cue.write_text(json.dumps({"version": 1, "lamps": {"key": {"level": 0.5}}}))
    assert main(["apply", str(cue), "--config", STUDIO, "--backend", "sim?speed=50"]) == 0
    out = capsys.readouterr().out
    assert "applied to 1 lamp; 0 retries;" in out, out
    assert "1 lamps" not in out
