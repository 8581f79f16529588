"""The ``start_sim`` fixture: firmware simulators for hardware-in-the-loop tests."""

from __future__ import annotations

import os
from collections.abc import Callable, Iterator

import pytest

from tests.firmware.lampnode_hil import REPO, SIM, Sim


@pytest.fixture
def start_sim() -> Iterator[Callable[..., Sim]]:
    """Factory: start_sim(*args, unit=N, pass_unit=True) -> Sim; all are stopped, must exit 0."""
    if not (SIM.is_file() and os.access(SIM, os.X_OK)):
        pytest.skip(f"{SIM.relative_to(REPO)} is not built (scripts/test builds it with cmake)")
    sims: list[Sim] = []

    def start(*args: str, unit: int = 1, pass_unit: bool = True) -> Sim:
        sim = Sim(*args, unit=unit, pass_unit=pass_unit)
        sims.append(sim)
        return sim

    yield start
    codes = [s.stop() for s in sims]
    assert all(c == 0 for c in codes), f"a simulator exited uncleanly: {codes}"
