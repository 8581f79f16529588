"""The lamprig pytest plugin: fixtures that start a simulated lamp rig for your tests.

Registered through the ``pytest11`` entry point, so installing lamprig is enough::

    def test_my_console_recovers(lamp_rig_sim):
        rig = lamp_rig_sim("configs/studio.toml", listen="modbus-tcp")
        rig.faults(unit=1, drop_replies=2)
        my_console.send_cue(host=rig.host, port=rig.port)
        assert rig.state(unit=1)["level"] == 32768
        assert rig.log.requests(unit=1, function=16)

``lamp_rig_sim`` starts the Python simulators, ``lampnode_firmware`` the firmware simulator
(built on first use); both are factories that return a :class:`rig.hil.SimRig` and stop
every rig they started when the test ends, passed or failed. See docs/hil.md.

This module is imported by every pytest run where lamprig is installed: it imports nothing
heavy until a fixture is used.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path

import pytest

from rig.hil.handle import SimRig, start_rig

RigFactory = Callable[..., SimRig]


def _factory(tmp_path_factory: pytest.TempPathFactory, firmware: Path | None
             ) -> Iterator[RigFactory]:
    rigs: list[SimRig] = []

    def start(config: str | os.PathLike[str], listen: str | Sequence[str] = "modbus-tcp", *,
              truth: str | os.PathLike[str] | None = None, faults: Sequence[str] = (),
              seed: int = 0, speed: float = 1.0, pace: bool = False) -> SimRig:
        rig = start_rig(config, listen, tmp_path_factory.mktemp("lamp-rig-sim"), faults=faults,
                        truth=truth, seed=seed, speed=speed, pace=pace, firmware=firmware)
        rigs.append(rig)
        return rig

    try:
        yield start
    finally:
        for rig in rigs:
            rig.stop()


@pytest.fixture
def lamp_rig_sim(tmp_path_factory: pytest.TempPathFactory) -> Iterator[RigFactory]:
    """Start the Python simulators of a rig config: ``lamp_rig_sim(config,
    listen="modbus-tcp" | "modbus-rtu" | "dmx" | a list of them, truth=None, faults=(),
    seed=0, speed=1.0, pace=False)`` → :class:`rig.hil.SimRig`.

    TCP listens on a free loopback port (``rig.host``, ``rig.port``), RTU and DMX on
    pseudo-terminals (``rig.pty``, ``rig.dmx_pty``). ``faults``: `--fault` specs set
    before it serves (``"unit=1 drop_replies=2"``); ``truth``: a config of the physical
    rig the simulated sensors read (default: the config itself); ``seed``: sensor noise and
    drop rates; ``speed``: node time per wall-clock second; ``pace``: model RTU line
    timing. Every rig started is stopped after the test."""
    yield from _factory(tmp_path_factory, None)


@pytest.fixture
def lampnode_firmware(tmp_path_factory: pytest.TempPathFactory) -> Iterator[RigFactory]:
    """As :func:`lamp_rig_sim`, but the config's Modbus lamp nodes are the firmware
    simulator (lampnode-sim, the real firmware core; built with cmake on first use into a
    cache directory, skipped with the reason when no compiler or cmake is present). The
    same handle; the differences from Python nodes are listed in docs/hil.md."""
    from rig.hil.firmware_build import firmware_simulator

    found = firmware_simulator()
    if found.path is None:
        if found.skip:
            pytest.skip(f"lampnode_firmware: {found.why}")
        pytest.fail(f"lampnode_firmware: {found.why}", pytrace=False)
    yield from _factory(tmp_path_factory, found.path)
