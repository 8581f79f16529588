"""HTP/LTP merging of cues, blackout, and the yoke's pan/tilt ↔ aim, against hand-derived values."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rig.apply_cues import merge_cues
from rig.dmx_fixture import blackout
from twin import yoke as yk
from twin.scene import Doors, LampSetting


def test_htp_on_level_ltp_on_the_rest():
    d1, d2 = Doors(x_min=0.1), Doors(x_min=0.2)
    a = {"key": LampSetting(level=0.8, cone=0.3, aim=(0.0, 0.0, -1.0)),
         "fill": LampSetting(level=0.2)}
    b = {"key": LampSetting(level=0.5, cone=0.2, doors=d1), "fill": LampSetting(doors=d2)}
    got = merge_cues([a, b])
    # key: level max(0.8, 0.5); cone the later cue's; aim only in A; doors only in B
    assert got["key"] == LampSetting(level=0.8, cone=0.2, aim=(0.0, 0.0, -1.0), doors=d1)
    assert got["fill"] == LampSetting(level=0.2, doors=d2)
    back = merge_cues([b, a])  # the other firing order: LTP flips, HTP does not
    assert back["key"] == LampSetting(level=0.8, cone=0.3, aim=(0.0, 0.0, -1.0), doors=d1)
    assert merge_cues([a]) == a and merge_cues([]) == {}


def test_blackout_zeroes_intensity_slots_only():
    got = {"Dimmer": 200, "Pan": 3000, "Zoom": 99}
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
