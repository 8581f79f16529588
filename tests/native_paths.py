"""Run a test module on both paths of a twin module: its compiled kernel and the numpy one it
replaces (the reference path), by switching the module's handle to the C extension."""

from __future__ import annotations

from types import ModuleType

import pytest


def both_paths(module: ModuleType, name: str, built: str, attr: str = "_C"):
    """An autouse, module-scoped fixture called ``name``, parametrised "c" / "numpy": "c" runs
    with ``module.<attr>`` as loaded (skipped when ``built`` is not built), "numpy" with None."""
    compiled = getattr(module, attr)

    @pytest.fixture(scope="module", params=["c", "numpy"], autouse=True, name=name)
    def path(request):
        if request.param == "c" and compiled is None:
            pytest.skip(f"{built} is not built (or LAMPRIG_NATIVE=off)")
        with pytest.MonkeyPatch.context() as mp:
            mp.setattr(module, attr, compiled if request.param == "c" else None)
            yield request.param

    return path
