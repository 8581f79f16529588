"""The image tests of test_images.py again on the renderer's numpy path (the reference):
the compiled passes (twin/_native/shade.c) switched off for every test of this module.
test_images.py itself runs on the compiled path when it is built (LAMPRIG_NATIVE=require in
scripts/test makes sure it is)."""

from __future__ import annotations

import pytest

import twin.render
import twin.render.camera
import twin.render.native_path
from tests.render.test_images import *  # noqa: F401,F403  (collected again, numpy path)


@pytest.fixture(autouse=True)
def numpy_path(monkeypatch):
    monkeypatch.setattr(twin.render.native_path, "_C", None)
    monkeypatch.setattr(twin.render.camera, "_C", None)
