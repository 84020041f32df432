"""COMAU SMART-3 S on a track (docs/references.md#comau-clik): chain geometry, stage-1 Jacobian, DLS against the
plain pseudo-inverse through a singularity, regulation, and the reconfiguration experiment."""

import math

import numpy as np
import pytest

from edarm.robots import comau_track as ct

CLIK = ct.ComauTrackClik()
CHAIN = CLIK.chain
SINGULAR_Q = np.array([1.05, -math.pi / 2, -2.5, 0.0, 0.0, 0.0, 0.0])


def test_wrist_point_is_on_axes_6_and_7_and_constraint_is_zero():
    rng = np.random.default_rng(40)
    for q in CHAIN.random_q(rng, 5):
        T = CHAIN.fk(q)
        frames = CHAIN.fk_all(q)
        p_wrist = T[:3, 3] - ct.D7 * T[:3, 2]
        assert p_wrist == pytest.approx(frames[6, :3, 3])
        # p' lies on the joint-6 axis (through o5 along z5).
        v = p_wrist - frames[5, :3, 3]
        assert np.linalg.norm(np.cross(v, frames[5, :3, 2])) < 1e-12
        # Geometric constraint: aᵀz5 = cos α6 = 0 for every configuration.
        assert T[:3, 2] @ frames[5, :3, 2] == pytest.approx(0.0, abs=1e-12)


def test_stage1_jacobian_matches_finite_differences():
    q = np.array([0.7, 0.3, -0.8, 0.5, 0.9, -0.4, 0.2])
    a_d = CHAIN.fk(q + 0.1)[:3, 2]
    x, J, _ = CLIK.stage1_terms(q, a_d)
    h = 1e-7
    for i in range(5):
        dq = np.zeros(7)
        dq[i] = h
        xp, _, _ = CLIK.stage1_terms(q + dq, a_d)
        assert (xp - x) / h == pytest.approx(J[:, i], abs=1e-5)


def test_paper_singular_start_pose_is_reproduced_and_singular():
    T = CHAIN.fk(SINGULAR_Q)
    assert T == pytest.approx(ct.experiment2_pose(), abs=2e-3)  # paper prints 3 digits
    _, J, _ = CLIK.stage1_terms(SINGULAR_Q, T[:3, 2])
    assert np.linalg.svd(J, compute_uv=False)[-1] < 1e-12


@pytest.mark.slow
def test_dls_bounds_joint_rates_through_a_singularity_where_pinv_does_not():
    # Task path = FK of a joint-space line crossing the singular configuration (q4 = 0).
    delta = np.array([0, 0, 0, 0.4, 0, 0, 0])
    duration = 1.0

    def pose_fn(t):
        q = SINGULAR_Q + (t / duration - 0.5) * delta
        h = 1e-6
        T = CHAIN.fk(q)
        return T, (CHAIN.fk(q + h * delta / duration) - T) / h

    q0 = SINGULAR_Q - 0.5 * delta
    damped = CLIK.track(q0, pose_fn, duration, damped=True)
    plain = CLIK.track(q0, pose_fn, duration, damped=False)
    assert damped["sigma_min"].min() < 1e-6  # the path really crosses it
    assert np.abs(damped["qdot"]).max() < 2.0  # the needed rate is 0.4 rad/s
    assert damped["ea_p"].max() < 1e-3
    assert np.abs(plain["qdot"]).max() > 100.0  # pseudo-inverse blows up
    assert damped["lambda"].max() > 0 and damped["lambda"].max() <= CLIK.gains.lambda_max


def test_regulation_converges_to_1e5_from_random_seeds():
    rng = np.random.default_rng(41)
    Q = CHAIN.random_q(rng, 40)
    q, done, _ = CLIK.solve_batch(CHAIN.fk(Q), CHAIN.random_q(rng, 40), restarts=3, rng=rng)
    assert done.mean() >= 0.95
    from edarm.robots.chain import pose_error

    ep, eo = pose_error(CHAIN.fk(q[done]), CHAIN.fk(Q[done]))
    assert ep.max() <= 1e-5 and eo.max() <= 1e-5


@pytest.mark.slow
def test_reconfiguration_out_of_the_singular_start():
    T0 = CHAIN.fk(SINGULAR_Q)
    log = CLIK.track(
        SINGULAR_Q, lambda t: (T0, np.zeros((4, 4))), 6.0, constraint_fn=ct.joint_constraint(2, -2.5, -math.pi / 2, 6.0)
    )
    assert log["sigma_min"][0] < 1e-9 and log["sigma_min"][-1] > 0.1  # left the singularity
    assert log["ea_p"].max() < 1e-3 and log["ea_o"].max() < 1e-2  # end effector held
    assert abs(log["q"][-1, 2] - (-math.pi / 2)) < 0.1  # constraint met
    assert np.abs(log["qdot"]).max() < 5.0


def test_quintic_straight_line_endpoints_and_rates():
    Ti, Tf = ct.experiment1_poses()
    f = ct.straight_line(Ti, Tf, 6.0)
    assert f(0.0)[0] == pytest.approx(Ti)
    assert f(6.0)[0] == pytest.approx(Tf)
    T, Td = f(2.0)
    h = 1e-6
    assert Td == pytest.approx((f(2.0 + h)[0] - T) / h, abs=1e-5)
    assert Tf[2, 3] - Ti[2, 3] == pytest.approx(-1.6)


# ----------------------------------------------------------------------------- compiled twin

needs_c = pytest.mark.skipif(
    not ct.native_available(), reason="the compiled CLIK needs a C compiler: install gcc (Debian: apt-get install gcc)"
)


@needs_c
def test_compiled_step_matches_numpy_at_end_stops_singularities_and_with_centring():
    import ctypes

    c = ct.ComauTrackClik(backend="native")
    py = ct.ComauTrackClik(backend="numpy")
    lib = ct.native_library()
    params = c._params(1e-5, 300, 10, 60, False)
    rng = np.random.default_rng(42)
    Q = CHAIN.random_q(rng, 120)
    targets = CHAIN.fk(CHAIN.random_q(rng, 120))
    Q[::4, 0] = CHAIN.qlim[0, 0]  # track on its lower stop ...
    Q[1::4, 0] = CHAIN.qlim[0, 1]  # ... and its upper one, with targets beyond
    beyond = Q + rng.normal(0.0, 0.05, Q.shape)  # the stop (its column drops out)
    beyond[::4, 0] -= 0.3
    beyond[1::4, 0] += 0.3
    targets[::4] = CHAIN.fk(beyond[::4])
    targets[1::4] = CHAIN.fk(beyond[1::4])
    Q[2::8] = SINGULAR_Q  # σmin = 0: the damping is at λmax
    locked = damped = 0
    for q, T in zip(Q, targets):
        for e_c in (0.0, 0.3):
            q_c, T_c = np.ascontiguousarray(q), np.ascontiguousarray(T)
            out, smin = np.zeros(7), np.zeros(1)
            assert (
                lib.comau_clik_step(
                    ctypes.byref(c._c_chain),
                    ctypes.byref(params),
                    q_c.ctypes.data,
                    T_c.ctypes.data,
                    int(e_c != 0),
                    e_c,
                    out.ctypes.data,
                    smin.ctypes.data,
                )
                == 0
            )
            cons = (np.array([[1.0, 0, 0, 0, 0]]), np.array([e_c])) if e_c else None
            ref, info = py._step_in_range(q[None], T[None], constraint=cons)
            assert np.abs(out - ref[0]).max() <= 1e-12 * max(1.0, np.abs(ref[0]).max())
            locked += e_c == 0 and q[0] in CHAIN.qlim[0] and abs(ref[0, 0]) < 1e-9
            damped += info["lambda"][0] > 0
    assert locked >= 20 and damped >= 10  # the special cases were really exercised


@needs_c
def test_compiled_restarts_draw_the_documented_samples():
    c = ct.ComauTrackClik(backend="native")
    T = CHAIN.fk(CHAIN.random_q(np.random.default_rng(1), 5))
    for restarts in (1, 4):
        # max_iter=0: every attempt stops at once, so q is the last attempt's start
        q, done, iters = c.solve_batch(T, np.zeros((5, 7)), max_iter=0, restarts=restarts, seed=99)
        want = ct.restart_samples(CHAIN.qlim, ct.seed_key(99), np.arange(5), restarts)
        assert np.array_equal(q, want) and not done.any() and not iters.any()
        assert CHAIN.within_limits(want).all()
    # counter-based: another batch composition draws the same samples for the same pose index
    assert np.array_equal(
        ct.restart_samples(CHAIN.qlim, 7, [3], 2)[0], ct.restart_samples(CHAIN.qlim, 7, [0, 1, 2, 3], 2)[3]
    )


@needs_c
@pytest.mark.parametrize("centre", [False, True])
def test_compiled_and_numpy_solves_agree(centre):
    """Same law, stop test and restarts: the two paths differ by rounding only, which can
    send a pose that passes an end stop or a singularity down another path (a few %)."""
    rng = np.random.default_rng(5)
    Q, seeds = CHAIN.random_q(rng, 120), CHAIN.random_q(rng, 120)
    T = CHAIN.fk(Q)
    qc, dc, ic = ct.ComauTrackClik(backend="native").solve_batch(T, seeds, seed=3, centre_track=centre)
    qp, dp, ip = ct.ComauTrackClik(backend="numpy").solve_batch(T, seeds, seed=3, centre_track=centre)
    assert dc.mean() >= 0.99 and dp.mean() >= 0.99
    dq = np.abs(ct.wrap_angle(qc - qp)).max(axis=1)
    assert np.mean(dq < 1e-8) >= 0.85 and np.mean(ic == ip) >= 0.85, (np.mean(dq < 1e-8), np.mean(ic == ip))
    from edarm.robots.chain import pose_error

    ep, eo = pose_error(CHAIN.fk(qc[dc]), T[dc])
    assert ep.max() <= 1e-5 and eo.max() <= 1e-5


@needs_c
def test_single_pose_solve_reports_what_evaluate_solutions_reports():
    from edarm.robots.chain import evaluate_solutions

    c = ct.ComauTrackClik(backend="native")
    rng = np.random.default_rng(8)
    for q_true, seed in zip(CHAIN.random_q(rng, 10), CHAIN.random_q(rng, 10)):
        T = CHAIN.fk(q_true)
        res = c.solve(T, seed)
        assert res.success and res.iterations > 0
        sol = res.solutions[0]
        ref = evaluate_solutions(CHAIN, [sol.q], T, 1e-5, 1e-5)[0]
        assert sol.within_limits == ref.within_limits
        assert sol.position_error == pytest.approx(ref.position_error, abs=1e-12)
        assert sol.orientation_error == pytest.approx(ref.orientation_error, abs=1e-9)
        assert sol.sigma_min == pytest.approx(ref.sigma_min, rel=1e-8)
        assert sol.manipulability == pytest.approx(ref.manipulability, rel=1e-8)
        # the single-pose call is pose 0 of a batch
        q, done, _ = c.solve_batch(T[None], seed[None])
        assert done[0] and np.array_equal(q[0], sol.q)


def test_bad_solver_parameters_are_refused_by_name():
    for backend in ("numpy",) + (("native",) if ct.native_available() else ()):
        c = ct.ComauTrackClik(backend=backend)
        T = CHAIN.fk(np.zeros((1, 7)))
        for kw in ({"restarts": 300}, {"stall_iter": 0}, {"max_iter": -1}):
            with pytest.raises(ValueError, match="restarts|stall_iter|max_iter"):
                c.solve_batch(T, np.zeros((1, 7)), **kw)
        with pytest.raises(ValueError, match="targets"):
            c.solve_batch(T, np.zeros((2, 7)))
    with pytest.raises(ValueError, match="backend"):
        ct.ComauTrackClik(backend="fortran")


def test_solve_without_a_compiler_falls_back_to_numpy(monkeypatch):
    from edarm.robots import native

    def no_compiler(name):
        raise native.NativeBuildError("the compiled kinematics need a C compiler: install gcc")

    monkeypatch.setattr(native, "load", no_compiler)
    monkeypatch.setattr(native, "_libs", {})
    monkeypatch.setattr(native, "_errors", {})
    c = ct.ComauTrackClik()
    assert c.backend == "numpy"
    q = np.array([1.0, 0.3, -0.5, 0.2, 0.4, -0.3, 0.1])
    assert c.solve(CHAIN.fk(q), q + 0.05).success
    with pytest.raises(native.NativeBuildError, match="C compiler"):
        ct.ComauTrackClik(backend="native")
    monkeypatch.undo()  # a compiler again, but switched off
    monkeypatch.setenv("EDARM_KIN_NATIVE", "0")
    assert ct.ComauTrackClik().backend == "numpy"
