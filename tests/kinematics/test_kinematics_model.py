"""FK/IK of the ED-7220C: conventions, the generic DH cross-check, the paper's errors,
the 10,000-pose round trip, reachability messages, counts conversion."""

import math
import pathlib
import re
import sys

import numpy as np
import pytest

from edarm_config.errors import UsageError
from edarm.kinematics import ARM_JOINTS, BRANCHES, Geometry, Kinematics, ReachError, pitch_roll, wrap_deg

from edarm_config import DEFAULT_CONFIG, load_config

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[2] / "benchmarks"))  # the benchmark scripts
from kinematics_bench import roundtrip, throughput  # noqa: E402


def dh_product(rows, q_rad):
    """Independent modified-DH product (kept here so the cross-check does not share code)."""
    T = np.eye(4)
    for (alpha, a, d, off), th in zip(rows, q_rad):
        ca, sa, ct, st = math.cos(alpha), math.sin(alpha), math.cos(th + off), math.sin(th + off)
        A = np.array([[ct, -st, 0, a], [st * ca, ct * ca, -sa, -sa * d], [st * sa, ct * sa, ca, ca * d], [0, 0, 0, 1]])
        T = T @ A
    return T


def test_geometry_comes_from_the_config(kin):
    g = load_config(DEFAULT_CONFIG).geometry
    assert (kin.geometry.d1, kin.geometry.a2, kin.geometry.a3, kin.geometry.d5) == (g.d1_mm, g.a2_mm, g.a3_mm, g.d5_mm)


def test_zero_pose_is_stretched_forward_with_the_documented_tool_frame(kin):
    g = kin.geometry
    T = kin.fk([0, 0, 0, 0, 0])
    np.testing.assert_allclose(T[:3, 3], [g.a2 + g.a3 + g.d5, 0, g.d1], atol=1e-12)
    # tool x down, y left, z (approach) forward
    np.testing.assert_allclose(T[:3, :3], [[0, 0, 1], [0, 1, 0], [-1, 0, 0]], atol=1e-12)


@pytest.mark.parametrize(
    "q, expect",
    [
        ([0, 90, 0, 0, 0], lambda g: [0, 0, g.d1 + g.a2 + g.a3 + g.d5]),  # shoulder lifts
        ([90, 0, 0, 0, 0], lambda g: [0, g.a2 + g.a3 + g.d5, g.d1]),  # base turns CCW
        ([0, 0, 90, 0, 0], lambda g: [g.a2, 0, g.d1 + g.a3 + g.d5]),  # elbow lifts
        ([0, 0, 0, 90, 0], lambda g: [g.a2 + g.a3, 0, g.d1 + g.d5]),  # wrist lifts
        ([0, 0, 0, -90, 0], lambda g: [g.a2 + g.a3, 0, g.d1 - g.d5]),  # gripper down
    ],
)
def test_positive_directions(kin, q, expect):
    np.testing.assert_allclose(kin.fk(q)[:3, 3], expect(kin.geometry), atol=1e-9)


def test_positive_roll_is_right_handed_about_the_gripper_axis(kin):
    R0 = kin.fk([0, 0, 0, 0, 0])[:3, :3]
    R1 = kin.fk([0, 0, 0, 0, 30])[:3, :3]
    rel = R0.T @ R1  # rotation in the tool frame: about +z by +30 deg
    c, s = math.cos(math.radians(30)), math.sin(math.radians(30))
    np.testing.assert_allclose(rel, [[c, -s, 0], [s, c, 0], [0, 0, 1]], atol=1e-12)


def test_fk_agrees_with_a_generic_dh_product_of_the_corrected_table(kin):
    rng = np.random.default_rng(7)
    q = rng.uniform(-180, 180, size=(500, 5))
    rows = kin.geometry.dh_rows()
    closed = kin.fk(q)
    try:
        from edarm.robots.chain import DHLink, SerialChain
    except ImportError:  # edarm.robots' generic chain not there: the local product still checks
        generic = np.array([dh_product(rows, np.radians(qi)) for qi in q])
    else:
        chain = SerialChain([DHLink(a=a, alpha=al, d=d, theta_offset=off) for al, a, d, off in rows], "modified")
        generic = chain.fk(np.radians(q))
        np.testing.assert_allclose(generic[:20], [dh_product(rows, np.radians(qi)) for qi in q[:20]], atol=1e-9)
    np.testing.assert_allclose(closed, generic, atol=1e-9)


def test_corrected_a_matrices_multiply_to_fk(kin):
    q = np.array([[10.0, 20.0, -30.0, 25.0, 40.0], [-100.0, 120.0, 60.0, -90.0, 170.0]])
    A = kin.a_matrices(q)
    for k in range(2):
        T = np.linalg.multi_dot(list(A[k]))
        np.testing.assert_allclose(T, kin.fk(q[k]), atol=1e-9)
        for Ai in A[k]:  # each is a proper rigid transform, unlike the printed ones
            np.testing.assert_allclose(Ai[:3, :3].T @ Ai[:3, :3], np.eye(3), atol=1e-12)


def test_uncorrected_table_2_1_puts_the_shoulder_positive_downwards(kin):
    g = kin.geometry
    rows = g.dh_rows()
    paper = [rows[0], (math.radians(-90), 0.0, 0.0, 0.0), rows[2], (0.0, g.a3, 0.0, 0.0), rows[4]]
    z_up = dh_product(paper, np.radians([0, 30, 0, 0, 0]))[2, 3]
    assert z_up < g.d1  # +30 deg of shoulder lowers the arm: contradicts Table A.3's +130/-35


def test_printed_a_matrices_are_not_homogeneous_transforms():
    """Rotation blocks of eq. 2.11–2.15 as printed (θ = 30°): none is orthonormal."""
    c, s = math.cos(math.radians(30)), math.sin(math.radians(30))
    A1 = np.array([[c, -s, 0], [s, c, -c], [0, 0, 1]])  # eq. 2.11 (A3, A4 alike)
    A2 = np.array([[c, 0, -s], [s, c, -c], [0, -1, 0]])  # eq. 2.12
    A5 = np.array([[c, 0, -s], [s, 0, -c], [0, -1, 0]])  # eq. 2.15
    for R in (A1, A2, A5):
        assert np.abs(R.T @ R - np.eye(3)).max() > 0.1


def test_printed_eq_2_20_pz_has_the_wrong_sign_on_d5(kin):
    g = kin.geometry
    q = np.array([0.0, 20.0, -30.0, 40.0, 0.0])
    t2, t23, t234 = np.radians([q[1], q[1] + q[2], q[1] + q[2] + q[3]])
    printed = -math.sin(t234) * g.d5 + g.a3 * math.sin(t23) + g.a2 * math.sin(t2) + g.d1
    corrected = math.sin(t234) * g.d5 + g.a3 * math.sin(t23) + g.a2 * math.sin(t2) + g.d1
    assert kin.fk(q)[2, 3] == pytest.approx(corrected, abs=1e-9)
    assert abs(printed - corrected) > 10


def test_fk_pitch_and_roll_follow_eq_2_23_in_front(kin):
    pose = kin.fk_pose([10, 20, -30, 25, 40])
    assert float(pose.pitch_deg) == pytest.approx(15.0)
    assert float(pose.roll_deg) == pytest.approx(40.0)


def test_roundtrip_10000_poses_both_branches(kin):
    stats = roundtrip(kin, poses=10000, seed=1, tol_mm=1e-6)
    assert stats["success_rate"] == 1.0
    assert stats["max_position_error_mm"] <= 1e-6
    assert stats["both_elbow_branches_rate"] == 1.0
    assert 0.0 < stats["partner_within_limits_rate"] < 1.0  # limits do cut some branches


def test_throughput_is_measured_not_assumed(kin):
    tp = throughput(kin, batch=20000, repeats=1)
    assert tp["poses_per_s"] > 0 and tp["batch"] == 20000


def test_ik_of_fk_contains_q_also_when_reaching_over_the_top(kin):
    q = np.array([30.0, 120.0, 20.0, 10.0, -50.0])  # tool behind the waist axis
    pose = kin.fk_pose(q)
    assert pose.position[0] * math.cos(math.radians(30)) + pose.position[1] * math.sin(math.radians(30)) < 0
    sol = kin.ik(pose.position, pose.pitch_deg, pose.roll_deg)
    err = np.abs(wrap_deg(sol.joints_deg - q)).max(axis=-1)
    assert BRANCHES[int(np.argmin(err))].startswith("back")
    assert err.min() < 1e-9


def test_elbow_up_means_theta3_negative(kin):
    sol = kin.ik([350, 0, 300], -90)
    for k, name in enumerate(BRANCHES):
        th3 = sol.joints_deg[k, 2]
        assert (th3 <= 0) if name.endswith("up") else (th3 >= 0)


def test_out_of_reach_says_by_how_much(kin):
    with pytest.raises(
        ReachError,
        match=r"out of reach: the wrist axis would be 845\.0 mm from the shoulder axis \(405 mm too far\), the arm reaches 440 mm",
    ):
        kin.solve([1000, 0, 385], 0)


def test_out_of_reach_by_a_hair_is_not_rounded_into_a_contradiction(kin):
    # Wrist centre 1e-6 mm beyond full stretch: "440.0 mm ... reaches 440 mm" would read as reachable.
    x = kin.geometry.a2 + kin.geometry.a3 + kin.geometry.d5 + 1e-6
    with pytest.raises(ReachError) as exc:
        kin.solve([x, 0, kin.geometry.d1], 0)
    msg = str(exc.value)
    assert "440.000001" in msg and "1e-06 mm too far" in msg, msg


def test_limit_violation_names_the_joint(kin):
    # Straight behind the base (180 deg, the base covers only 310 deg), low: no solution.
    with pytest.raises(ReachError) as exc:
        kin.solve([-300, 0, 200], -90)
    msg = str(exc.value)
    assert "no solution inside the joint limits" in msg
    assert re.search(r"front-up: base -?180\.00 deg outside \[-155, 155\]", msg)
    assert "\n" not in msg


def test_solve_respects_elbow_and_prefers_the_nearest(kin):
    b_up, q_up = kin.solve([300, 0, 600], 0, elbow="up")
    b_dn, q_dn = kin.solve([300, 0, 600], 0, elbow="down")
    assert (b_up, b_dn) == ("front-up", "front-down")
    assert kin.solve([300, 0, 600], 0)[0] == "front-up"  # default order
    b, q = kin.solve([300, 0, 600], 0, current_deg=q_dn + 1.0)
    assert b == "front-down"
    with pytest.raises(ReachError, match="no elbow-down solution inside the joint limits .*wrist_pitch"):
        kin.solve([350, 0, 300], -90, elbow="down")
    with pytest.raises(UsageError, match="elbow must be"):
        kin.solve([350, 0, 300], -90, elbow="sideways")


def test_on_axis_base_hint(kin):
    q = np.array([40.0, 100.0, -60.0, 50.0, 0.0])
    # Choose pitch so the tool lands exactly on the waist axis: search the wrist angle.
    g = kin.geometry
    t2, t23 = math.radians(100), math.radians(40)
    r_wrist = g.a2 * math.cos(t2) + g.a3 * math.cos(t23)
    q[3] = math.degrees(math.acos(-r_wrist / g.d5)) - 40.0
    pose = kin.fk_pose(q)
    assert np.hypot(*pose.position[:2]) < 1e-9
    sol = kin.ik(pose.position, pose.pitch_deg, pose.roll_deg, base_hint_deg=40.0)
    assert np.abs(wrap_deg(sol.joints_deg - q)).max(axis=-1).min() < 1e-6


def test_counts_map_limits_onto_encoder_ends(kin):
    cfg = load_config(DEFAULT_CONFIG)
    lo = kin.to_counts(kin.limits_deg[:, 0])
    hi = kin.to_counts(kin.limits_deg[:, 1])
    for i, name in enumerate(ARM_JOINTS):
        j = cfg.joint(name)
        assert sorted([lo[i], hi[i]]) == pytest.approx(list(j.soft_limits))
    q = np.array([12.3, 45.6, -78.9, 10.1, -120.0])
    np.testing.assert_allclose(kin.from_counts(kin.to_counts(q)), q, atol=1e-12)
    counts = kin.counts_dict(q)
    assert set(counts) == set(ARM_JOINTS) and all(isinstance(v, int) for v in counts.values())
    # base: 1000 counts = 20.7 deg (paper ch. 5.3)
    assert kin.resolution_deg()[0] * 1000 == pytest.approx(20.67, abs=0.01)


def test_zero_pose_counts_are_mid_range_for_symmetric_joints(kin):
    c = kin.to_counts(np.zeros(5))
    cfg = load_config(DEFAULT_CONFIG)
    assert c[0] == pytest.approx(sum(cfg.joint("base").encoder_range) / 2)
    assert c[2] == pytest.approx(sum(cfg.joint("elbow").encoder_range) / 2)


def test_no_joint_config_means_no_counts():
    k = Kinematics(Geometry(385, 220, 220, 155))
    with pytest.raises(UsageError, match="no joint config"):
        k.to_counts(np.zeros(5))


def test_pitch_roll_of_a_batch_matches_fk_pose(kin):
    rng = np.random.default_rng(3)
    q = rng.uniform(kin.limits_deg[:, 0], kin.limits_deg[:, 1], size=(200, 5))
    pose = kin.fk_pose(q)
    p, r = pitch_roll(pose.matrix, q[:, 0])
    np.testing.assert_allclose(p, pose.pitch_deg)
    np.testing.assert_allclose(r, pose.roll_deg)
