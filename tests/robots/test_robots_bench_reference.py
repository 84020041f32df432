"""The kinematics bench's reference labels, on the poses where they were once wrong.

Both are poses from `edarm kin bench --poses 1000 --extra-poses 200` (seed 1) where the bench
scored a correct solver below 100 %:
* IIK6, "reachable only outside limits refused": the 32-seed search that labelled these
  targets found no in-limit solution, but one exists (exact by FK, well inside the limits;
  the solver returns it and an independent search finds it too).
* LWA, "completeness (theta2 fixed)": the search with θ2 held fixed let θ2 drift by 3e-7 rad
  and counted a solution of a neighbouring θ2 as one the solver missed.
"""

from __future__ import annotations

import numpy as np
import pytest

from edarm.robots import bench, iik6, schunk_lwa
from edarm.robots.chain import pose_error, wrap_angle

IIK6_IN_LIMITS_POSES = [
    np.array(
        [
            [-0.2784668996, 0.9603922246, 0.0101469585, 0.1666309187],
            [0.9235628906, 0.2648586581, 0.277275095, 0.4597356475],
            [0.2636053355, 0.0865832904, -0.9607369884, 0.4987540635],
            [0.0, 0.0, 0.0, 1.0],
        ]
    ),
    np.array(
        [
            [-0.5143049853, -0.7931135485, 0.3262840499, -0.3687093562],
            [0.8479944706, -0.4134921645, 0.3315563416, -0.3077454767],
            [-0.1280459285, 0.4472081496, 0.8852169853, 0.4591238295],
            [0.0, 0.0, 0.0, 1.0],
        ]
    ),
]

LWA_POSE = np.array(
    [
        [-0.1529394669, -0.944435859, 0.2909474654, -0.4441070774],
        [0.2625486628, -0.3226619692, -0.9093720104, 0.0446314667],
        [0.952721218, -0.0626910025, 0.2973081214, 0.7021916517],
        [0.0, 0.0, 0.0, 1.0],
    ]
)
LWA_THETA2 = 0.7939344487424882


def _orthonormal(T):
    """The printed poses carry 10 digits: re-orthonormalise the rotation so FK can be exact."""
    T = T.copy()
    u, _, vt = np.linalg.svd(T[:3, :3])
    T[:3, :3] = u @ vt
    return T


@pytest.mark.parametrize("backend", ["native", "numpy"])
@pytest.mark.parametrize("k", range(len(IIK6_IN_LIMITS_POSES)))
def test_iik6_in_limit_solution_exists_and_is_returned(k, backend):
    T = _orthonormal(IIK6_IN_LIMITS_POSES[k])
    solver = iik6.IIK6Solver(backend=backend)
    ch = solver.chain
    inside = [s.q for s in solver.solve(T).solutions if s.within_limits]
    assert inside, "the solver must return the in-limit solution"
    for q in inside:
        ep, eo = pose_error(ch.fk(q[None]), T[None])
        assert ep[0] < 1e-12 and eo[0] < 1e-12
        margin = np.minimum(q - ch.qlim[:, 0], ch.qlim[:, 1] - q).min()
        assert margin > 0.2, "well inside the limits, not a tolerance case"
    # independent: the numerical search (other seeds) finds an in-limit solution too, and it
    # is one the solver returned
    found = bench.numeric_search(ch, T[None], 64, np.random.default_rng(7))[0]
    found_inside = [q for q in found if ch.within_limits(bench.wrap_into_limits_batch(ch, q[None]))[0]]
    assert found_inside
    for q in found_inside:
        assert any(np.max(np.abs(wrap_angle(q - m))) < 1e-6 for m in inside)


def test_bench_labelling_does_not_call_these_outside_limits_only():
    ch = iik6.make_chain()
    poses = np.array([_orthonormal(T) for T in IIK6_IN_LIMITS_POSES])
    assert bench._in_limit_solution_found(ch, poses, 128, np.random.default_rng(1)).all()


@pytest.mark.parametrize("backend", ["native", "numpy"])
def test_lwa_fixed_theta2_search_finds_nothing_the_solver_misses(backend):
    T = _orthonormal(LWA_POSE)
    solver = schunk_lwa.LWASolver(backend=backend)
    ch = solver.chain
    mine = [s.q for s in solver.solve(T, None, theta2=LWA_THETA2).solutions]
    assert len(mine) == 8
    # many seeds, so the search reaches every one of the 8 and the old drift had chances
    numeric = bench.numeric_search(ch, T[None], 96, np.random.default_rng(1), fixed=(1, np.array([LWA_THETA2])))[0]
    assert numeric
    for q in numeric:
        assert q[1] == LWA_THETA2, "the fixed joint must stay exactly where it was put"
        ep, eo = pose_error(ch.fk(q[None]), T[None])
        assert ep[0] < 1e-9 and eo[0] < 1e-9
        assert any(np.max(np.abs(wrap_angle(q - m))) < 1e-5 for m in mine), q
