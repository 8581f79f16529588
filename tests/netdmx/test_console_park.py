"""The console (`rig serve`) and the patch agree on park and blackout, checked on the DMX
slots the in-process simulated universes receive (values by hand).

The console's park (a lamp's level, issue 14) holds whatever faders and cues do, as
Eos/grandMA park. The patch's park (slot values) merges with the console's output by
default (issue 16: HTP on intensity) and holds with ``park_mode = "hold"``. The blackout
wins over every park (docs/rig.md says why this differs from Eos). Wash (Robin 600, mode
"3rd") Dimmer is slot 15 of its sACN universe, fresnel (L7-C) Dimmer slot 1 of its Art-Net
universe, parked by the patch at 100. By hand: wash parked in the console at 0.2 → 0.2 ·
255 = 51 under its fader 0.9 (229.5 → 230); fresnel fader 0.9 → 230 (merge: HTP with 100
→ 230; hold: 100), fader 0.2 → 51 (merge: 100; hold: 100); blackout → 0 on both dimmers,
the wash's pan/tilt slots unchanged.
"""

from __future__ import annotations

import time

import pytest

from rig.config import load_config
from rig.console.service import Console
from rig.devices.sim import SIM_UNIVERSES
from tests.netdmx.conftest import write_config


def _until(check, what: str) -> None:
    end = time.monotonic() + 60
    while not check():
        assert time.monotonic() < end, f"timed out waiting for {what}"
        time.sleep(0.02)


@pytest.mark.parametrize("mode", ["merge", "hold"])
def test_console_park_holds_and_blackout_wins_over_both_parks(tmp_path, ports, mode):
    sp, ap = ports
    sacn_url, art_url = f"sacn:127.0.0.1:{sp}?universe=7", f"artnet:127.0.0.1:{ap}?universe=0"
    extra = 'park = { "Dimmer" = 100 }\n' + (f'park_mode = "{mode}"\n' if mode == "hold" else "")
    path = write_config(tmp_path, sacn_url, art_url, extra=extra)
    c = Console(load_config(path), str(tmp_path / "rig.cues.json"), ("sim",))
    c.start()

    def slot(url: str, ch: int) -> int | None:
        u = SIM_UNIVERSES.get(url)
        return None if u is None or not u.frames else u.channels[ch - 1]

    try:
        c.park("wash", 0.2)
        c.set_lamp("wash", {"level": 0.9})
        c.set_lamp("fresnel", {"level": 0.9})
        high = 230 if mode == "merge" else 100
        _until(lambda: slot(sacn_url, 15) == 51 and slot(art_url, 1) == high,
               "the console's park to hold over the fader, the patch's to merge or hold")
        c.set_lamp("fresnel", {"level": 0.2})
        _until(lambda: slot(art_url, 1) == 100, "the patch's park over a fader at 51")
        assert slot(sacn_url, 15) == 51
        pan_tilt = bytes(SIM_UNIVERSES[sacn_url].channels[:4])
        c.set_blackout(True)
        _until(lambda: slot(sacn_url, 15) == 0 and slot(art_url, 1) == 0, "the blackout")
        assert bytes(SIM_UNIVERSES[sacn_url].channels[:4]) == pan_tilt
        c.set_blackout(False)
        _until(lambda: slot(sacn_url, 15) == 51 and slot(art_url, 1) == 100,
               "the parks back after the blackout")
    finally:
        c.close()
