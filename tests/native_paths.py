"""Run a test module on both paths of a twin module: its compiled kernel and the numpy one it
replaces (the reference path), by switching the module's handle to the C extension."""

from __future__ import annotations

from types import ModuleType

import pytest


def both_paths(module: ModuleType, name: str, built: str, attr: str = "_C",
               also: tuple[ModuleType, ...] = ()):
    """An autouse, module-scoped fixture called ``name``, parametrised "c" / "numpy": "c" runs
    with ``module.<attr>`` as loaded (skipped when ``built`` is not built), "numpy" with None.
    ``also``: more modules whose ``<attr>`` switches with it (code that calls several
    kernels)."""
    modules = (module, *also)
    compiled = [getattr(m, attr) for m in modules]

    @pytest.fixture(scope="module", params=["c", "numpy"], autouse=True, name=name)
    def path(request):
        if request.param == "c" and any(c is None for c in compiled):
            pytest.skip(f"{built} is not built (or LAMPRIG_NATIVE=off)")
        with pytest.MonkeyPatch.context() as mp:
            for m, c in zip(modules, compiled, strict=True):
                mp.setattr(m, attr, c if request.param == "c" else None)
            yield request.param

    return path
