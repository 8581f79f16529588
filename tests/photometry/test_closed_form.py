"""Synthetic files with closed-form distributions give the closed-form illuminance at targets
through `rig predict` (within 0.5 %), on both kernel paths; their tables integrate to the
closed-form flux."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

import twin.direct as direct
from rig.cli import main
from tests.native_paths import both_paths
from tests.photometry.synth import write_ies
from twin.photometry import read_photometry

kernel_path = both_paths(direct, "kernel_path", "twin._native.warn")


def _predict(tmp_path, capsys, file, lamp: str, targets: list[tuple]) -> dict[str, float]:
    cfg = tmp_path / "rig.toml"
    body = f'[[lamps]]\nname = "L"\nphotometry = "{file.name}"\n{lamp}\n'
    for i, (pos, nrm) in enumerate(targets):
        body += (f'[[targets]]\nname = "t{i}"\nposition = {list(pos)}\n'
                 f'normal = {list(nrm)}\n')
    cfg.write_text(body)
    assert main(["predict", str(cfg), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    return {t["name"]: t["lux"] for t in out["targets"]}


def _floor(n=12, seed=1, h=0.0, spread=2.5):
    rng = np.random.default_rng(seed)
    return [((float(x), float(y), h), (0.0, 0.0, 1.0))
            for x, y in rng.uniform(-spread, spread, (n, 2))]


def _point_lux(i_cd, pos, lamp, nrm):
    d = np.asarray(pos) - np.asarray(lamp)
    r2 = float(d @ d)
    return i_cd * max(-float(np.asarray(nrm) @ d) / math.sqrt(r2), 0.0) / r2


def _in_frame(p, lamp, aim) -> tuple[float, float, float]:
    """p − lamp in the lamp frame, by hand (docs/config.md): z = aim, y = world +z projected
    normal to it, x = y × z."""
    z = aim / np.linalg.norm(aim)
    y = np.array([0.0, 0.0, 1.0]) - z[2] * z
    y /= np.linalg.norm(y)
    d = np.asarray(p) - np.asarray(lamp)
    return float(d @ np.cross(y, z)), float(d @ y), float(d @ z)


def test_cos_power_type_c(tmp_path, capsys, kernel_path):
    i0, c = 5000.0, 4.0
    v = np.arange(0.0, 90.01, 0.5)
    g = np.radians(v)
    f = write_ies(tmp_path / "cos4.ies", np.array([0.0]), v,
                  (i0 * np.cos(g) ** c)[None, :])
    targets = _floor()
    # aimed down from 4 m: E = I0 h^(c+1) / (h² + r²)^((c+3)/2)
    got = _predict(tmp_path, capsys, f, "position = [0, 0, 4]\naim = [0, 0, -1]", targets)
    for i, (p, _) in enumerate(targets):
        r2 = p[0] ** 2 + p[1] ** 2
        exact = i0 * 4.0 ** (c + 1) / (16.0 + r2) ** ((c + 3) / 2)
        assert got[f"t{i}"] == pytest.approx(exact, rel=0.005)
    # the table's flux is the closed form 2π I0 / (c + 1)
    assert read_photometry(f).flux_lm() == pytest.approx(2 * math.pi * i0 / (c + 1), rel=0.005)


def test_bilateral_asymmetric_type_c(tmp_path, capsys, kernel_path):
    # I = I0 cos²γ (1 + 0.5 sin γ cos C): symmetric about the C0-C180 plane only
    i0 = 3000.0
    h, v = np.arange(0.0, 180.01, 2.5), np.arange(0.0, 90.01, 0.5)
    hh, gg = np.radians(h)[:, None], np.radians(v)[None, :]
    f = write_ies(tmp_path / "bi.ies", h, v, i0 * np.cos(gg) ** 2 * (1 + 0.5 * np.sin(gg)
                                                                      * np.cos(hh)))
    lamp = (0.3, -0.2, 3.5)
    aim = np.array([0.4, 0.3, -1.0])
    targets = _floor(seed=2)
    got = _predict(tmp_path, capsys, f, f"position = {list(lamp)}\naim = {aim.tolist()}",
                   targets)
    for i, (p, n) in enumerate(targets):
        lx, ly, lz = _in_frame(p, lamp, aim)
        gam, cc = math.atan2(math.hypot(lx, ly), lz), math.atan2(ly, lx)
        i_cd = i0 * math.cos(gam) ** 2 * (1 + 0.5 * math.sin(gam) * math.cos(cc))
        assert got[f"t{i}"] == pytest.approx(_point_lux(i_cd, p, lamp, n), rel=0.005)


def test_type_b_flood(tmp_path, capsys, kernel_path):
    # a floodlight aimed at a wall: I = I0 cos²H cos³V (1 + 0.3 sin H), Type B
    i0 = 20000.0
    h = v = np.arange(-90.0, 90.01, 1.0)
    hh, vv = np.radians(h)[:, None], np.radians(v)[None, :]
    f = write_ies(tmp_path / "flood.ies", h, v,
                  i0 * np.cos(hh) ** 2 * np.cos(vv) ** 3 * (1 + 0.3 * np.sin(hh)), kind="B")
    lamp = (0.5, -3.0, 1.5)
    rng = np.random.default_rng(3)
    targets = [((float(a), 3.0, float(b)), (0.0, -1.0, 0.0))
               for a, b in zip(rng.uniform(-4, 4, 12), rng.uniform(0, 4, 12), strict=True)]
    got = _predict(tmp_path, capsys, f, f"position = {list(lamp)}\naim = [0.2, 1, 0.1]",
                   targets)
    for i, (p, n) in enumerate(targets):
        lx, ly, lz = _in_frame(p, lamp, np.array([0.2, 1.0, 0.1]))
        hb, vb = math.atan2(lx, math.hypot(ly, lz)), math.atan2(ly, lz)
        i_cd = i0 * math.cos(hb) ** 2 * math.cos(vb) ** 3 * (1 + 0.3 * math.sin(hb))
        assert got[f"t{i}"] == pytest.approx(_point_lux(i_cd, p, lamp, n), rel=0.005)
    # flux: ∫∫ I cos H dH dV = I0 (∫cos³H dH + 0) (∫cos³V dV) = I0 (4/3)²
    assert read_photometry(f).flux_lm() == pytest.approx(i0 * (4 / 3) ** 2, rel=0.005)
