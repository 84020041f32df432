"""6-DOF arm IIK (docs/references.md#iik6): paper formulas and their corrections, the full solution set
against a brute-force multi-start Newton search, accuracy, and path following."""

import math

import numpy as np
import pytest

from edarm.robots import iik6
from edarm.robots.chain import pose_error, wrap_angle

SOLVER = iik6.IIK6Solver()
CHAIN = SOLVER.chain
P = SOLVER.params


def trig(q):
    c, s = np.cos(q), np.sin(q)
    return c, s, math.cos(q[3] + q[4]), math.sin(q[3] + q[4])


def test_paper_forward_kinematics_matches_table_ii_chain():
    for q in CHAIN.random_q(np.random.default_rng(20), 10):
        (c1, c2, c3, c4, c5, c6), (s1, s2, s3, s4, s5, s6), c45, s45 = trig(q)
        l1, l2, l3, l4, l5 = P.l1, P.l2, P.l3, P.l4, P.l5
        T = CHAIN.fk(q)
        px = l2 * c1 + l3 * c1 * c2 + (l5 * s45 + l4 * s4) * (s1 * s3 + c1 * s2 * c3) + (l5 * c45 + l4 * c4) * c1 * c2
        pz = l5 * (s45 * c2 * c3 - c45 * s2) + l4 * (c2 * c3 * s4 - c4 * s2) - l3 * s2 + l1
        r13 = -s45 * (s1 * s3 + c1 * s2 * c3) - c45 * c1 * c2
        r33 = c45 * s2 - s45 * c2 * c3
        assert (T[0, 3], T[2, 3], T[0, 2], T[2, 2]) == pytest.approx((px, pz, r13, r33), abs=1e-12)


def test_corrected_wrist_point_and_cosine_law():
    """Paper prints x_D = p_x − r13·l5 and c4 with (x_D c1 − y_D s1); FK says + in both."""
    q = np.array([0.7, -0.4, 0.9, 1.1, -0.6, 0.3])
    (c1, _, _, c4, _, _), (s1, _, _, _, _, _), _, _ = trig(q)
    T = CHAIN.fk(q)
    wrist = CHAIN.fk_all(q)[5, :3, 3]  # joint-5 origin D
    D = T[:3, 3] + P.l5 * T[:3, 2]  # corrected: + l5·a
    assert D == pytest.approx(wrist, abs=1e-12)
    assert not np.allclose(T[:3, 3] - P.l5 * T[:3, 2], wrist)  # as printed: wrong
    xD, yD, zD = D[0], D[1], D[2] - P.l1
    num = xD**2 + yD**2 + zD**2 + P.l2**2 - P.l3**2 - P.l4**2
    c4_fixed = (num - 2 * P.l2 * (xD * c1 + yD * s1)) / (2 * P.l3 * P.l4)
    c4_printed = (num - 2 * P.l2 * (xD * c1 - yD * s1)) / (2 * P.l3 * P.l4)
    assert c4_fixed == pytest.approx(c4)
    assert c4_printed != pytest.approx(c4)


def test_error_function_matches_paper_norm_E_expression():
    q = np.array([-0.5, 0.6, -1.2, 0.8, 0.4, -0.2])
    T = CHAIN.fk(q)
    E = T[:3, 3]
    D = E + P.l5 * T[:3, 2]
    xD, yD, zD = D[0], D[1], D[2] - P.l1
    for branch in (0, 1):
        th1 = np.array([0.3])
        f, th2 = SOLVER._error_function(th1, D, E, branch)
        c1, s1, c2, s2 = math.cos(0.3), math.sin(0.3), math.cos(th2[0]), math.sin(th2[0])
        paper = (
            xD**2
            + yD**2
            + zD**2
            + P.l2**2
            + P.l3**2
            - P.l4**2
            - 2 * (P.l2 + P.l3 * c2) * (xD * c1 + yD * s1)
            + 2 * P.l3 * (zD * s2 + P.l2 * c2)
        )
        assert f[0] == pytest.approx(paper)


def test_solutions_are_exact_and_contain_the_sampled_joints():
    rng = np.random.default_rng(21)
    worst = 0.0
    for q in CHAIN.random_q(rng, 60):
        res = SOLVER.solve(CHAIN.fk(q))
        assert any(np.linalg.norm(wrap_angle(s.q - q)) < 1e-7 for s in res.solutions)
        assert len(res.solutions) % 2 == 0 and len(res.solutions) <= 16
        worst = max(worst, max(s.position_error for s in res.solutions))
    assert worst < 1e-9


@pytest.mark.slow
def test_same_solution_set_as_brute_force_multistart_newton():
    rng = np.random.default_rng(22)
    for q in CHAIN.random_q(rng, 3):
        T = CHAIN.fk(q)
        iik = [s.q for s in SOLVER.solve(T).solutions]
        brute = iik6.multistart_newton(CHAIN, T, starts=120, rng=rng)
        for b in brute:
            assert any(np.linalg.norm(wrap_angle(b - s)) < 1e-5 for s in iik), (
                f"Newton found a solution the IIK missed: {b}"
            )
        for s in iik:
            assert any(np.linalg.norm(wrap_angle(b - s)) < 1e-5 for b in brute), (
                f"IIK solution not confirmed by Newton: {s}"
            )


@pytest.mark.slow
@pytest.mark.parametrize(
    "q, count",
    [
        ([-0.915295, -1.53047773, -0.2773573, 1.23089653, -1.11888092, -2.81473318], 12),
        ([-2.5207, 0.3675, 2.6158, -1.8104, 1.0794, -1.7049], 16),
    ],
)
def test_more_than_eight_solutions_exist_for_some_poses(q, count):
    # Documented deviation from the paper's "up to 8"; a multi-start Newton search agrees.
    T = CHAIN.fk(np.array(q))
    res = SOLVER.solve(T)
    assert len(res.solutions) == count
    assert all(s.position_error < 1e-9 for s in res.solutions)
    brute = iik6.multistart_newton(CHAIN, T, starts=250, rng=np.random.default_rng(23))
    assert len(brute) == count


def test_batch_solve_equals_one_by_one():
    Q = CHAIN.random_q(np.random.default_rng(24), 25)
    batch = SOLVER.solve_batch(CHAIN.fk(Q))
    for q, res in zip(Q, batch):
        single = SOLVER.solve(CHAIN.fk(q))
        assert len(single.solutions) == len(res.solutions)
        for a, b in zip(single.solutions, res.solutions):
            assert a.q == pytest.approx(b.q, abs=1e-12)


def test_limit_flags_follow_table_i():
    q = np.array([0.2, 0.5, 0.3, 0.9, 0.4, 0.1])
    res = SOLVER.solve(CHAIN.fk(q))
    for s in res.solutions:
        inside = bool(np.all((s.q >= CHAIN.qlim[:, 0] - 1e-9) & (s.q <= CHAIN.qlim[:, 1] + 1e-9)))
        assert s.within_limits == inside
    assert any(not s.within_limits for s in res.solutions)


def test_path_following_picks_nearest_solution_and_stays_continuous():
    q0 = np.array([0.3, -0.5, 0.4, 1.0, 0.5, 0.2])
    q1 = np.array([0.8, -0.2, 0.1, 0.7, 0.9, -0.3])
    path_q = [q0 + (q1 - q0) * s for s in np.linspace(0, 1, 15)]
    poses = [CHAIN.fk(q) for q in path_q]
    joints = iik6.path_solutions(SOLVER, poses, q0)
    assert joints == pytest.approx(np.array(path_q), abs=1e-7)
    assert np.max(np.abs(np.diff(joints, axis=0))) < 0.1


def test_newton_baseline_finds_one_solution_from_a_nearby_seed():
    q = np.array([0.3, -0.5, 0.4, 1.0, 0.5, 0.2])
    T = CHAIN.fk(q)
    res = iik6.NewtonSolver(CHAIN).solve(T, q + 0.2)
    assert len(res.solutions) == 1
    ep, eo = pose_error(CHAIN.fk(res.solutions[0].q), T)
    assert ep <= 1e-5 and eo <= 1e-5


def test_printed_eq1_s3_theta5_theta6_hold_with_the_corrected_wrist_point():
    q = np.array([0.7, -0.4, 0.9, 1.1, -0.6, 0.3])
    (c1, c2, c3, c4, c5, c6), (s1, s2, s3, s4, s5, s6), c45, s45 = trig(q)
    T = CHAIN.fk(q)
    (r11, r12, r13), (r21, r22, r23), (r31, r32, r33) = T[:3, :3]
    xD, yD, zD = T[0, 3] + P.l5 * r13, T[1, 3] + P.l5 * r23, T[2, 3] - P.l1 + P.l5 * r33
    eq1 = (
        (r23 * zD - r33 * yD) * c2 * c1
        + (r33 * xD - r13 * zD) * c2 * s1
        + (r23 * xD - r13 * yD) * s2
        + r13 * P.l2 * s1 * s2
        - r23 * P.l2 * c1 * s2
    )
    assert eq1 == pytest.approx(0.0, abs=1e-12)
    assert (s1 * xD - c1 * yD) / (P.l4 * s4) == pytest.approx(s3)
    assert r13 * c1 * s2 + r23 * s1 * s2 + r33 * c2 == pytest.approx(-c3 * s45)
    assert r13 * c1 * c2 + r23 * s1 * c2 - r33 * s2 == pytest.approx(-c45)
    m = (s1 * c3 - c1 * s2 * s3, c1 * c3 + s1 * s2 * s3, c2 * s3)
    assert r11 * m[0] - r21 * m[1] - r31 * m[2] == pytest.approx(-s6)
    assert r12 * m[0] - r22 * m[1] - r32 * m[2] == pytest.approx(-c6)


@pytest.mark.parametrize("joint", [2, 3, 4])
@pytest.mark.parametrize("value", [0.0, 1e-9, 1e-6])
def test_singular_families_still_return_the_sampled_joints(joint, value):
    # θ3 = 0 puts the plane B-C-D-E through the base axis (eq. 1 holds for every θ2: the
    # degenerate branch), θ4 = 0 makes B, C, D collinear (a tangent root of ‖E‖), θ5 = 0
    # aligns the wrist. Exactly on and very near each family the solver must still work.
    rng = np.random.default_rng(60 + joint)
    for q in CHAIN.random_q(rng, 6):
        q[joint] = value
        res = SOLVER.solve(CHAIN.fk(q))
        assert any(np.linalg.norm(wrap_angle(s.q - q)) < 1e-5 for s in res.solutions)
        assert max(s.position_error for s in res.solutions) < 1e-9
