"""ED-7220C differential kinematics, 6-D pose projection, exported models."""

import math
import xml.etree.ElementTree as ET

import numpy as np
import pytest


def _numeric_jacobian(kin, q, h=1e-6):
    T0 = kin.fk(q)
    J = np.zeros((6, 5))
    for j in range(5):
        dq = np.zeros(5)
        dq[j] = math.degrees(h)
        Tp, Tm = kin.fk(q + dq), kin.fk(q - dq)
        J[:3, j] = (Tp[:3, 3] - Tm[:3, 3]) / (2 * h)
        W = (Tp[:3, :3] - Tm[:3, :3]) / (2 * h) @ T0[:3, :3].T
        J[3:, j] = [W[2, 1], W[0, 2], W[1, 0]]
    return J


def test_analytic_jacobian_matches_finite_differences(kin):
    rng = np.random.default_rng(5)
    q = rng.uniform(kin.limits_deg[:, 0], kin.limits_deg[:, 1], (20, 5))
    J = kin.jacobian(q)
    for k in range(20):
        assert np.abs(J[k] - _numeric_jacobian(kin, q[k])).max() < 1e-5


def test_manipulability_vanishes_at_the_singularities(kin):
    assert kin.manipulability([0, 0, 0, 0, 0]) < 1e-6  # full stretch
    assert kin.manipulability([0, 60, -120, 0, 0]) > 1e3
    # tool on the waist axis pointing down: the base only turns the gripper about itself
    _, q = kin.solve([1e-9, 0, 500], -90)
    assert kin.manipulability(q, position_only=True) < 1e-3 * kin.manipulability(
        [0, 60, -120, -30, 0], position_only=True
    )


def test_resolved_rate_reproduces_a_feasible_twist_and_reports_the_rest(kin):
    q = np.array([10.0, 50.0, -70.0, -40.0, 20.0])
    J = kin.jacobian(q)
    want = np.array([1.0, -2.0, 0.5, 3.0, -1.0])
    qdot, residual = kin.joint_rates(q, J @ np.radians(want), damping=1e-6)
    assert qdot == pytest.approx(want, abs=1e-4) and np.abs(residual).max() < 1e-6
    # a pure rotation about w (out of the arm's plane of reach): partly impossible
    w = np.array([-math.sin(math.radians(10)), math.cos(math.radians(10)), 0.0])
    twist = np.r_[0, 0, 0, np.cross([0, 0, 1], w)]
    _, residual = kin.joint_rates(q, twist)
    assert np.linalg.norm(residual) > 0.1


def test_ik_of_a_full_pose_projects_onto_what_the_arm_can_take(kin):
    q = np.array([20.0, 40.0, -60.0, -50.0, 30.0])
    T = kin.fk(q)
    sol, dropped = kin.ik_pose(T)
    assert dropped == pytest.approx(0.0, abs=1e-9)
    assert np.abs(sol.joints_deg - q).max(axis=-1).min() < 1e-9
    # tilt the requested frame 10 deg about the radial direction: that part is dropped
    u = np.array([math.cos(math.radians(20)), math.sin(math.radians(20)), 0.0])
    c, s = math.cos(math.radians(10)), math.sin(math.radians(10))
    K = np.array([[0, -u[2], u[1]], [u[2], 0, -u[0]], [-u[1], u[0], 0]])
    R = np.eye(3) + s * K + (1 - c) * K @ K
    T2 = T.copy()
    T2[:3, :3] = R @ T[:3, :3]
    p, pitch, roll, dropped = kin.project_pose(T2)
    assert p == pytest.approx(T[:3, 3]) and 0 < dropped <= 10.0 + 1e-9


def test_urdf_chain_reproduces_fk(kin):
    from edarm.robots.ed7220c import urdf

    root = ET.fromstring(urdf(kin))
    joints = [j for j in root.findall("joint") if j.get("type") == "revolute"]
    assert [j.get("name") for j in joints] == ["base", "shoulder", "elbow", "wrist_pitch", "wrist_roll"]

    def rpy(r, p, y):
        def rx(a):
            return np.array([[1, 0, 0], [0, math.cos(a), -math.sin(a)], [0, math.sin(a), math.cos(a)]])

        def ry(a):
            return np.array([[math.cos(a), 0, math.sin(a)], [0, 1, 0], [-math.sin(a), 0, math.cos(a)]])

        def rz(a):
            return np.array([[math.cos(a), -math.sin(a), 0], [math.sin(a), math.cos(a), 0], [0, 0, 1]])

        return rz(y) @ ry(p) @ rx(r)

    rng = np.random.default_rng(2)
    for q in rng.uniform(kin.limits_deg[:, 0], kin.limits_deg[:, 1], (10, 5)):
        T = np.eye(4)
        for jn, qi in zip(joints, np.radians(q)):
            o = jn.find("origin")
            A = np.eye(4)
            A[:3, :3] = rpy(*map(float, o.get("rpy").split()))
            A[:3, 3] = list(map(float, o.get("xyz").split()))
            Rq = np.eye(4)
            Rq[:2, :2] = [[math.cos(qi), -math.sin(qi)], [math.sin(qi), math.cos(qi)]]
            T = T @ A @ Rq
        ref = kin.fk(q)
        assert np.abs(T[:3, 3] * 1000 - ref[:3, 3]).max() < 1e-6
        assert np.abs(T[:3, :3] - ref[:3, :3]).max() < 1e-9
        lim = joints[0].find("limit")
        assert float(lim.get("lower")) == pytest.approx(math.radians(kin.limits_deg[0, 0]))


def test_ed7220c_chain_and_scalar_ik_agree_with_the_vectorised_ik(kin):
    from edarm.robots.chain import pose_error
    from edarm.robots.ed7220c import ED7220CSolver, ik_scalar, make_chain

    ch = make_chain(kin)
    rng = np.random.default_rng(4)
    q = rng.uniform(kin.limits_deg[:, 0], kin.limits_deg[:, 1], (200, 5))
    T = ch.fk(np.radians(q))
    assert np.abs(T[:, :3, 3] * 1000 - kin.fk(q)[:, :3, 3]).max() < 1e-9
    solver = ED7220CSolver(kin)
    qb, reach = solver.solve_batch(T)
    for k in range(200):
        scalar = ik_scalar(kin, T[k].tolist())
        assert len(scalar) == 4
        ep, eo = pose_error(ch.fk(np.array(scalar)), T[k])
        assert ep.max() < 1e-9 and eo.max() < 1e-9
        assert np.abs(np.angle(np.exp(1j * (qb[k] - np.radians(q[k]))))).max(axis=-1).min() < 1e-9
