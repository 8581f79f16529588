"""Shared helpers of the geometry tests: both casters, and small scenes with exact answers."""

import pytest

CASTERS = ("numpy", "embree")


@pytest.fixture(params=CASTERS)
def caster_kind(request):
    return request.param
