"""Every test under tests/twin runs on both kernels of twin.illuminance: the compiled one
(twin/_native/warn.c) and the numpy one it replaces (the reference path)."""

import pytest

import twin.illuminance as kernel

COMPILED = kernel._C


@pytest.fixture(scope="module", params=["c", "numpy"], autouse=True)
def kernel_path(request):
    """"c" or "numpy": which kernel unit_contributions runs for this module's tests."""
    if request.param == "c" and COMPILED is None:
        pytest.skip("twin._native.warn is not built (or LAMPRIG_NATIVE=off)")
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(kernel, "_C", COMPILED if request.param == "c" else None)
        yield request.param
