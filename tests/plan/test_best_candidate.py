"""The planner keeps the searched candidate whose real rig (hard edges, motor and dimmer steps)
meets the brief best, not the one whose softened search objective was lowest."""

import importlib.util
from pathlib import Path

import pytest

from twin.geometry import empty
from twin.plan.search import Problem, final_geometry, final_outputs, judge, plan
from twin.prediction import predict

BENCH = Path(__file__).resolve().parents[2] / "benchmarks" / "plan.py"


def _bench_rig(n_lamps: int, n_targets: int):
    spec = importlib.util.spec_from_file_location("plan_bench", BENCH)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod.rig(n_lamps, n_targets)


@pytest.mark.parametrize("n_lamps, n_targets", [(24, 300), (24, 2000)])
def test_plan_keeps_the_best_real_candidate(n_lamps, n_targets):
    """Each refined candidate is finished and judged on its own (snapped geometry, exact
    outputs, snapped levels); the plan's residual is the least of theirs. On 24 x 2000 the
    candidate with the lower softened objective is the worse rig (measured: 7.07 vs 6.65)."""
    scene, brief = _bench_rig(n_lamps, n_targets)
    pb = Problem(scene, brief, empty(), "direct", 64, 0)
    thetas, _ = pb.search()
    funs = []
    for theta in thetas:
        lamps, A = final_geometry(pb, theta)
        o, settings, o_snap = final_outputs(pb, lamps, A)
        funs.append(judge(pb, lamps, A, o, o_snap, settings,
                          predict(scene.with_settings(settings))).fun)
    assert len(thetas) >= 2 and max(funs) > 1.01 * min(funs), \
        f"nothing to choose between: {funs}"
    assert plan(scene, brief).fun == pytest.approx(min(funs), rel=1e-12)
