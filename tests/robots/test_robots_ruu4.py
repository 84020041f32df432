"""4-RUU parallel manipulator (docs/references.md#ruu4): IK per leg, FK assembly modes (complete against a
multi-start search), IK∘FK consistency, Jacobians, singularity flags, workspace map."""

import math

import numpy as np
import pytest

from edarm.robots import ruu4

ROBOT = ruu4.RUU4()


def sample_configs(rng, count):
    """(pose, θ) pairs from random reachable poses and random working modes."""
    out = []
    while len(out) < count:
        X = np.array(
            [rng.uniform(-0.05, 0.05), rng.uniform(-0.05, 0.05), rng.uniform(0.03, 0.17), rng.uniform(-0.6, 0.6)]
        )
        th, ok = ROBOT.inverse(X)
        if ok.all():
            out.append((X, th[np.arange(4), rng.integers(0, 2, 4)]))
    return out


def test_inverse_satisfies_every_leg_closure_in_both_modes():
    rng = np.random.default_rng(30)
    X = np.array([0.01, -0.02, 0.1, 0.3])
    th, ok = ROBOT.inverse(X)
    assert ok.all()
    for mode in range(2):
        assert np.abs(ROBOT.closure_error(X, th[:, mode])).max() < 1e-12
    # Vectorised over a batch, identical to one-by-one.
    Xs = np.array([c[0] for c in sample_configs(rng, 20)])
    thb, okb = ROBOT.inverse(Xs)
    assert thb[7] == pytest.approx(ROBOT.inverse(Xs[7])[0])


def test_forward_contains_the_pose_ik_started_from():
    rng = np.random.default_rng(31)
    for X, theta in sample_configs(rng, 80):
        modes = ROBOT.forward(theta)
        assert len(modes) % 2 == 0 and len(modes) <= 12
        assert np.min(np.linalg.norm(modes - X, axis=1)) < 1e-9
        for Y in modes:
            assert np.abs(ROBOT.closure_error(Y, theta)).max() < 1e-9


@pytest.mark.slow
def test_forward_is_complete_against_multistart_newton():
    rng = np.random.default_rng(32)
    for _X, theta in sample_configs(rng, 3):
        modes = ROBOT.forward(theta)
        for _ in range(150):
            Y = np.array(
                [rng.uniform(-0.3, 0.3), rng.uniform(-0.3, 0.3), rng.uniform(-0.2, 0.2), rng.uniform(-math.pi, math.pi)]
            )
            for _ in range(40):
                g = 0.5 * (np.sum((ROBOT.platform_points(Y) - ROBOT.crank_points(theta)) ** 2, -1) - ROBOT.params.r**2)
                A, _ = ROBOT.jacobians(Y, theta)
                try:
                    Y = Y - np.linalg.lstsq(A, g, rcond=None)[0]
                except np.linalg.LinAlgError:
                    break
            if np.abs(ROBOT.closure_error(Y, theta)).max() < 1e-10:
                Y[3] = math.remainder(Y[3], 2 * math.pi)
                dist = np.linalg.norm(modes[:, :3] - Y[:3], axis=1) + np.abs(
                    np.remainder(modes[:, 3] - Y[3] + math.pi, 2 * math.pi) - math.pi
                )
                assert dist.min() < 1e-7, f"missed assembly mode {Y}"


def test_ik_of_every_fk_mode_returns_the_joints():
    rng = np.random.default_rng(33)
    for _, theta in sample_configs(rng, 20):
        for Y in ROBOT.forward(theta):
            th, ok = ROBOT.inverse(Y)
            assert ok.all()
            err = np.min(np.abs(np.angle(np.exp(1j * (th - theta[:, None])))), axis=1)
            assert err.max() < 1e-8


def test_velocity_jacobian_matches_finite_differences():
    X = np.array([0.01, 0.02, 0.11, 0.2])
    theta = ROBOT.inverse_mode(X, (1, -1, 1, -1))[0]
    J = ROBOT.velocity_jacobian(X, theta)
    h = 1e-7
    num = np.zeros((4, 4))
    modes0 = ROBOT.forward(theta)
    for i in range(4):
        dth = np.zeros(4)
        dth[i] = h
        modes = ROBOT.forward(theta + dth)
        Y = modes[np.argmin(np.linalg.norm(modes - X, axis=1))]
        num[:, i] = (Y - X) / h
    assert np.min(np.linalg.norm(modes0 - X, axis=1)) < 1e-9
    assert J == pytest.approx(num, abs=1e-5)


def test_platform_in_base_plane_is_a_direct_singularity():
    X = np.array([0.0, 0.0, 0.0, 0.5])  # z = 0: no leg can resist a vertical force
    theta, ok = ROBOT.inverse_mode(X, (1, -1, 1, -1))
    assert ok
    direct, inverse = ROBOT.singularity_measures(X, theta)
    assert direct < 1e-12 and inverse > 0.1
    assert ROBOT.classify(X, theta) == "direct"


def test_stretched_leg_is_an_inverse_singularity():
    p = ROBOT.params
    z = 0.1
    rho = math.sqrt(p.r**2 - z**2)
    # Leg 1 stretched in the base plane: |C1xy − A1| = l + ρ along x.
    x = p.a + p.l + rho - p.b
    X = np.array([x, 0.0, z, 0.0])
    theta, ok = ROBOT.inverse(X)
    assert ok[0]
    assert theta[0, 0] == pytest.approx(theta[0, 1], abs=1e-6)  # the two modes merge
    th = np.nan_to_num(theta[:, 0])
    _, inverse = ROBOT.singularity_measures(X, th)
    assert inverse < 1e-6


def test_workspace_map_marks_singular_and_near_singular_points():
    xs = np.linspace(-0.2, 0.2, 41)
    code, direct, inverse = ROBOT.workspace_map(xs, xs, z=0.10)
    assert set(np.unique(code)) >= {0, 1, 2}
    assert np.all(np.isnan(direct[code == 0]))
    low = ROBOT.workspace_map(xs, xs, z=1e-4)[0]
    assert np.count_nonzero(low == 3) > 0.5 * np.count_nonzero(low > 0)


def test_bad_design_parameter_is_rejected():
    with pytest.raises(ValueError, match="parameter r"):
        ruu4.RUUParams(r=0.0)


def test_common_solver_api_returns_all_working_modes_with_flags():
    X = np.array([0.01, -0.02, 0.11, 0.3])
    res = ROBOT.solve(X)
    assert len(res.solutions) == 16
    assert all(s.position_error < 1e-12 for s in res.solutions)
    limited = ruu4.RUU4(qlim=((-1.0, 1.0),) * 4).solve(X)
    assert any(not s.within_limits for s in limited.solutions)
    far = ROBOT.solve(np.array([1.0, 0.0, 0.1, 0.0]))
    assert not far.success and far.info["unreachable_legs"]
