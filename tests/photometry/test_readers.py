"""The readers against an independent one (photompy) on real published files and synthetic
files of every symmetry, against closed forms where photompy cannot read a file, and the flux
each file states."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from tests.photometry.synth import cos_power, write_ies, write_ldt
from twin.photometry import PhotometryError, read_measured, read_photometry

photompy = pytest.importorskip("photompy")
DATA = Path(__file__).parent / "data"
RNG = np.random.default_rng(15)


def _theirs(path: Path):
    """photompy's bilinear intensity on its own expansion of the file."""
    f = (photompy.LDTFile if path.suffix == ".ldt" else photompy.IESFile).read(str(path))
    return f.photometry.expanded(), f


def _compare(path: Path, n: int = 400, factor: float = 1.0) -> int:
    """Ours vs photompy at n random (C, γ) in photompy's range: within 0.5 % of the value
    (0.5 % of the peak where the value is under 1 % of it); returns the count compared."""
    exp, _ = _theirs(path)
    t = read_photometry(path)
    th = RNG.uniform(exp.thetas[0], exp.thetas[-1], n)
    ph = RNG.uniform(exp.phis[0], exp.phis[-1], n)
    theirs = exp.get_intensity(th, ph) * factor
    ours = t.intensity_cd(np.radians(ph), np.radians(th))
    scale = np.maximum(np.abs(theirs), 0.01 * t.peak_cd)
    assert np.all(np.abs(ours - theirs) <= 0.005 * scale), np.max(np.abs(ours - theirs) / scale)
    assert np.count_nonzero(theirs > 0.05 * t.peak_cd) > n // 10  # something was compared
    return n


@pytest.mark.parametrize("name", ["bega-50988.ies", "ushio-b1.ies"])
def test_real_files_agree_with_photompy(name):
    assert _compare(DATA / name) == 400


def test_real_files_flux_matches_what_they_state():
    # BEGA's [LAMP] line: "1218 lm,14 W" (absolute photometry: lumens -1)
    bega = read_photometry(DATA / "bega-50988.ies")
    assert bega.flux_lm() == pytest.approx(1218.0, rel=0.005)
    # Ushio: [_TOTALLUMINAIRELUMENS] 91.6, stated for the values before the multiplier 1.32
    ushio = read_photometry(DATA / "ushio-b1.ies")
    assert ushio.measured.flux_lm == 91.6
    assert ushio.flux_lm() / 1.32 == pytest.approx(91.6, rel=0.005)


def _asym(h_deg, v_deg):
    """A smooth asymmetric Type C distribution [cd], one value at the pole:
    (1 + (0.5 cos C + 0.2 sin 2C) sin γ) I0 cos^3 γ."""
    c, s = np.radians(h_deg)[:, None], np.sin(np.radians(v_deg))[None, :]
    return (1 + (0.5 * np.cos(c) + 0.2 * np.sin(2 * c)) * s) * cos_power(800.0, 3, v_deg)[None, :]


@pytest.mark.parametrize("last", [90.0, 180.0, 360.0])
def test_type_c_symmetries_agree_with_photompy(tmp_path, last):
    h = np.arange(0.0, last + 1e-9, 15.0)
    v = np.arange(0.0, 90.1, 2.5)
    cd = _asym(h, v) if last == 360 else cos_power(500.0, 2, v)[None, :] * (
        1 + 0.3 * np.cos(np.radians(h))[:, None] ** 2 * np.sin(np.radians(v))[None, :])
    p = write_ies(tmp_path / "c.ies", h, v, cd, multiplier=1.5)
    _compare(p)


@pytest.mark.parametrize("kind", ["B", "A"])
def test_type_b_and_a_agree_with_photompy(tmp_path, kind):
    h = np.arange(-90.0, 90.1, 5.0)
    v = np.arange(-90.0, 90.1, 5.0)
    hh, vv = np.radians(h)[:, None], np.radians(v)[None, :]
    cd = 1000.0 * np.cos(hh) ** 2 * np.cos(vv) ** 4 * (1 + 0.3 * np.sin(hh))
    p = write_ies(tmp_path / "b.ies", h, v, cd, kind=kind, version="IES:LM-63-2019")
    _compare(p)
    # and the half files (H 0-90, V 0-90) mirror to the same distribution
    hp, vp = h[h >= 0], v[v >= 0]
    half = 1000.0 * np.cos(np.radians(hp))[:, None] ** 2 * np.cos(np.radians(vp))[None, :] ** 4
    q = write_ies(tmp_path / "bh.ies", hp, vp, half, kind=kind)
    t = read_photometry(q)
    uu, ww = RNG.uniform(-90, 90, 200), RNG.uniform(-90, 90, 200)
    exact = 1000.0 * np.cos(np.radians(uu)) ** 2 * np.cos(np.radians(ww)) ** 4
    got = t.intensity_cd(np.radians(uu), np.radians(ww))
    assert np.allclose(got, exact, rtol=0.01, atol=2.0)  # 5° steps: interpolation error only


def test_90_270_symmetry_mirrors_about_the_c90_c270_plane(tmp_path):
    h = np.arange(90.0, 270.1, 10.0)
    v = np.arange(0.0, 90.1, 5.0)
    def fn(c, g):  # symmetric about the C90-C270 plane (C -> 180 - C), one value at the pole
        return 1 + 0.5 * np.sin(np.radians(c)) * np.sin(np.radians(g))

    p = write_ies(tmp_path / "m.ies", h, v, fn(h[:, None], v[None, :])
                  * cos_power(100.0, 1, v)[None, :])
    t = read_photometry(p)
    assert "C90-C270" in t.symmetry
    for c in (0.0, 30.0, 300.0, 350.0, 359.9):
        # C and its mirror 180 - C give the same; and the value is the closed form on the grid
        a = t.intensity_cd(np.radians(c), np.radians(20.0))
        b = t.intensity_cd(np.radians((180.0 - c) % 360.0), np.radians(20.0))
        assert a == pytest.approx(b, rel=1e-12)
    assert t.intensity_cd(np.radians(350.0), np.radians(20.0)) == pytest.approx(
        fn(350.0, 20.0) * 100 * math.cos(math.radians(20.0)), rel=1e-9)


def test_ies_factors_units_and_tilt(tmp_path):
    v = np.arange(0.0, 90.1, 5.0)
    cd = cos_power(100.0, 1, v)[None, :]
    p = write_ies(tmp_path / "f.ies", np.array([0.0]), v, cd, multiplier=2.0, ballast=0.9,
                  units=1, size=(-1.0, -1.0, 0.0), version="IESNA:LM-63-1995", blp=0.5)
    m = read_measured(p)
    assert m.candela[0, 0] == pytest.approx(100 * 2 * 0.9 * 0.5)  # ≤1995: × ballast-lamp factor
    assert m.opening_radius_m() == pytest.approx(0.3048 / 2)  # a 1 ft round opening
    tilt = "TILT=INCLUDE\n1\n3\n0 45 90\n1.0 0.8 0.5"
    q = write_ies(tmp_path / "t.ies", np.array([0.0]), v, cd, tilt=tilt)
    assert read_measured(q).tilt[1].tolist() == [1.0, 0.8, 0.5]
    (tmp_path / "lamp.tlt").write_text("1 3\n0 45 90\n1.0 0.8 0.5\n")
    r = write_ies(tmp_path / "tf.ies", np.array([0.0]), v, cd, tilt="TILT=lamp.tlt")
    assert read_measured(r).tilt[1].tolist() == [1.0, 0.8, 0.5]


def _ldt_fn(c, g):
    """cd/klm with both mirror symmetries broken unless the symmetry keeps them."""
    cr, gr = math.radians(c), math.radians(g)
    return 300.0 * max(math.cos(gr), 0.0) ** 2 * (
        1 + (0.4 * math.cos(cr) + 0.1 * math.cos(2 * cr)) * math.sin(gr))


def _ldt_fn_c90(c, g):
    """cd/klm symmetric about the C90-C270 plane (C -> 180 - C) only: brighter toward C90
    than toward C270, so a reader that turns Isym 3 by 180° fails."""
    cr, gr = math.radians(c), math.radians(g)
    return 300.0 * max(math.cos(gr), 0.0) ** 2 * (
        1 + (0.4 * math.sin(cr) + 0.1 * math.cos(2 * cr)) * math.sin(gr))


def test_the_isym_3_function_has_only_its_own_symmetry():
    for c in (10.0, 60.0, 135.0, 300.0):
        assert _ldt_fn_c90(c, 40.0) == pytest.approx(_ldt_fn_c90(180.0 - c, 40.0), rel=1e-12)
    assert _ldt_fn_c90(90.0, 40.0) > 1.5 * _ldt_fn_c90(270.0, 40.0)  # not about C0-C180


@pytest.mark.parametrize("isym", [0, 1, 2, 3, 4])
def test_eulumdat_every_symmetry_against_the_closed_form(tmp_path, isym):
    # each symmetry gets a function that has it
    fns = {0: lambda c, g: _ldt_fn(c, g) + 30 * math.sin(math.radians(c)) * math.sin(
        math.radians(g)) * math.cos(math.radians(g)) ** 2 * (g < 90),
           1: lambda c, g: _ldt_fn(0.0, g), 2: _ldt_fn,
           3: _ldt_fn_c90,
           4: lambda c, g: 300.0 * max(math.cos(math.radians(g)), 0) ** 2 * (
               1 + 0.1 * math.cos(2 * math.radians(c)) * math.sin(math.radians(g)))}
    fn = fns[isym]
    p = write_ldt(tmp_path / "s.ldt", isym, 24, 37, fn, sets=((2, 2000.0), (1, 500.0)),
                  lorl=80.0)
    t = read_photometry(p)
    c = RNG.choice(np.arange(0.0, 360.0, 15.0), 100)  # on the C grid: exact but for γ
    g = RNG.choice(np.arange(0.0, 180.1, 5.0), 100)
    exact = np.array([fn(a, b) for a, b in zip(c, g, strict=True)]) * 2000.0 / 1000.0
    np.testing.assert_allclose(t.intensity_cd(np.radians(c), np.radians(g)), exact,
                               rtol=1e-9, atol=1e-9)
    assert t.measured.flux_lm == pytest.approx(2000.0 * 0.8)
    second = read_photometry(p, lamp_set=2)  # the second lamp set scales by its flux
    assert second.peak_cd == pytest.approx(t.peak_cd * 500.0 / 2000.0)


BAD = {
    "truncated": ("IESNA:LM-63-2002\nTILT=NONE\n1 -1 1 3 1 1 2 0 0 0\n1 1 10\n0 45 90\n0\n"
                  "100 50\n", "truncated"),
    "count": ("IESNA:LM-63-2002\nTILT=NONE\n1 -1 1 3 1 1 2 0 0 0\n1 1 10\n0 45 90\n0\n"
              "100 50 10 5\n", "count mismatch"),
    "negative": ("IESNA:LM-63-2002\nTILT=NONE\n1 -1 1 3 1 1 2 0 0 0\n1 1 10\n0 45 90\n0\n"
                 "100 -50 10\n", "negative"),
    "angles": ("IESNA:LM-63-2002\nTILT=NONE\n1 -1 1 3 1 1 2 0 0 0\n1 1 10\n0 90 45\n0\n"
               "100 50 10\n", "do not increase"),
    "format": ("IESNA:LM-63-2099\nTILT=NONE\n", "unknown format line"),
    "tilt": ("IESNA:LM-63-2002\nTILT=missing.tlt\n1 -1 1 3 1 1 2 0 0 0\n1 1 10\n0 45 90\n0\n"
             "100 50 10\n", "tilt file 'missing.tlt' not found"),
    "symmetry": ("IESNA:LM-63-2002\nTILT=NONE\n1 -1 1 2 2 1 2 0 0 0\n1 1 10\n0 90\n10 80\n"
                 "100 50 100 50\n", "not a symmetry"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_ies_files_give_one_line_errors(tmp_path, case, capsys):
    from rig.cli import main

    text, what = BAD[case]
    p = tmp_path / f"{case}.ies"
    p.write_text(text)
    with pytest.raises(PhotometryError, match=what):
        read_photometry(p)
    assert main(["fixture", str(p)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and str(p) in err and what in err and "Traceback" not in err


def test_bad_ldt_files(tmp_path):
    p = write_ldt(tmp_path / "x.ldt", 0, 4, 3, lambda c, g: 10.0)
    lines = p.read_text().splitlines()
    (tmp_path / "short.ldt").write_text("\n".join(lines[:-2]) + "\n")
    with pytest.raises(PhotometryError, match="truncated"):
        read_photometry(tmp_path / "short.ldt")
    (tmp_path / "long.ldt").write_text("\n".join(lines + ["5"]) + "\n")
    with pytest.raises(PhotometryError, match="count mismatch"):
        read_photometry(tmp_path / "long.ldt")
    lines[3] = "x"
    (tmp_path / "nan.ldt").write_text("\n".join(lines) + "\n")
    with pytest.raises(PhotometryError, match=r"line 4 .*not a number"):
        read_photometry(tmp_path / "nan.ldt")
