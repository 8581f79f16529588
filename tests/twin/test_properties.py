"""Property tests (hypothesis): superposition, linearity, rigid motion, scale invariance."""

import math
from dataclasses import replace

import numpy as np
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from twin.prediction import predict
from twin.scene import Doors, Flaps, Lamp, Scene, Target

coord = st.floats(-5.0, 5.0)
vec = st.tuples(coord, coord, coord).filter(lambda v: sum(x * x for x in v) > 1e-2)


@st.composite
def lamps(draw, name: str) -> Lamp:
    cone = draw(st.none() | st.floats(5.0, 170.0))
    doors = draw(st.none() | st.tuples(st.floats(-80, 0), st.floats(0, 80),
                                        st.floats(-80, 0), st.floats(0, 80)))
    flaps = draw(st.none() | st.tuples(st.floats(-4, 0), st.floats(0, 4)))
    aim, up = draw(vec), draw(vec)
    # an `up` parallel to the aim falls back to world +y by definition, which a rotation of
    # the scene does not carry along: keep the frame defined by `up` here
    sin = np.linalg.norm(np.cross(aim, up)) / (np.linalg.norm(aim) * np.linalg.norm(up))
    assume(sin > 1e-3)
    return Lamp(
        name=name, position=draw(st.tuples(coord, coord, coord)), aim=aim, up=up,
        intensity_cd=draw(st.floats(1.0, 1e5)), concentration=draw(st.floats(0.0, 60.0)),
        color=draw(st.tuples(*[st.floats(0.05, 1.0)] * 3)),
        cone=None if cone is None else math.radians(cone),
        cone_soft=0.0 if cone is None else math.radians(min(cone, 4.0)),
        doors=None if doors is None else Doors(*map(math.radians, doors), soft=0.05),
        flaps=None if flaps is None else Flaps(x_min=flaps[0], x_max=flaps[1], soft_m=0.2),
        radius_m=draw(st.sampled_from([0.0, 0.1])), level=draw(st.floats(0.0, 1.0)),
    )


@st.composite
def scenes(draw) -> Scene:
    n_l = draw(st.integers(1, 4))
    ls = tuple(draw(lamps(f"l{i}")) for i in range(n_l))
    pts = draw(st.lists(st.tuples(coord, coord, coord), min_size=1, max_size=8))
    # keep targets away from the lamps (the near field has its own tests)
    pts = [p for p in pts if min(math.dist(p, lp.position) for lp in ls) > 0.2]
    # and off each lamp's back plane (ψ = 90°), where cos^c ψ is not Lipschitz for c < 1: a
    # rounding error δ in cos ψ becomes δ^c in the light (≈ 1e-8 of the peak at c = 0.5, a
    # step at c = 0), which no rigid-motion tolerance can absorb
    pts = [p for p in pts if not any(abs(_cos_psi(lp, p)) < 1e-6 for lp in ls)] or [(9, 9, 9)]
    targets = tuple(Target(name=f"t{i}", position=p, normal=draw(vec))
                    for i, p in enumerate(pts))
    return Scene(lamps=ls, targets=targets)


def _cos_psi(lamp: Lamp, p) -> float:
    """cos ψ of point ``p`` about ``lamp``'s aim axis."""
    d = np.subtract(p, lamp.position)
    return float(d @ np.asarray(lamp.aim) / (np.linalg.norm(d) * np.linalg.norm(lamp.aim)))


def close(a, b, scene: Scene) -> None:
    """Equal to rounding: relative 1e-7, absolute 1e-9 of the largest possible value (every
    lamp at full intensity, normal incidence), so values next to an edge compare sanely."""
    peak = max(sum(lp.intensity_cd / max(math.dist(lp.position, t.position), 1e-3) ** 2
                   for lp in scene.lamps) for t in scene.targets)
    a, b = np.asarray(a), np.asarray(b)
    if a.ndim > 1:  # an RGB channel can reach 1/min(LUMA) ≈ 14 times the lux
        peak /= 0.0722
    np.testing.assert_allclose(a, b, rtol=1e-7, atol=1e-9 * peak)


@settings(max_examples=60, deadline=None)
@given(scenes(), st.integers(1, 3))
def test_superposition_over_lamps(scene, k):
    k = min(k, len(scene.lamps))
    whole = predict(scene)
    a = predict(replace(scene, lamps=scene.lamps[:k]))
    b = predict(replace(scene, lamps=scene.lamps[k:]))
    close(whole.lux, a.lux + b.lux, scene)
    close(whole.rgb, a.rgb + b.rgb, scene)


@settings(max_examples=60, deadline=None)
@given(scenes(), st.floats(1e-3, 1e3))
def test_linear_in_intensity(scene, k):
    scaled = replace(scene, lamps=tuple(replace(lp, intensity_cd=lp.intensity_cd * k)
                                        for lp in scene.lamps))
    close(predict(scaled).lux, k * predict(scene).lux, scaled)


@settings(max_examples=60, deadline=None)
@given(scenes(), st.integers(0, 2 ** 32 - 1), st.tuples(coord, coord, coord))
def test_invariant_under_rigid_motion(scene, seed, shift):
    rot = Rotation.random(random_state=seed)
    t = np.array(shift)

    def move(p):
        return tuple(rot.apply(p) + t)

    def turn(v):
        return tuple(rot.apply(v))

    moved = Scene(
        lamps=tuple(replace(lp, position=move(lp.position), aim=turn(lp.aim), up=turn(lp.up))
                    for lp in scene.lamps),
        targets=tuple(replace(tg, position=move(tg.position), normal=turn(tg.normal))
                      for tg in scene.targets))
    close(predict(moved).lux, predict(scene).lux, scene)


@settings(max_examples=60, deadline=None)
@given(scenes(), st.floats(1e-3, 1e3))
def test_invariant_under_scaling_lengths_by_s_and_intensities_by_s2(scene, s):
    def sc(p):
        return tuple(s * x for x in p)

    def scale_lamp(lp: Lamp) -> Lamp:
        flaps = None if lp.flaps is None else Flaps(
            *(s * x for x in lp.flaps.limits()), soft_m=s * lp.flaps.soft_m)
        return replace(lp, position=sc(lp.position), intensity_cd=lp.intensity_cd * s * s,
                       radius_m=lp.radius_m * s, flaps=flaps)

    big = Scene(lamps=tuple(scale_lamp(lp) for lp in scene.lamps),
                targets=tuple(replace(t, position=sc(t.position)) for t in scene.targets))
    close(predict(big).lux, predict(scene).lux, scene)
