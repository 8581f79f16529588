"""The planner's speed-ups keep their promises: one BLAS thread inside the block and the
previous counts after it; the set's occluders built once and kept per mesh; one kernel call
for many lamps giving the same columns as one call per lamp (cylindrical probes included)."""

from __future__ import annotations

import math

import numpy as np
from threadpoolctl import threadpool_info

from twin.blas import one_blas_thread
from twin.geometry import quad
from twin.plan import Brief, LuxWish
from twin.plan.matrix import contribution_matrix, lamp_columns
from twin.plan.rows import make_probes
from twin.scene import Doors, Lamp, Scene, Target
from twin.setcache import forget
from twin.shadows import prepare


def blas_threads() -> list[int]:
    return [i["num_threads"] for i in threadpool_info() if i["user_api"] == "blas"]


def test_one_blas_thread_inside_and_restored_after():
    before = blas_threads()
    assert before, "no BLAS loaded: nothing to compare"
    with one_blas_thread():
        assert set(blas_threads()) == {1}
        with one_blas_thread():  # nested: still one, and not lifted by the inner exit
            pass
        assert set(blas_threads()) == {1}
    assert blas_threads() == before


def test_occluders_are_built_once_per_set():
    forget()
    a, b = quad((2.0, 2.0)), quad((2.0, 2.0))
    oa = prepare(a)
    assert oa.opaque is not None
    assert prepare(a) is oa
    assert prepare(b) is not oa  # an equal but other mesh: its own table
    assert prepare(a, "numpy") is not oa  # another kind of caster, another table


def test_one_call_for_many_lamps_equals_one_call_per_lamp():
    lamps = tuple(Lamp(name=f"L{i}", position=(x, -2.0 + i, 3.0), aim=(0.1 * i, 1.0, -1.0),
                       intensity_cd=1000.0 * (i + 1), concentration=3.0,
                       cone=math.radians(35.0), doors=Doors(x_min=-0.3, soft=0.05))
                  for i, x in enumerate((-1.0, 0.5, 2.0)))
    rng = np.random.default_rng(4)
    targets = tuple(Target(f"t{k}", tuple(p), normal=(0.0, -0.5, 1.0))
                    for k, p in enumerate(rng.uniform([-2, 0, 0], [2, 3, 2], (40, 3))))
    wishes = tuple(LuxWish(t.name, 100.0, measure="normal" if k % 2 else "cylindrical")
                   for k, t in enumerate(targets))
    probes = make_probes(Scene(lamps, targets), Brief(wishes=wishes))
    assert probes.cylindrical.any() and (~probes.cylindrical).any()
    A = contribution_matrix(lamps, probes)
    one = np.stack([lamp_columns([lp], probes)[:, 0] for lp in lamps], axis=1)
    assert np.count_nonzero(A) > 20
    np.testing.assert_array_equal(A, one)
