"""The console tests' `rig serve` (the shared starter of tests/support/servers.py with the
state API on top) and the configs they serve."""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from tests.support.servers import REPO, WAIT_S, RigServe

__all__ = ["BULBS", "REPO", "Server", "bulbs_lux", "studio_set_rig"]

# A bare bulb 2 m above a floor target, and a second bulb 2 m aside: every lux by hand.
# E = I f(level) / h² + ambient; the DMX "side" lamp at (2, 0, 2): I f · cos θ / d² with
# d² = 8, cos θ = 2/√8.
BULBS = """
[scene]
ambient_lux = 5.0

[[lamps]]
name = "bulb"
position = [0.0, 0.0, 2.0]
aim = [0.0, 0.0, -1.0]
intensity_cd = 400.0
concentration = 0.0
cone_deg = 80.0
doors_deg = { x_min = -85.0, x_max = 85.0, y_min = -85.0, y_max = 85.0 }
level = 0.5

[[lamps]]
name = "side"
position = [2.0, 0.0, 2.0]
aim = [0.0, 0.0, -1.0]
intensity_cd = 800.0
concentration = 0.0
level = 0.25

[[lamps]]
name = "loose"
position = [0.0, 5.0, 2.0]
aim = [0.0, 0.0, -1.0]
intensity_cd = 100.0
concentration = 0.0
level = 0.0

[[targets]]
name = "floor"
position = [0.0, 0.0, 0.0]
normal = [0.0, 0.0, 1.0]
lux = 55.0

[rig]
timeout_s = 10.0
retries = 2
backoff_s = 0.01

[[rig.lamps]]
lamp = "bulb"
bus = "modbus-rtu:/dev/ttyUSB0?baud=115200"
unit = 1
level_max = 0.9
doors = { steps_per_deg = 100.0, offset = 0, min = -9000, max = 9000 }
cone = { steps_per_deg = 50.0, offset = 0, min = 0, max = 4500 }

[[rig.lamps]]
lamp = "side"
bus = "dmx:/dev/ttyUSB1"
dmx = 1
bits = 16
"""


def bulbs_lux(bulb: float, side: float) -> float:
    """The floor target's illuminance [lx] by hand, at output levels ``bulb`` and ``side``
    (linear dimmers; the 'loose' lamp at level 0)."""
    return 400.0 * bulb / 4.0 + 800.0 * side * (2.0 / 8.0 ** 0.5) / 8.0 + 5.0


def studio_set_rig(dirpath: Path) -> Path:
    """configs/studio-set.toml with the [rig] patch of configs/studio.toml, in ``dirpath``."""
    text = (REPO / "configs" / "studio-set.toml").read_text()
    studio = (REPO / "configs" / "studio.toml").read_text()
    out = dirpath / "studio-set-rig.toml"
    out.write_text(text + "\n" + studio[studio.index("[rig]"):])
    (dirpath / "meshes").symlink_to(REPO / "configs" / "meshes")
    (dirpath / "fixtures").symlink_to(REPO / "configs" / "fixtures")  # photometric files
    return out


class Server(RigServe):
    """`rig serve ARGS --listen 127.0.0.1:0` (tests/support/servers.py) with the console's
    state API on top."""

    def state(self) -> dict[str, Any]:
        return self.ok("GET", "/api/state")

    def wait(self, cond: Callable[[dict[str, Any]], Any], what: str,
             timeout: float = WAIT_S) -> dict[str, Any]:
        """The first state for which ``cond`` holds (polled), else AssertionError."""
        end = time.monotonic() + timeout
        while True:
            s = self.state()
            try:
                if cond(s):
                    return s
            except (KeyError, TypeError):
                pass
            if time.monotonic() > end:
                raise AssertionError(f"timed out waiting for {what}; last state: "
                                     f"{json.dumps(s)[:2000]}")
            time.sleep(0.05)

    def idle(self) -> dict[str, Any]:
        """Wait until no bus has a change waiting or in flight and no fade runs."""
        def quiet(_s):
            st = self.ok("GET", "/api/stats")
            return not any(b["waiting"] for b in st["buses"].values()) and _s["fade"] is None
        self.wait(quiet, "the console to be idle")
        return self.ok("GET", "/api/stats")
