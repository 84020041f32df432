"""SerialChain: FK against hand-derived poses, Jacobian against finite differences, both DH
conventions, prismatic joints, batching, and the damped pseudo-inverse."""

import math

import numpy as np
import pytest

from edarm.robots.chain import DHLink, SerialChain, dls_pinv, evaluate_solutions, newton_ik, pose_error, rot_z


def planar_rr(l1=0.7, l2=0.4, convention="standard"):
    if convention == "standard":
        links = [DHLink(l1, 0, 0), DHLink(l2, 0, 0)]
        return SerialChain(links, "standard")
    # Craig: a_{i-1} sits in link i; the last link length becomes the tool.
    tool = np.eye(4)
    tool[0, 3] = l2
    return SerialChain([DHLink(0, 0, 0), DHLink(l1, 0, 0)], "modified", tool=tool)


def numeric_jacobian(chain, q, h=1e-6):
    J = np.zeros((6, chain.n))
    T0 = chain.fk(q)
    for i in range(chain.n):
        dq = np.zeros(chain.n)
        dq[i] = h
        Tp, Tm = chain.fk(q + dq), chain.fk(q - dq)
        J[:3, i] = (Tp[:3, 3] - Tm[:3, 3]) / (2 * h)
        W = (Tp[:3, :3] - Tm[:3, :3]) / (2 * h) @ T0[:3, :3].T
        J[3:, i] = (W[2, 1], W[0, 2], W[1, 0])
    return J


def puma_like(convention):
    # A 6R arm with offsets, twists and one prismatic joint to exercise every term.
    if convention == "standard":
        links = [
            DHLink(0.0, math.pi / 2, 0.3),
            DHLink(0.43, 0, 0.15, 0.2),
            DHLink(0.02, -math.pi / 2, 0.0, kind="prismatic", qlim=(0, 0.5)),
            DHLink(0, math.pi / 2, 0.43),
            DHLink(0, -math.pi / 2, 0),
            DHLink(0, 0, 0.1),
        ]
    else:
        links = [
            DHLink(0.0, 0, 0.3),
            DHLink(0.1, math.pi / 2, 0.15, 0.2),
            DHLink(0.43, 0, 0.0, kind="prismatic", qlim=(0, 0.5)),
            DHLink(0.02, -math.pi / 2, 0.43),
            DHLink(0, math.pi / 2, 0),
            DHLink(0, -math.pi / 2, 0.1),
        ]
    return SerialChain(links, convention)


def test_planar_fk_matches_hand_formula_in_both_conventions():
    q = np.array([0.3, -1.1])
    x = 0.7 * math.cos(0.3) + 0.4 * math.cos(-0.8)
    y = 0.7 * math.sin(0.3) + 0.4 * math.sin(-0.8)
    for conv in ("standard", "modified"):
        T = planar_rr(convention=conv).fk(q)
        assert T[:3, 3] == pytest.approx([x, y, 0], abs=1e-12)
        assert math.atan2(T[1, 0], T[0, 0]) == pytest.approx(-0.8)


@pytest.mark.parametrize("convention", ["standard", "modified"])
def test_jacobian_matches_finite_differences(convention):
    chain = puma_like(convention)
    rng = np.random.default_rng(1)
    for q in chain.random_q(rng, 5):
        assert chain.jacobian(q) == pytest.approx(numeric_jacobian(chain, q), abs=1e-7)


def test_prismatic_column_is_pure_translation_along_its_axis():
    chain = puma_like("standard")
    q = np.array([0.1, 0.2, 0.3, 0.4, 0.5, 0.6])
    J = chain.jacobian(q)
    z2 = chain.fk_all(q)[2, :3, 2]
    assert J[:3, 2] == pytest.approx(z2)
    assert J[3:, 2] == pytest.approx(np.zeros(3))


def test_batch_broadcasting_equals_loop():
    chain = puma_like("modified")
    Q = chain.random_q(np.random.default_rng(2), 12).reshape(3, 4, 6)
    T = chain.fk(Q)
    J = chain.jacobian(Q)
    assert T.shape == (3, 4, 4, 4) and J.shape == (3, 4, 6, 6)
    assert T[2, 1] == pytest.approx(chain.fk(Q[2, 1]))
    assert J[1, 3] == pytest.approx(chain.jacobian(Q[1, 3]))


def test_wrong_q_length_is_a_clear_error():
    with pytest.raises(ValueError, match="last axis 6"):
        puma_like("standard").fk(np.zeros(5))
    with pytest.raises(ValueError, match="revolute"):
        DHLink(0, 0, 0, kind="spherical")


def test_manipulability_of_planar_arm_is_l1_l2_abs_sin_q2():
    chain = planar_rr()
    q = np.array([0.4, 0.9])
    sv = chain.singular_values(q, rows=slice(0, 2))
    assert np.prod(sv) == pytest.approx(0.7 * 0.4 * abs(math.sin(0.9)))
    assert chain.sigma_min(np.array([0.4, 0.0]), rows=slice(0, 2)) == pytest.approx(0.0, abs=1e-12)


def test_limits_flags_and_dedupe_in_evaluate_solutions():
    chain = SerialChain([DHLink(1, 0, 0, qlim=(-1, 1)), DHLink(1, 0, 0, qlim=(-1, 1))])
    target = chain.fk(np.array([0.5, 0.5]))
    # Elbow-up and elbow-down; the second violates the limit on joint 1; a duplicate and
    # a miss are dropped.
    up, down = np.array([0.5, 0.5]), np.array([1.0, -0.5])
    sols = evaluate_solutions(chain, [up, up + 1e-9, down, [0, 0]], target, tol_orientation=10)
    assert len(sols) == 2
    assert sols[0].within_limits and sols[1].within_limits is True  # 1.0 is on the limit
    sols = evaluate_solutions(chain, [[0.5 + 2 * math.pi, 0.5]], target)
    assert sols[0].q == pytest.approx(up), "2π multiples wrapped into the limits"


def test_dls_pinv_is_plain_pinv_outside_region_and_bounded_inside():
    J = np.diag([1.0, 0.5, 1e-8])
    P, smin, lam = dls_pinv(J, epsilon=0.05, lambda_max=0.1)
    assert lam == pytest.approx(0.1, rel=1e-6)
    assert np.abs(P).max() <= 1 / (2 * 0.1) + 1e-9  # σ/(σ²+λ²) ≤ 1/(2λ)
    P, _, lam = dls_pinv(np.diag([1.0, 0.5, 0.2]), epsilon=0.05, lambda_max=0.1)
    assert lam == 0 and P == pytest.approx(np.diag([1, 2, 5.0]))


def test_newton_ik_converges_on_reachable_pose():
    chain = puma_like("standard")
    rng = np.random.default_rng(3)
    q_true = chain.random_q(rng)
    target = chain.fk(q_true)
    q, ok, _ = newton_ik(chain, target, q_true + 0.1)
    ep, eo = pose_error(chain.fk(q), target)
    assert ok and ep < 1e-5 and eo < 1e-5


def test_base_and_tool_frames_are_applied():
    base = rot_z(0.5)
    chain = SerialChain([DHLink(1, 0, 0)], base=base)
    assert chain.fk(np.array([0.0]))[:3, 3] == pytest.approx([math.cos(0.5), math.sin(0.5), 0])
