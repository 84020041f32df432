"""Trajectories: boundary conditions, LSPB feasibility, time scaling to limits, via points,
and the three Cartesian-path problems of paper §3.2 on constructed cases."""

import numpy as np
import pytest

from edarm_config.errors import EXIT_USAGE
from edarm.trajectory import (
    BranchError,
    JointRateError,
    LspbInfeasible,
    TrajectoryError,
    WorkspaceError,
    cartesian_line,
    cubic,
    joint_path,
    lspb,
    min_duration,
    quintic,
)


def ends(seg):
    q, qd, qdd = seg.evaluate(np.array([0.0, seg.duration]))
    return q, qd, qdd


def test_cubic_boundary_conditions_hold_exactly():
    seg = cubic([0.0, 10.0, -5.0], [5.0, -3.0, -5.0], 2.5, v0=[1.0, 0.0, 2.0], vf=[0.0, 2.0, -1.0])
    q, qd, _ = ends(seg)
    np.testing.assert_allclose(q, [[0, 10, -5], [5, -3, -5]], rtol=0, atol=1e-12)
    np.testing.assert_allclose(qd, [[1, 0, 2], [0, 2, -1]], rtol=0, atol=1e-12)


def test_quintic_boundary_conditions_hold_exactly():
    seg = quintic([0.0, 10.0], [5.0, -3.0], 1.7, v0=[1.0, 0.0], vf=[0.0, 2.0], a0=[0.5, -4.0], af=[0.0, -1.0])
    q, qd, qdd = ends(seg)
    np.testing.assert_allclose(q, [[0, 10], [5, -3]], rtol=0, atol=1e-12)
    np.testing.assert_allclose(qd, [[1, 0], [0, 2]], rtol=0, atol=1e-12)
    np.testing.assert_allclose(qdd, [[0.5, -4], [0, -1]], rtol=0, atol=1e-12)


def test_polynomial_derivatives_match_finite_differences():
    seg = quintic([1.0], [4.0], 2.0, v0=[0.3], vf=[-0.2], a0=[1.0], af=[0.5])
    t = np.linspace(0.1, 1.9, 7)
    h = 1e-6
    q_p, q_m = seg.evaluate(t + h)[0], seg.evaluate(t - h)[0]
    _, qd, qdd = seg.evaluate(t)
    np.testing.assert_allclose(qd, (q_p - q_m) / (2 * h), atol=1e-6)
    qd_p, qd_m = seg.evaluate(t + h)[1], seg.evaluate(t - h)[1]
    np.testing.assert_allclose(qdd, (qd_p - qd_m) / (2 * h), atol=1e-5)


def test_lspb_ends_at_rest_and_blends_continuously():
    seg = lspb([0.0, 20.0], [10.0, 14.0], 4.0, [3.0, 2.0])
    q, qd, _ = ends(seg)
    np.testing.assert_allclose(q, [[0, 20], [10, 14]], atol=1e-12)
    np.testing.assert_allclose(qd, 0, atol=1e-12)
    tb = seg.blend
    np.testing.assert_allclose(tb, [(3 * 4 - 10) / 3, (2 * 4 - 6) / 2], atol=1e-12)  # eq. 3.25, |Δ|
    for j in range(2):
        t = np.array([tb[j] - 1e-9, tb[j] + 1e-9, 4.0 - tb[j] - 1e-9, 4.0 - tb[j] + 1e-9])
        qq, vv, _ = seg.evaluate(t)
        assert abs(qq[0, j] - qq[1, j]) < 1e-6 and abs(qq[2, j] - qq[3, j]) < 1e-6
        assert abs(vv[0, j] - vv[1, j]) < 1e-6 and abs(vv[2, j] - vv[3, j]) < 1e-6
    _, qd_mid, _ = seg.evaluate(np.array([2.0]))
    np.testing.assert_allclose(np.abs(qd_mid[0]), [3.0, 2.0])
    q_mid, _, _ = seg.evaluate(np.array([2.0]))
    np.testing.assert_allclose(q_mid[0], [5.0, 17.0])  # symmetric: midpoint at t_f/2


@pytest.mark.parametrize("speed", [2.5, 1.0, 5.0001])
def test_lspb_infeasible_speed_is_rejected(speed):
    with pytest.raises(LspbInfeasible, match=r"2\.5 < V <= 5 .*eq\. 3\.27") as exc:
        lspb([0.0], [10.0], 4.0, [speed])
    assert exc.value.exit_code == EXIT_USAGE


def test_lspb_triangle_edge_is_allowed():
    seg = lspb([0.0], [10.0], 4.0, [5.0])  # V = 2Δ/T: t_b = T/2
    assert seg.blend[0] == pytest.approx(2.0)


def test_bad_duration_is_a_usage_error():
    with pytest.raises(TrajectoryError, match="positive number of seconds"):
        cubic([0.0], [1.0], 0.0)


@pytest.mark.parametrize("profile", ["cubic", "quintic", "lspb"])
def test_min_duration_reaches_but_never_exceeds_the_limits(profile):
    delta = np.array([100.0, -30.0, 5.0])
    vmax, amax = np.array([25.0, 50.0, 90.0]), np.array([400.0, 900.0, 1500.0])
    T = min_duration(delta, vmax, amax, profile)
    traj = joint_path([np.zeros(3), delta], vmax, amax, profile, names=("a", "b", "c"))
    assert traj.duration == pytest.approx(T, rel=1e-6)
    vpk, apk = traj.peak_rates()
    assert np.all(vpk <= vmax * (1 + 1e-6)) and np.all(apk <= amax * (1 + 1e-6))
    # the binding joint is at its limit (to sampling accuracy): the duration is not padded
    assert max(np.max(vpk / vmax), np.max(apk / amax)) > 0.97


@pytest.mark.parametrize("profile", ["cubic", "quintic", "lspb"])
def test_joint_path_through_via_points(profile, limits):
    vmax, amax = limits
    pts = np.array([[0, 0, 0, 0, 0], [30, 40, -20, 10, 0], [60, 20, 10, -30, 90], [0, 10, 0, 0, 0]], float)
    traj = joint_path(pts, vmax, amax, profile)
    q, qd, _ = traj.sample(traj.waypoints_time)
    np.testing.assert_allclose(q, pts, atol=1e-9)
    np.testing.assert_allclose(qd[[0, -1]], 0.0, atol=1e-9)
    vpk, apk = traj.peak_rates()
    assert np.all(vpk <= vmax * (1 + 1e-6)) and np.all(apk <= amax * (1 + 1e-6))
    # velocity is continuous through the vias: between two samples it changes by no more
    # than the acceleration limit allows
    t = np.linspace(0, traj.duration, 4001)
    _, v, _ = traj.sample(t)
    assert np.all(np.abs(np.diff(v, axis=0)) <= amax * (t[1] - t[0]) * 1.01 + 1e-9)


def test_joint_path_given_times_are_slowed_not_broken(limits):
    vmax, amax = limits
    pts = [[0, 0, 0, 0, 0], [90, 0, 0, 0, 0]]
    fast = joint_path(pts, vmax, amax, "quintic", times=[0.0, 0.5])
    assert fast.duration > 0.5
    assert fast.peak_rates()[0][0] <= vmax[0] * (1 + 1e-6)
    slow = joint_path(pts, vmax, amax, "quintic", times=[0.0, 20.0])
    assert slow.duration == pytest.approx(20.0)
    with pytest.raises(TrajectoryError, match="start at 0 and increase"):
        joint_path(pts, vmax, amax, times=[0.0, 0.0])


def test_cartesian_line_is_straight_with_interpolated_pitch(kin, limits):
    vmax, amax = limits
    _, q0 = kin.solve([300, -150, 300], -90)
    plan = cartesian_line(kin, q0, [300, 150, 250], -60, None, vmax, amax)
    t, q = plan.sample_uniform(0.02)
    pose = kin.fk_pose(q)
    p0, p1 = np.array([300, -150, 300.0]), np.array([300, 150, 250.0])
    d = p1 - p0
    rel = pose.position - p0
    off_line = np.linalg.norm(rel - np.outer(rel @ d / (d @ d), d), axis=1)
    assert off_line.max() < 1e-6
    frac = rel @ d / (d @ d)
    np.testing.assert_allclose(pose.pitch_deg, -90 + 30 * frac, atol=1e-6)
    np.testing.assert_allclose(pose.position[-1], p1, atol=1e-6)
    # the chosen duration keeps every joint inside its limits
    qd = np.gradient(q, t, axis=0)
    assert np.all(np.abs(qd).max(axis=0) <= vmax * 1.05)


def test_cartesian_problem_1_intermediate_points_unreachable(kin, limits):
    """Both ends reachable, the middle lies in the 50 deg sector behind the base."""
    vmax, amax = limits
    _, q0 = kin.solve([-300, -200, 200], -90)
    kin.solve([-300, 200, 200], -90)  # the goal itself is reachable
    with pytest.raises(
        WorkspaceError, match=r"leaves the workspace [\d.]+% of the way.*base -?1\d\d\.\d\d deg outside \[-155, 155\]"
    ):
        cartesian_line(kin, q0, [-300, 200, 200], -90, None, vmax, amax)


def test_cartesian_problem_2_joint_rates_near_the_waist_axis(kin, limits):
    """A line passing 10 mm from the waist axis: the base would have to spin."""
    vmax, amax = limits
    _, q0 = kin.solve([10, -150, 800], 90, elbow="down")
    with pytest.raises(
        JointRateError, match=r"base would need \d+ deg/s .*near a singularity \(10\.0 mm from the waist axis\)"
    ) as exc:
        cartesian_line(kin, q0, [10, 150, 800], 90, None, vmax, amax, duration=3.0)
    err = exc.value
    assert err.min_duration_s > 3.0
    # The offered slower time scaling is accepted and stays inside the limits.
    plan = cartesian_line(kin, q0, [10, 150, 800], 90, None, vmax, amax, duration=err.min_duration_s)
    assert plan.duration == pytest.approx(err.retimed.duration)
    t, q = plan.sample_uniform(plan.duration / 4000)
    qd = np.gradient(q, t, axis=0)
    assert np.abs(qd[:, 0]).max() <= vmax[0] * 1.02
    assert np.abs(qd[:, 0]).max() >= vmax[0] * 0.9  # and it is not padded needlessly
    # away from the axis the same line is fast
    _, q0 = kin.solve([100, -150, 800], 90, elbow="down")
    assert cartesian_line(kin, q0, [100, 150, 800], 90, None, vmax, amax).duration < err.min_duration_s / 5


def test_cartesian_problem_3_start_and_goal_in_different_solutions(kin, limits):
    vmax, amax = limits
    start, goal = [300, 0, 575], [175, 0, 700]
    within_start = kin.ik(start, 45).within_limits
    within_goal = kin.ik(goal, 45).within_limits
    assert within_start.tolist()[:2] == [True, False] and within_goal.tolist()[:2] == [False, True]
    _, q0 = kin.solve(start, 45)
    with pytest.raises(
        BranchError,
        match=r"not in one IK solution .*starts front-up .*shoulder 130\.\d\d deg outside .*reachable as front-down",
    ):
        cartesian_line(kin, q0, goal, 45, None, vmax, amax)


def test_cartesian_roll_turns_the_way_the_joint_can(kin, limits):
    vmax, amax = limits
    q0 = np.array([0.0, 30.0, -60.0, -60.0, 170.0])
    plan = cartesian_line(kin, q0, kin.fk(q0)[:3, 3] + [0, 0, 20], -90, -170, vmax, amax)
    _, q = plan.sample_uniform(plan.duration / 50)
    assert q[-1, 4] == pytest.approx(-170.0) and np.all(np.abs(q[:, 4]) <= 180.0)
    assert np.all(np.diff(q[:, 4]) <= 1e-9)  # 170 -> -170 the long way, never across the stop


def test_adaptive_timing_slows_down_only_near_the_singularity(kin, limits):
    from edarm.trajectory import sample_plan

    vmax, amax = limits
    _, q0 = kin.solve([10, -150, 800], 90, elbow="down")
    uniform = cartesian_line(kin, q0, [10, 150, 800], 90, None, vmax, amax)
    adaptive = cartesian_line(kin, q0, [10, 150, 800], 90, None, vmax, amax, timing="adaptive")
    assert adaptive.duration < uniform.duration / 10
    dt = 0.02
    plan = sample_plan(adaptive, dt, vmax=vmax)
    vel = np.diff(plan.q, axis=0) / dt
    acc = np.diff(vel, axis=0) / dt
    assert np.all(np.abs(vel).max(axis=0) <= vmax * (1 + 1e-9))
    assert np.all(np.abs(acc).max(axis=0) <= amax)
    # still the straight line
    pos = kin.fk(plan.q)[:, :3, 3]
    assert np.abs(pos[:, [0, 2]] - [10, 800]).max() < 1e-6
    with pytest.raises(JointRateError, match=r"fastest safe timing takes \d+\.\d\d s"):
        cartesian_line(kin, q0, [10, 150, 800], 90, None, vmax, amax, duration=2.0, timing="adaptive")
