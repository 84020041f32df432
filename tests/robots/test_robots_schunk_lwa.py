"""SCHUNK LWA 7-DoF algebraic IK (docs/references.md#lwa-algebraic): frame chain, paper formulas, accuracy, θ2
choice, and every singular case of the paper's Table 2."""

import math

import numpy as np
import pytest

from edarm.robots import schunk_lwa as lwa
from edarm.robots.chain import wrap_angle

SOLVER = lwa.LWASolver()
CHAIN = SOLVER.chain


def test_dh_chain_equals_paper_frame_product():
    rng = np.random.default_rng(10)
    for q in CHAIN.random_q(rng, 20):
        assert CHAIN.fk(q) == pytest.approx(lwa.paper_fk(q), abs=1e-12)


def test_paper_position_and_wrist_formulas_hold():
    # The printed p_x and pA expressions and eq. 4 agree with the chain (no correction needed).
    p = SOLVER.params
    q = CHAIN.random_q(np.random.default_rng(11))
    C = np.cos(q)
    S = np.sin(q)
    C1, C2, C3, C4 = C[:4]
    S1, S2, S3, S4 = S[:4]
    T = CHAIN.fk(q)
    pA = SOLVER.wrist_point(T)
    assert pA[0] == pytest.approx(p.L3 * (S4 * (C1 * S3 + C2 * C3 * S1) + C4 * S1 * S2) + p.L2 * S1 * S2)
    assert pA[1] == pytest.approx(p.L3 * (S4 * (S1 * S3 - C1 * C2 * C3) - C1 * C4 * S2) - p.L2 * C1 * S2)
    assert pA[2] == pytest.approx(p.L3 * (C2 * C4 - C3 * S2 * S4) + p.L2 * C2)
    assert pA @ pA == pytest.approx(p.L2**2 + 2 * p.L2 * p.L3 * C4 + p.L3**2)


def test_every_random_reachable_pose_is_solved_to_1e9():
    rng = np.random.default_rng(12)
    Q = CHAIN.random_q(rng, 300)
    seeds = CHAIN.random_q(rng, 300)
    worst = 0.0
    for q, seed in zip(Q, seeds):
        T = CHAIN.fk(q)
        res = SOLVER.solve_within_limits(T, seed)
        assert res.feasible(), f"no in-limit solution for q={q}"
        worst = max(worst, max(s.position_error for s in res.solutions))
        for s in res.solutions:
            assert s.orientation_error < 1e-9
    assert worst < 1e-9


def test_with_true_theta2_the_original_joints_are_among_the_solutions():
    rng = np.random.default_rng(13)
    for q in CHAIN.random_q(rng, 50):
        res = SOLVER.solve(CHAIN.fk(q), q)
        assert res.info["theta2"] == pytest.approx(q[1])
        assert any(np.linalg.norm(wrap_angle(s.q - q)) < 1e-7 for s in res.solutions)
        assert len(res.solutions) == 8


def test_theta2_is_kept_when_solvable_and_clamped_to_the_interval_otherwise():
    q = np.array([0.3, 0.8, -0.4, 1.1, 0.2, 0.7, -0.3])
    T = CHAIN.fk(q)
    pA = SOLVER.wrist_point(T)
    C4 = math.cos(q[3])
    lo, hi = SOLVER.theta2_interval(pA, C4)
    assert lo <= abs(q[1]) <= hi
    inside = 0.5 * (lo + hi)
    assert SOLVER.solve(T, np.r_[0, inside, 0, 0, 0, 0, 0]).info["theta2"] == pytest.approx(inside)
    res = SOLVER.solve(T, np.r_[0, hi + 0.3, 0, 0, 0, 0, 0])
    assert res.info["theta2"] == pytest.approx(hi)
    assert res.success
    # Just outside the interval eq. 5 has no solution: the interval is tight.
    assert SOLVER.solve(T, theta2=hi + 1e-3).solutions == []


@pytest.mark.parametrize(
    "zero_joints, groups",
    [
        ((1, 3, 5), [(0, 2, 4, 6)]),  # θ2 = θ4 = θ6 = 0: θ1+θ3+θ5+θ7
        ((1, 3), [(0, 2, 4)]),  # θ2 = θ4 = 0, θ6 ≠ 0: θ1+θ3+θ5
        ((1,), [(0, 2)]),  # θ2 = 0, θ4 ≠ 0, θ6 ≠ 0: θ1+θ3
        ((3, 5), [(2, 4, 6)]),  # θ2 ≠ 0, θ4 = θ6 = 0: θ3+θ5+θ7
        ((5,), [(4, 6)]),  # θ2 ≠ 0, θ4 ≠ 0, θ6 = 0: θ5+θ7
        ((3,), [(2, 4)]),  # θ2 ≠ 0, θ4 = 0, θ6 ≠ 0: θ3+θ5
        ((1, 5), [(0, 2), (4, 6)]),  # θ2 = θ6 = 0 (not in the table): both pairs
    ],
)
def test_table2_singular_cases_keep_proximal_joints_and_reach_the_pose(zero_joints, groups):
    rng = np.random.default_rng(14)
    q = rng.uniform(-1.0, 1.0, 7)
    q[list(zero_joints)] = 0.0
    T = CHAIN.fk(q)
    current = q + rng.uniform(-0.3, 0.3, 7)
    current[1] = q[1]  # θ2 is the chosen parameter
    current[list(zero_joints)] = 0.0  # the arm sits in the singular configuration
    res = SOLVER.solve(T, current)
    assert res.success
    # every zero joint of the pattern is reported singular (θ6 = 0 included)
    named = {1: "theta2", 3: "theta4", 5: "theta6"}
    for j in zero_joints:
        assert named[j] in res.info["singular"], res.info
    sol = res.nearest(current, only_within_limits=False)
    assert sol.position_error < 1e-9 and sol.orientation_error < 1e-9
    for group in groups:
        *kept, moved = group
        for j in kept:
            assert sol.q[j] == pytest.approx(current[j]), f"joint {j + 1} should stay put"
        # Only the sum over the collinear joints is defined; it must be the original one.
        assert abs(wrap_angle(sum(sol.q[list(group)]) - sum(q[list(group)]))) < 1e-9


def test_unreachable_pose_returns_no_solution_with_reason():
    T = np.eye(4)
    T[:3, 3] = (2.0, 0, 0.3)
    res = SOLVER.solve(T)
    assert not res.success and "reach" in res.info["reason"]


def test_lengths_are_parameters():
    solver = lwa.LWASolver(lwa.LWAParams(L1=0.2, L2=0.4, L3=0.35, L4=0.1))
    q = np.array([0.2, -0.7, 0.5, 1.2, -0.4, 0.9, 0.1])
    T = solver.chain.fk(q)
    assert T[:3, 3] == pytest.approx(lwa.paper_fk(q, solver.params)[:3, 3])
    assert any(np.linalg.norm(wrap_angle(s.q - q)) < 1e-7 for s in solver.solve(T, q).solutions)
