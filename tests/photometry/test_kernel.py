"""Table lamps in the illuminance kernel: the compiled and numpy paths against the slow
reference on random scenes (every photometric type, with cones, doors, flaps, attenuation,
colour and levels on top), continuity across symmetry seams and at the poles, and no NaN,
inf or negative light at extremes."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

import twin.direct as direct
from tests.native_paths import both_paths
from tests.photometry.synth import cos_power, write_ies
from twin.direct import pack_lamps, unit_contributions
from twin.photometry import read_photometry
from twin.photometry.table import relative_intensity
from twin.reference import reference_contributions
from twin.scene import Doors, Flaps, Lamp

kernel_path = both_paths(direct, "kernel_path", "twin._native.warn")


@pytest.fixture(scope="module")
def tables(tmp_path_factory):
    d = tmp_path_factory.mktemp("tables")
    v = np.arange(0.0, 180.01, 5.0)
    out = {}
    h = np.arange(0.0, 90.01, 15.0)
    gg = np.radians(v)[None, :]
    quad = 800 * np.abs(np.cos(gg)) ** 2 * (1 + 0.4 * np.cos(2 * np.radians(h))[:, None]
                                             * np.sin(gg))
    out["quadrant"] = read_photometry(write_ies(d / "q.ies", h, v, quad))
    h2 = np.arange(90.0, 270.01, 10.0)
    mir = 500 * (1.2 + np.cos(gg)) * (1 + 0.3 * np.sin(np.radians(h2))[:, None] * np.sin(gg))
    out["90-270"] = read_photometry(write_ies(d / "m.ies", h2, v, mir))
    vb = np.arange(-90.0, 90.01, 10.0)
    hb = np.arange(0.0, 90.01, 10.0)
    flood = 900 * np.cos(np.radians(hb))[:, None] ** 2 * np.cos(np.radians(vb))[None, :] ** 3
    out["B"] = read_photometry(write_ies(d / "b.ies", hb, vb, flood, kind="B"))
    out["A"] = read_photometry(write_ies(d / "a.ies", hb, vb, flood, kind="A"))
    vd = np.arange(0.0, 90.01, 2.5)
    out["rot"] = read_photometry(write_ies(d / "r.ies", np.array([0.0]), vd,
                                           cos_power(3000, 5, vd)[None, :]))
    return out


def _rig(tables, rng) -> list[Lamp]:
    lamps = []
    for i, (name, t) in enumerate(sorted(tables.items())):
        pos = rng.uniform([-3, -3, 2], [3, 3, 5])
        aim = rng.uniform([-1, -1, -1], [1, 1, 0.2])
        extra = [{}, {"cone": 0.9, "cone_soft": 0.1},
                 {"doors": Doors(*np.radians([-40, 35, -30, 45]), soft=0.05)},
                 {"flaps": Flaps(x_min=-1.5, y_max=2.0, soft_m=0.1)},
                 {"attenuation": (0.5, 0.1, 0.05), "color": (1.0, 0.4, 0.2), "level": 0.6}][i % 5]
        lamps.append(Lamp(name=name, position=tuple(pos), aim=tuple(aim),
                          up=tuple(rng.normal(size=3)), intensity_cd=t.peak_cd, photometry=t,
                          radius_m=0.05 * (i % 2), **extra))
    lamps.append(Lamp("warn", (0.0, 0.0, 4.0), (0.1, 0.0, -1.0), 2000.0, concentration=8.0))
    return lamps


def test_paths_match_the_reference(tables, kernel_path):
    rng = np.random.default_rng(7)
    lamps = _rig(tables, rng)
    p = rng.uniform([-5, -5, -1], [5, 5, 6], (3000, 3))
    n = rng.normal(size=(3000, 3))
    n /= np.linalg.norm(n, axis=1)[:, None]
    got = unit_contributions(p, n, pack_lamps(lamps))
    ref = reference_contributions(p, n, lamps)
    assert np.count_nonzero(ref[:, :-1] > 0) > 2000  # the tables lit something
    np.testing.assert_allclose(got, ref, rtol=1e-9, atol=1e-12 * ref.max())
    assert np.all(np.isfinite(got)) and np.all(got >= 0)


def test_extremes_give_finite_non_negative_light(tables, kernel_path):
    lamps = [replace(lp, position=(0.0, 0.0, 0.0)) for lp in _rig(tables, np.random.default_rng(1))]
    p = np.array([[0.0, 0.0, 0.0], [1e-13, 0, 0], [0, 0, 1e12], [0, 0, -1e-300], [1e300, 0, 0]])
    got = unit_contributions(p, None, pack_lamps(lamps))
    assert np.all(np.isfinite(got)) and np.all(got >= 0)


def _ring(t, gamma, c):
    x, y, z = np.sin(gamma) * np.cos(c), np.sin(gamma) * np.sin(c), np.cos(gamma)
    return relative_intensity(t, x, y, z)


@pytest.mark.parametrize("name", ["quadrant", "90-270", "rot"])
def test_continuous_across_seams_and_at_the_poles(tables, name):
    t = tables[name]
    eps = 1e-7
    for seam in np.radians([0.0, 90.0, 180.0, 270.0, 360.0 - 1e-12]):
        for g in np.radians([3.0, 20.0, 47.0, 120.0]):
            a, b = _ring(t, g, seam - eps), _ring(t, g, seam + eps)
            assert abs(a - b) < 1e-5
    for pole in (0.0, math.pi):
        vals = _ring(t, np.full(36, abs(pole - 1e-7)), np.radians(np.arange(0, 360, 10)))
        assert np.ptp(vals) < 1e-5


def test_a_bad_table_offset_is_refused(tables):
    if direct._C is None:
        pytest.skip("the compiled kernel is not built")
    pack = pack_lamps([Lamp("r", (0, 0, 3), (0, 0, -1), 1.0, photometry=tables["rot"])])
    bad = pack.packed.copy()
    names = [nm for nm, w in direct.PACKED_COLUMNS for _ in range(w)]
    bad[0, names.index("table")] = bad.size + 5
    with pytest.raises(ValueError, match="table"):
        direct._C.unit(np.zeros((1, 3)), None, bad, np.empty((1, 1)), 1, 1)
