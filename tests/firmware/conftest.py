"""The ``start_sim`` fixture: firmware simulators for hardware-in-the-loop tests."""

from __future__ import annotations

from collections.abc import Callable, Iterator

import pytest

from tests.firmware.lampnode_hil import KIND_PARAMS, Sim, missing


@pytest.fixture(params=KIND_PARAMS)
def start_sim(request) -> Iterator[Callable[..., Sim]]:
    """Factory: start_sim(*args, unit=N, pass_unit=True) -> Sim; all are stopped, must exit 0.
    Every test using it runs twice: on the host simulator and on the emulated MCU."""
    why = missing(request.param)
    if why:
        pytest.skip(why)
    sims: list[Sim] = []

    def start(*args: str, unit: int = 1, pass_unit: bool = True) -> Sim:
        sim = Sim(*args, unit=unit, pass_unit=pass_unit, kind=request.param)
        sims.append(sim)
        return sim

    yield start
    codes = [s.stop() for s in sims]
    assert all(c == 0 for c in codes), f"a simulator exited uncleanly: {codes}"
