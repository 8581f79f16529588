"""The calibration fits a table lamp's aim error: readings simulated by hand from the closed
form I0 cos^c ψ of the file (ψ from the true, tilted aim), never from the twin."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tests.photometry.synth import cos_power, write_ies
from twin.calibration import Measurement, Readings, fit
from twin.photometry import read_photometry
from twin.scene import Lamp, Scene

I0, C, H = 6000.0, 8.0, 3.0
LAMP = np.array([0.3, -0.2, H])


def _truth_lux(p: np.ndarray, aim: np.ndarray, gain: float) -> np.ndarray:
    """g I0 cos^c ψ cos θ / d² on the floor (normal +z), ψ from ``aim``."""
    d = p - LAMP
    r = np.linalg.norm(d, axis=1)
    cpsi = np.clip((d @ aim) / r, 0.0, 1.0)
    return gain * I0 * cpsi ** C * (-d[:, 2] / r) / r ** 2


@pytest.mark.parametrize(("ax", "ay"), [(2.0, -1.5), (-3.0, 0.5)])
def test_a_table_lamps_aim_error_is_recovered(tmp_path, ax, ay):
    v = np.arange(0.0, 90.01, 0.5)
    t = read_photometry(write_ies(tmp_path / "cos8.ies", np.array([0.0]), v,
                                  cos_power(I0, C, v)[None, :]))
    lamp = Lamp("spot", tuple(LAMP), (0.0, 0.0, -1.0), t.peak_cd, up=(0.0, 1.0, 0.0),
                concentration=0.0, photometry=t)
    # the nominal frame by hand: z = aim = -Z, y = up = +Y, x = y × z = -X; the true aim
    # tilted by (ax, ay) toward x and y (the parameters' definition)
    x, y, z = np.array([-1.0, 0, 0]), np.array([0, 1.0, 0]), np.array([0, 0, -1.0])
    true = z + math.tan(math.radians(ax)) * x + math.tan(math.radians(ay)) * y
    true /= np.linalg.norm(true)
    rng = np.random.default_rng(21)
    pts = np.column_stack([rng.uniform(-1.2, 1.2, 60) + LAMP[0],
                           rng.uniform(-1.2, 1.2, 60) + LAMP[1], np.zeros(60)])
    u = 0.02
    exact = _truth_lux(pts, true, 0.9)
    lux = exact * (1 + u * rng.standard_normal(len(pts)))
    ms = tuple(Measurement(0, f"point {i}", tuple(p), (0.0, 0.0, 1.0), float(e), u)
               for i, (p, e) in enumerate(zip(pts, lux, strict=True)))
    res = fit(Scene((lamp,), (), ambient_lux=0.0), Readings(({},), ms))
    assert res.success, res.message
    got = {p.name: p for p in res.parameters if p.lamp == "spot"}
    for name, want in (("aim_x_deg", ax), ("aim_y_deg", ay), ("gain", 0.9)):
        p = got[name]
        assert p.fitted, (name, p.reason)
        assert 0 < p.std < (0.3 if name != "gain" else 0.02), (name, p.std)
        assert abs(p.value - want) <= 3 * p.std, (name, p.value, p.std, want)
