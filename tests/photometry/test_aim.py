"""A photometric lamp whose aim changes: the IES tilt factor follows the aim (hand-derived
lux), the planner's pan/tilt columns and derivatives of a table lamp (against the kernel at
the new aim and its finite differences), and the Dask path with photometric lamps (the
in-process numbers)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

import twin.direct as direct
from rig.cli import main
from tests.native_paths import both_paths
from tests.photometry.synth import cos_power, write_ies
from twin import yoke as yk
from twin.direct import illuminance, pack_lamps
from twin.photometry import read_photometry
from twin.photometry.tilt import as_tilt_factors
from twin.plan import Brief, LuxWish
from twin.plan.aim import aimed_column, iso_view
from twin.plan.matrix import contribution_matrix
from twin.plan.rows import make_probes
from twin.reference import reference_contributions
from twin.scene import Lamp, LampSetting, Scene, Target

kernel_path = both_paths(direct, "kernel_path", "twin._native.warn")
R = math.radians
TILT = "TILT=INCLUDE\n1\n3\n0 45 90\n1.0 0.8 0.5"  # geometry 1; factors at 0, 45, 90°
I0 = 1000.0


def _tilted_file(tmp_path):
    v = np.arange(0.0, 90.01, 1.0)
    return write_ies(tmp_path / "tilt.ies", np.array([0.0]), v, cos_power(I0, 2, v)[None, :],
                     tilt=TILT)


def _down_lamp(tmp_path, **kw) -> Lamp:
    t = read_photometry(_tilted_file(tmp_path))
    base = dict(name="L", position=(0.0, 0.0, 3.0), aim=(0.0, 0.0, -1.0), up=(0.0, 1.0, 0.0),
                intensity_cd=t.peak_cd, concentration=0.0, photometry=t,
                tilt_factors=as_tilt_factors(t.measured.tilt))
    return Lamp(**{**base, **kw})


def _on_axis(lamp: Lamp, aim: np.ndarray, dist: float) -> float:
    """The twin's lux at ``dist`` along ``aim`` facing the lamp, the lamp re-aimed there."""
    moved = lamp if aim is None else Scene((lamp,), ()).with_settings(
        {lamp.name: LampSetting(aim=tuple(aim))}).lamps[0]
    p = np.asarray(moved.position) + dist * np.asarray(moved.aim)
    e = illuminance(p[None, :], -np.asarray(moved.aim)[None, :], pack_lamps([moved]))
    ref = reference_contributions(p[None, :], -np.asarray(moved.aim)[None, :], [moved])
    assert float(np.sum(e)) == pytest.approx(float(np.sum(ref)), rel=1e-9)  # both paths agree
    return float(np.sum(e))


@pytest.mark.parametrize(("tilt_deg", "factor"), [(0.0, 1.0), (30.0, 1 - 0.2 * 30 / 45),
                                                   (60.0, 0.8 - 0.3 * 15 / 45), (120.0, 0.5)])
def test_tilt_factor_follows_the_aim(tmp_path, tilt_deg, factor):
    """On the beam axis (γ = 0, rel 1) at 2 m, facing the lamp: E = I0 · f(τ) / 4, f linear
    between the file's 0/45/90° factors and held at 0.5 past 90°, τ the aim's angle from
    straight down — after the lamp was re-aimed as a moving light is (LampSetting.aim)."""
    lamp = _down_lamp(tmp_path)
    aim = np.array([math.sin(R(tilt_deg)), 0.0, -math.cos(R(tilt_deg))])
    assert _on_axis(lamp, aim, 2.0) == pytest.approx(I0 * factor / 4.0, rel=1e-9)


def test_tilt_factor_of_the_config_aim_through_rig_predict(tmp_path, capsys):
    """The config's own aim 60° from down: f = 0.7; target on the axis 2 m out, facing."""
    f = _tilted_file(tmp_path)
    a = np.array([math.sin(R(60.0)), 0.0, -math.cos(R(60.0))])
    p = np.array([0.0, 0.0, 3.0]) + 2.0 * a
    cfg = tmp_path / "rig.toml"
    pl, al = p.tolist(), (-a).tolist()
    cfg.write_text(f'[[lamps]]\nname = "L"\nphotometry = "{f.name}"\nposition = [0, 0, 3]\n'
                   f'aim_at = {pl}\n[[targets]]\nname = "t"\nposition = {pl}\n'
                   f'normal = {al}\n')
    assert main(["predict", str(cfg), "--json"]) == 0
    lux = json.loads(capsys.readouterr().out)["targets"][0]["lux"]
    assert lux == pytest.approx(I0 * 0.7 / 4.0, rel=1e-6)


YOKE = yk.make_yoke((0.0, 0.0, -1.0), (1.0, 0.0, 0.0), (0.0, R(450)), (0.0, R(300)))


def _asym_table(tmp_path):
    """A bilateral asymmetric Type C file (C 0-180, smooth, 2.5° cells)."""
    h = np.arange(0.0, 180.01, 7.5)
    v = np.arange(0.0, 90.01, 2.5)
    c, s = np.radians(h)[:, None], np.sin(np.radians(v))[None, :]
    cd = (1 + 0.6 * np.cos(c) * s) * cos_power(4000.0, 3, v)[None, :]
    return read_photometry(write_ies(tmp_path / "asym.ies", h, v, cd, tilt=TILT))


def _probes(n=200, seed=5):
    rng = np.random.default_rng(seed)
    pts = rng.uniform([-2, -2, 0], [2, 2, 2], size=(n, 3))
    return tuple(Target(f"p{i}", tuple(p), normal=(0.1, -0.2, 1.0)) for i, p in enumerate(pts))


@pytest.mark.parametrize("cone", [None, R(30.0)])
def test_planner_aim_column_of_a_table_lamp(tmp_path, cone):
    """The planner's column at (pan, tilt) is the kernel's light of the lamp re-aimed there
    (table turned with the aim, tilt factor at the new aim), and its pan/tilt derivatives
    are the kernel's central differences."""
    t = _asym_table(tmp_path)
    lamp = Lamp("wash", (1.5, -1.5, 4.0), (0.0, 0.0, -1.0), t.peak_cd, up=(0.0, 1.0, 0.0),
                concentration=0.0, photometry=t, tilt_factors=as_tilt_factors(t.measured.tilt),
                level=0.5)
    targets = _probes()
    scene = Scene((lamp,), targets)
    probes = make_probes(scene, Brief(wishes=tuple(LuxWish(x.name, 1.0) for x in targets)))
    base, u = iso_view(lamp, probes)
    soft = R(3.0)

    def kernel(pan, tilt):
        moved = Lamp(**{**lamp.__dict__, "aim": tuple(yk.aim(YOKE, pan, tilt)), "cone": cone,
                        "cone_soft": soft if cone is not None else 0.0})
        return contribution_matrix([moved], probes)[:, 0]

    for pan, tilt in ((R(95.0), R(183.0)), (R(200.0), R(120.0))):
        col, d = aimed_column(lamp, base, u, YOKE, pan, tilt, cone,
                              soft if cone is not None else 0.0, grad=True)
        ref = kernel(pan, tilt)
        assert np.count_nonzero(ref > 0.05 * ref.max()) > 20  # lit probes to compare
        assert np.allclose(col, ref, rtol=1e-9, atol=1e-12 * ref.max())
        h = 1e-6
        for key, (dp, dt) in (("pan", (h, 0.0)), ("tilt", (0.0, h))):
            fd = (kernel(pan + dp, tilt + dt) - kernel(pan - dp, tilt - dt)) / (2 * h)
            assert np.abs(fd).max() > 0.1 * ref.max()  # the aim moves the light
            assert np.allclose(d[key], fd, rtol=1e-4, atol=1e-5 * np.abs(fd).max()), key


def test_dask_scheduler_gives_the_in_process_numbers(tmp_path, capsys, kernel_path):
    """`rig predict --fidelity direct --scheduler local:1` (the option sends it to the
    cluster) pickles the table lamps (an IES with tilt data and a published EULUMDAT file)
    to a worker process: the same lux as in this process."""
    pytest.importorskip("distributed")
    if kernel_path == "numpy":
        pytest.skip("the worker process runs its own (compiled) kernel: once is enough")
    from pathlib import Path

    ldt = Path(__file__).parent / "data" / "zumtobel-tecton.ldt"
    f = _tilted_file(tmp_path)
    cfg = tmp_path / "rig.toml"
    body = (f'[[lamps]]\nname = "a"\nphotometry = "{f.name}"\nposition = [1, 0, 3]\n'
            f'aim_at = [0, 0, 0]\n[[lamps]]\nname = "b"\nphotometry = "{ldt}"\n'
            f'position = [-1, 0.5, 2.5]\naim_at = [0, 0, 0]\n')
    for i, (x, y) in enumerate(np.random.default_rng(3).uniform(-2, 2, (6, 2))):
        body += f'[[targets]]\nname = "t{i}"\nposition = [{float(x)}, {float(y)}, 0]\n'
    cfg.write_text(body)
    assert main(["predict", str(cfg), "--json", "--fidelity", "direct"]) == 0
    here = json.loads(capsys.readouterr().out)["targets"]
    assert main(["predict", str(cfg), "--json", "--fidelity", "direct", "--scheduler",
                 "local:1"]) == 0
    there = json.loads(capsys.readouterr().out)["targets"]
    assert [t["lux"] for t in there] == [t["lux"] for t in here]
    assert min(t["lux"] for t in here) > 1.0  # both lamps light every target
