"""HTP/LTP merging, blackout, and the yoke's pan/tilt ↔ aim, against hand-derived values."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rig.dmx_fixture import blackout, merge
from twin import yoke as yk


def test_htp_on_intensity_ltp_on_the_rest():
    cue1 = {"Dimmer": 200, "Pan": 1000, "Zoom": 10}
    cue2 = {"Dimmer": 120, "Pan": 3000}
    park = {"Dimmer": 150, "Zoom": 99}
    got = merge([cue1, cue2, park], {"Dimmer"})
    assert got == {"Dimmer": 200, "Pan": 3000, "Zoom": 99}
    assert merge([cue2, cue1], {"Dimmer"}) == {"Dimmer": 200, "Pan": 1000, "Zoom": 10}
    assert blackout(got, {"Dimmer"}) == {"Dimmer": 0, "Pan": 3000, "Zoom": 99}


def _yoke():
    r = math.radians
    return yk.make_yoke((0, 0, -1), (1, 0, 0), (0.0, r(450)), (0.0, r(300)))


def test_yoke_aim_by_hand():
    y = _yoke()
    r = math.radians
    # home (225°, 150°): straight down; tilt +90° at pan home: along zero = +x
    assert np.allclose(yk.aim(y, r(225), r(150)), (0, 0, -1))
    assert np.allclose(yk.aim(y, r(225), r(240)), (1, 0, 0))
    # pan +90° turns right-handed about (0, 0, -1): +x → n × e1 = (0, -1, 0)
    assert np.allclose(yk.aim(y, r(315), r(240)), (0, -1, 0))


@pytest.mark.parametrize("pan, tilt", [(225, 150), (270, 180), (10, 290), (440, 20)])
def test_yoke_angles_round_trip_and_derivatives(pan, tilt):
    y = _yoke()
    p, t = math.radians(pan), math.radians(tilt)
    d = yk.aim(y, p, t)
    back = yk.angles(y, d, near=(p, t))
    assert back is not None and np.allclose(yk.aim(y, *back), d, atol=1e-12)
    dp, dt = yk.aim_derivatives(y, p, t)
    h = 1e-6
    assert np.allclose(dp, (yk.aim(y, p + h, t) - yk.aim(y, p - h, t)) / (2 * h), atol=1e-8)
    assert np.allclose(dt, (yk.aim(y, p, t + h) - yk.aim(y, p, t - h)) / (2 * h), atol=1e-8)


def test_yoke_unreachable():
    assert yk.angles(_yoke(), (0, 0, 1)) is None  # 180° off the axis; tilt reaches 150°
