"""Real published EULUMDAT files against an independent reader (eulumdat-py, imported as
``pyldt``: a pure-Python reader that shares nothing with twin/photometry), and their
integrated flux against what they state.

The comparison, exactly: pyldt parses the file and expands the symmetry into the full
Mc × Ng matrix [cd/klm]; the test scales it by the lamp set's flux / 1000 × the conversion
factor (EULUMDAT's definition of cd) and interpolates it bilinearly in (C, γ) itself
(C wrapping at 360°). Ours is :meth:`PhotometricTable.intensity_cd` at the same angles.
The stated luminaire flux is the lamp set's flux × LORL / 100 (the conversion factor
scales intensities the file was not measured in, so it multiplies the stated flux as well;
it is 1 in all four files)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from tests.photometry.synth import write_ldt
from twin.photometry import read_photometry

pyldt = pytest.importorskip("pyldt")
DATA = Path(__file__).parent / "data"
RNG = np.random.default_rng(1515)
# (file, Isym, lamp set flux [lm]) as the files state them (line 3, line 29)
PUBLISHED = [("zumtobel-tecton.ldt", 4, 5540.0), ("regent-traq.ldt", 2, 4600.0),
             ("tulux-2336.ldt", 4, 1983.0), ("trilux-osido2.ldt", 3, 1800.0)]


def _theirs_cd(path: Path, c_deg: np.ndarray, g_deg: np.ndarray) -> np.ndarray:
    """pyldt's expansion [cd], bilinear here (independent of twin.photometry.table)."""
    ldt = pyldt.LdtReader.read(path)
    h = ldt.header
    full = np.array(ldt.intensities, float) * h.lamp_flux[0] / 1000.0 * h.conv_factor
    c = np.append(np.array(h.c_angles, float), 360.0)  # close the circle at 360 = C0
    full = np.vstack([full, full[:1]])
    g = np.array(h.g_angles, float)
    i = np.clip(np.searchsorted(c, c_deg, side="right") - 1, 0, len(c) - 2)
    j = np.clip(np.searchsorted(g, g_deg, side="right") - 1, 0, len(g) - 2)
    tc = (c_deg - c[i]) / (c[i + 1] - c[i])
    tg = (g_deg - g[j]) / (g[j + 1] - g[j])
    return ((1 - tc) * (1 - tg) * full[i, j] + tc * (1 - tg) * full[i + 1, j]
            + (1 - tc) * tg * full[i, j + 1] + tc * tg * full[i + 1, j + 1])


def _theirs_flux(path: Path) -> float:
    """Φ [lm] of pyldt's matrix by the midpoint rule on its own grid (C uniform, γ cells
    weighted by the exact solid angle of each γ band): a second integration, not ours."""
    ldt = pyldt.LdtReader.read(path)
    h = ldt.header
    full = np.array(ldt.intensities, float) * h.lamp_flux[0] / 1000.0 * h.conv_factor
    g = np.radians(np.array(h.g_angles, float))
    band = 2 * np.pi * (np.cos(g[:-1]) - np.cos(g[1:]))  # solid angle of each γ band [sr]
    cell = 0.5 * (full[:, :-1] + full[:, 1:]).mean(axis=0)
    return float(np.sum(band * cell))


@pytest.mark.parametrize(("name", "isym", "lamp_flux"), PUBLISHED)
def test_published_ldt_agrees_with_pyldt_at_random_angles(name, isym, lamp_flux):
    path = DATA / name
    ldt = pyldt.LdtReader.read(path)
    assert (ldt.header.isym, ldt.header.lamp_flux[0]) == (isym, lamp_flux)
    t = read_photometry(path)
    c = RNG.uniform(0.0, 360.0, 500)
    g = RNG.uniform(0.0, 180.0, 500)
    theirs = _theirs_cd(path, c, g)
    ours = t.intensity_cd(np.radians(c), np.radians(g))
    scale = np.maximum(theirs, 0.01 * t.peak_cd)  # 0.5 % of the value, of 1 % of peak in the dark
    assert np.all(np.abs(ours - theirs) <= 0.005 * scale), np.max(np.abs(ours - theirs) / scale)
    assert np.count_nonzero(theirs > 0.1 * t.peak_cd) > 100  # there was light to compare
    assert t.peak_cd == pytest.approx(theirs.max(), rel=0.2)  # and in the same units (cd)


@pytest.mark.parametrize(("name", "isym", "lamp_flux"), PUBLISHED)
def test_published_ldt_flux_matches_lamp_flux_times_lor(name, isym, lamp_flux):
    path = DATA / name
    t = read_photometry(path)
    lorl = pyldt.LdtReader.read(path).header.lorl  # 100 %; TRILUX 99.9492 %
    stated = lamp_flux * lorl / 100.0
    assert t.measured.flux_lm == pytest.approx(stated, rel=1e-12)
    assert t.flux_lm() == pytest.approx(stated, rel=0.005)
    assert _theirs_flux(path) == pytest.approx(stated, rel=0.005)


def test_a_published_file_with_two_lamp_sets():
    """Tulux 2336 states two lamp sets, 1983 lm and 2643 lm (LORL 100 %), each set's six
    lines together: the second set scales the same cd/klm by its own flux."""
    path = DATA / "tulux-2336.ldt"
    assert pyldt.LdtReader.read(path).header.lamp_flux == [1983.0, 2643.0]
    first, second = read_photometry(path), read_photometry(path, lamp_set=2)
    assert second.measured.flux_lm == 2643.0
    assert second.flux_lm() == pytest.approx(2643.0, rel=0.005)
    assert second.peak_cd == pytest.approx(first.peak_cd * 2643.0 / 1983.0, rel=1e-12)


def test_lamp_sets_are_laid_out_set_by_set(tmp_path):
    """EULUMDAT lines 26a–26f come set by set (as the published Tulux file with two sets
    has them and both pyldt and the eulumdat crate read them): pyldt must find the same
    fluxes our reader scales by."""
    p = write_ldt(tmp_path / "two.ldt", 1, 1, 19, lambda c, g: 100.0 * (g <= 90),
                  sets=((2, 3000.0), (1, 750.0)), lorl=90.0)
    h = pyldt.LdtReader.read(p).header
    assert h.lamp_flux == [3000.0, 750.0] and h.num_lamps == [2, 1]
    first, second = read_photometry(p), read_photometry(p, lamp_set=2)
    assert first.peak_cd == pytest.approx(100.0 * 3000.0 / 1000.0)
    assert second.peak_cd == pytest.approx(100.0 * 750.0 / 1000.0)
    assert second.measured.flux_lm == pytest.approx(750.0 * 0.9)


# An Isym 3 file listed by hand in file order (not by tests/photometry/synth.py): Mc 8
# (Dc 45°), Ng 7 (Dg 30°), so the stored planes are the 1-based indices 3·8/4 + 1 = 7 …
# 7 + 4 = 11 → 7, 8, 1, 2, 3: C270, C315, C0, C45, C90. The distribution
# I = 1000 (1 + 0.8 sin C sin γ) cos γ cd/klm (0 past γ = 90°) is symmetric about the
# C90–C270 plane (sin(180° − C) = sin C), one value at the pole, and bright toward C90
# (846.41 at γ = 60°), dim toward C270 (153.59). Each plane's values at γ = 0, 30, 60, 90,
# 120, 150, 180°, with sin γ cos γ = 0, 0.433013, 0.433013 (γ = 30°, 60°):
HAND_ISYM3_PLANES = {
    270.0: "1000 519.615 153.59 0 0 0 0",     # sin C = −1
    315.0: "1000 621.076 255.051 0 0 0 0",    # sin C = −0.707107
    0.0: "1000 866.025 500 0 0 0 0",          # sin C = 0: cos γ
    45.0: "1000 1110.974 744.949 0 0 0 0",    # sin C = 0.707107
    90.0: "1000 1212.436 846.41 0 0 0 0",     # sin C = 1
}
HAND_ISYM3_HEADER = """hand-listed
1
3
8
45
7
30
report
Isym 3 by hand
HAND-3
hand.ldt
2026-12-21
100
100
50
80
0
0
0
0
0
100
100
1
0
1
1
LED
2000
3000K
80
10
0.5
0.5
0.5
0.5
0.5
0.5
0.5
0.5
0.5
0.5
0
45
90
135
180
225
270
315
0
30
60
90
120
150
180"""


def _hand_isym3(tmp_path: Path) -> Path:
    values = [v for c in (270.0, 315.0, 0.0, 45.0, 90.0) for v in HAND_ISYM3_PLANES[c].split()]
    p = tmp_path / "hand3.ldt"
    p.write_text(HAND_ISYM3_HEADER + "\n" + "\n".join(values) + "\n")
    return p


def _closed_isym3(c_deg, g_deg):
    """The hand file's distribution [cd] (lamp flux 2000 lm):
    2 × 1000 (1 + 0.8 sin C sin γ) cos γ."""
    c, g = np.radians(c_deg), np.radians(g_deg)
    return 2000.0 * (1 + 0.8 * np.sin(c) * np.sin(g)) * np.maximum(np.cos(g), 0.0)


def test_isym_3_stores_c270_through_c0_to_c90(tmp_path):
    """The stored planes run C270 … C0 … C90: C90 (the last stored plane) is the bright one,
    C270 (the first) the dim one, and C180 mirrors C0; pyldt reads the same."""
    p = _hand_isym3(tmp_path)
    t = read_photometry(p)
    on_grid = np.array([[90.0, 60.0], [270.0, 60.0], [0.0, 30.0], [180.0, 30.0],
                        [45.0, 60.0], [135.0, 60.0], [315.0, 30.0], [225.0, 30.0]])
    ours = t.intensity_cd(np.radians(on_grid[:, 0]), np.radians(on_grid[:, 1]))
    np.testing.assert_allclose(ours, _closed_isym3(on_grid[:, 0], on_grid[:, 1]), rtol=1e-5)
    assert ours[0] == pytest.approx(2 * 846.41) and ours[1] == pytest.approx(2 * 153.59)
    # pyldt, an independent reader, on the same file at random angles (and on the grid)
    c, g = RNG.uniform(0.0, 360.0, 400), RNG.uniform(0.0, 180.0, 400)
    theirs = _theirs_cd(p, np.append(c, on_grid[:, 0]), np.append(g, on_grid[:, 1]))
    mine = t.intensity_cd(np.radians(np.append(c, on_grid[:, 0])),
                          np.radians(np.append(g, on_grid[:, 1])))
    np.testing.assert_allclose(mine, theirs, rtol=1e-9, atol=1e-9)
    assert np.count_nonzero(theirs > 0.2 * t.peak_cd) > 100  # there was light to compare
