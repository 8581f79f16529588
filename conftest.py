"""Suite-wide: the outside-style HIL tests (tests/hil_outside, examples/hil) use the lamprig
pytest plugin through its ``pytest11`` entry point alone, as a user's suite does. Where the
installed lamprig predates the entry point (an editable install made before it existed) they
are skipped with the remedy; CI installs afresh, so there they run."""

from __future__ import annotations

from pathlib import Path

import pytest

OUTSIDE = [Path(__file__).parent / "tests" / "hil_outside", Path(__file__).parent / "examples"]


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    if config.pluginmanager.has_plugin("lamprig"):
        return
    skip = pytest.mark.skip(reason="the lamprig pytest plugin is not registered: reinstall "
                                   "the package (pip install -e .) to get its pytest11 entry "
                                   "point")
    for item in items:
        if any(item.path.is_relative_to(d) for d in OUTSIDE):
            item.add_marker(skip)

