"""The compiled solvers (native/lwa.c, native/iik6.c) return the numpy solvers' solution sets:
same number of solutions, same joints (to rounding), same limit flags, same singular values
and errors, same info, over seeded random poses, singular poses, out-of-reach poses and poses
reachable only outside the limits; the batched calls equal the one-pose calls."""

from __future__ import annotations

import math
import os
import shutil

import numpy as np
import pytest

from edarm.robots import iik6, schunk_lwa
from edarm.robots.chain import wrap_angle

if not (os.environ.get("CC") or shutil.which("cc") or shutil.which("gcc")):
    pytest.skip("the compiled kinematics need a C compiler: apt-get install gcc", allow_module_level=True)


def assert_same_result(got, ref, context=""):
    assert set(got.info) == set(ref.info), (context, got.info, ref.info)
    for key, value in ref.info.items():
        if isinstance(value, float):
            assert got.info[key] == pytest.approx(value, abs=1e-12), (context, key)
        else:
            assert got.info[key] == value, (context, key, got.info[key], value)
    assert got.solver == ref.solver
    assert len(got.solutions) == len(ref.solutions), (
        context,
        [s.q for s in got.solutions],
        [s.q for s in ref.solutions],
    )
    for a, b in zip(got.solutions, ref.solutions):
        # Joints agree to rounding; where the Jacobian is near singular (a double root, e.g.
        # θ4 = 0 of the IIK arm) a pose error of ~1e-13 leaves ~1e-13/σmin of play in the
        # joints, and both solvers' answers are equally exact there.
        play = 1e-9 + 1e-12 / max(b.sigma_min, 1e-12)
        assert np.abs(wrap_angle(a.q - b.q)).max() < play, (context, a.q, b.q, b.sigma_min)
        assert a.within_limits == b.within_limits, (context, a.q, b.q)
        # σ moves by at most |dJ/dq|·Δq (≲ the arm's length, < 2 m, per radian)
        assert a.sigma_min == pytest.approx(b.sigma_min, rel=1e-7, abs=1e-10 + 2 * play), context
        assert a.manipulability == pytest.approx(
            b.manipulability, rel=1e-7, abs=1e-10 + 2 * play * b.manipulability / max(b.sigma_min, 1e-300)
        ), context
        assert a.position_error == pytest.approx(b.position_error, abs=1e-12), context
        assert a.orientation_error == pytest.approx(b.orientation_error, abs=1e-12), context


# ---------------------------------------------------------------------- SCHUNK LWA
LWA_C = schunk_lwa.LWASolver(backend="native")
LWA_NP = schunk_lwa.LWASolver(backend="numpy")
LWA_CHAIN = LWA_NP.chain


def _lwa_cases():
    rng = np.random.default_rng(31)
    ch = LWA_CHAIN
    Q = ch.random_q(rng, 400)
    seeds = ch.random_q(rng, 400)
    cases = [(ch.fk(q), s, "random") for q, s in zip(Q, seeds)]
    # Table 2's singular cases: θ2, θ4, θ6 = 0 alone and together, θ4 = π (folded)
    for zero in ((1,), (3,), (5,), (1, 3), (3, 5), (1, 5), (1, 3, 5)):
        for q in ch.random_q(rng, 12):
            q = q.copy()
            q[list(zero)] = 0.0
            cases.append((ch.fk(q), ch.random_q(rng), f"zero {zero}"))
    # joints beyond their limits (θ2 ±130°, θ4 ±160°, θ6 ±170°): often reachable only outside them
    for j, deg in ((1, 130.0), (3, 160.0), (5, 170.0)):
        for q in ch.random_q(rng, 15):
            q = q.copy()
            q[j] = math.radians(deg) * rng.choice((-1.0, 1.0))
            cases.append((ch.fk(q), q, f"joint {j} outside"))
    # out of reach (the wrist point beyond L2 + L3) and seeds whose θ2 needs the search
    for q in ch.random_q(rng, 20):
        T = ch.fk(q)
        T[:3, 3] *= 3.0
        cases.append((T, q, "out of reach"))
    return cases


LWA_CASES = _lwa_cases()


def test_lwa_cases_cover_the_paths():
    """The case list reaches every branch it claims to: searches, refusals, each singular case."""
    seen = {"searched": 0, "reason": 0, "theta2": 0, "theta4": 0, "theta6": 0, "infeasible": 0}
    for T, seed, _ in LWA_CASES:
        r = LWA_NP.solve_within_limits(T, seed)
        seen["searched"] += bool(r.info.get("searched"))
        seen["reason"] += "reason" in r.info
        seen["infeasible"] += bool(r.solutions) and not r.feasible()
        for name in r.info.get("singular", []):
            seen[name] += 1
    assert min(seen.values()) > 0, seen


def test_lwa_within_limits_equals_numpy():
    for k, (T, seed, what) in enumerate(LWA_CASES):
        assert_same_result(LWA_C.solve_within_limits(T, seed), LWA_NP.solve_within_limits(T, seed), f"{k}: {what}")


def test_lwa_solve_with_given_and_chosen_theta2_equals_numpy():
    rng = np.random.default_rng(32)
    for q in LWA_CHAIN.random_q(rng, 100):
        T = LWA_CHAIN.fk(q)
        assert_same_result(LWA_C.solve(T, q), LWA_NP.solve(T, q), "theta2 = current")
        assert_same_result(LWA_C.solve(T), LWA_NP.solve(T), "no current joints")
        t2 = rng.uniform(-2.0, 2.0)  # often outside the solvable interval
        assert_same_result(LWA_C.solve(T, q, theta2=t2), LWA_NP.solve(T, q, theta2=t2), "theta2 given")


def test_lwa_batch_equals_one_pose_calls():
    Ts = np.array([c[0] for c in LWA_CASES])
    seeds = np.array([c[1] for c in LWA_CASES])
    batch = LWA_C.solve_batch(Ts, seeds)
    assert len(batch) == len(Ts)
    for T, seed, got in zip(Ts, seeds, batch):
        assert_same_result(got, LWA_NP.solve_within_limits(T, seed), "batch")
    numpy_batch = LWA_NP.solve_batch(Ts[:20], seeds[:20])
    for got, ref in zip(batch[:20], numpy_batch):
        assert_same_result(got, ref, "numpy batch")


def test_lwa_backend_is_reported():
    assert LWA_C.backend == "native" and LWA_NP.backend == "numpy"
    assert schunk_lwa.LWASolver().backend == "native"  # auto, with a compiler here
    with pytest.raises(ValueError, match="backend must be one of"):
        schunk_lwa.LWASolver(backend="C")


def test_lwa_edge_values():
    q = np.zeros(7)
    T = LWA_CHAIN.fk(q)  # every singular case at once
    for seed in (np.zeros(7), np.full(7, 0.3), np.full(7, math.pi)):
        assert_same_result(LWA_C.solve_within_limits(T, seed), LWA_NP.solve_within_limits(T, seed), "home")
    bad = T.copy()
    bad[0, 3] = np.nan
    assert_same_result(LWA_C.solve_within_limits(bad, q), LWA_NP.solve_within_limits(bad, q), "nan")


# ---------------------------------------------------------------------- 6-DOF modular arm (IIK)
IIK_C = iik6.IIK6Solver(backend="native")
IIK_NP = iik6.IIK6Solver(backend="numpy")
IIK_CHAIN = IIK_NP.chain


def _iik_cases():
    rng = np.random.default_rng(41)
    ch = IIK_CHAIN
    poses, what = list(ch.fk(ch.random_q(rng, 150))), ["random"] * 150
    # the singular families: θ3 = 0 (degenerate eq. 1), θ4 = 0 (tangent root), θ5 = 0 (wrist),
    # exactly on them and just off them
    for joint in (2, 3, 4):
        for value in (0.0, 1e-9, 1e-6):
            for q in ch.random_q(rng, 5):
                q[joint] = value
                poses.append(ch.fk(q))
                what.append(f"q{joint + 1} = {value:g}")
    # more than eight solutions (documented poses), joints outside the limits, out of reach
    for q in (
        [-0.915295, -1.53047773, -0.2773573, 1.23089653, -1.11888092, -2.81473318],
        [-2.5207, 0.3675, 2.6158, -1.8104, 1.0794, -1.7049],
    ):
        poses.append(ch.fk(np.array(q)))
        what.append("many solutions")
    for q in ch.random_q(rng, 15):
        q[rng.integers(0, 5)] = rng.choice((-1.0, 1.0)) * 2.9
        poses.append(ch.fk(q))
        what.append("outside limits")
    for q in ch.random_q(rng, 10):
        T = ch.fk(q)
        T[:3, 3] *= 4.0
        poses.append(T)
        what.append("out of reach")
    return np.array(poses), what


IIK_POSES, IIK_WHAT = _iik_cases()
IIK_REF = IIK_NP.solve_batch(IIK_POSES)


def test_iik_cases_cover_the_paths():
    counts = [len(r.solutions) for r in IIK_REF]
    assert 0 in counts and max(counts) >= 12
    assert any(r.solutions and not r.feasible() for r in IIK_REF)
    assert any(min(s.sigma_min for s in r.solutions) < 1e-6 for r in IIK_REF if r.solutions)


def test_iik_batch_equals_numpy():
    got = IIK_C.solve_batch(IIK_POSES)
    assert len(got) == len(IIK_REF)
    for k, (a, b) in enumerate(zip(got, IIK_REF)):
        assert_same_result(a, b, f"{k}: {IIK_WHAT[k]}")


def test_iik_one_pose_calls_equal_numpy():
    for k in range(0, len(IIK_POSES), 3):
        assert_same_result(IIK_C.solve(IIK_POSES[k]), IIK_REF[k], f"{k}: {IIK_WHAT[k]}")


def test_iik_free_theta3_comes_from_q_prev_in_both():
    # θ1 = θ2 = θ4 = θ5 = 0 puts the wrist point on the joint-3 axis (found exactly, by the
    # degenerate-root branch): θ3 is free and taken from q_prev
    rng = np.random.default_rng(42)
    hits = 0
    for t3, t6 in rng.uniform(-1.5, 1.5, size=(10, 2)):
        T = IIK_CHAIN.fk(np.array([0.0, 0.0, t3, 0.0, 0.0, t6]))
        q_prev = IIK_CHAIN.random_q(rng)
        a, b = IIK_C.solve(T, q_prev), IIK_NP.solve(T, q_prev)
        assert_same_result(a, b, "free theta3")
        hits += any(abs(wrap_angle(s.q[2] - q_prev[2])) < 1e-12 for s in b.solutions)
        qp = np.array([q_prev, -q_prev])
        for x, y in zip(IIK_C.solve_batch(np.array([T, T]), qp), IIK_NP.solve_batch(np.array([T, T]), qp)):
            assert_same_result(x, y, "free theta3, batch")
        assert_same_result(IIK_C.solve(T), IIK_NP.solve(T), "free theta3, no q_prev")
    assert hits == 10, "θ3 was not taken from q_prev"


def test_iik_other_scan_settings_and_non_finite_poses():
    for scan, iters in ((90, 10), (720, 25)):
        a = iik6.IIK6Solver(scan_points=scan, bisect_iters=iters, backend="native").solve_batch(IIK_POSES[:40])
        b = iik6.IIK6Solver(scan_points=scan, bisect_iters=iters, backend="numpy").solve_batch(IIK_POSES[:40])
        for x, y in zip(a, b):
            assert_same_result(x, y, f"scan {scan}")
    bad = IIK_POSES[:2].copy()
    bad[0, 0, 3] = np.nan
    bad[1, 2, 2] = np.inf
    with np.errstate(invalid="ignore"):
        ref = IIK_NP.solve_batch(bad)
    for x, y in zip(IIK_C.solve_batch(bad), ref):
        assert_same_result(x, y, "non-finite")
        assert not x.solutions
    with pytest.raises(ValueError, match="scan_points"):
        iik6.IIK6Solver(scan_points=2)


def test_batches_are_cut_into_bounded_chunks(monkeypatch):
    monkeypatch.setattr(iik6, "_CHUNK", 7)
    monkeypatch.setattr(schunk_lwa, "_CHUNK", 5)
    for a, b in zip(IIK_C.solve_batch(IIK_POSES[:23]), IIK_REF[:23]):
        assert_same_result(a, b, "iik chunked")
    Ts = np.array([c[0] for c in LWA_CASES[:17]])
    seeds = np.array([c[1] for c in LWA_CASES[:17]])
    for got, T, seed in zip(LWA_C.solve_batch(Ts, seeds), Ts, seeds):
        assert_same_result(got, LWA_NP.solve_within_limits(T, seed), "lwa chunked")
    assert len(LWA_C.solve_batch(Ts, seeds[0])) == 17  # one q_current for all


def test_one_solver_shared_by_threads():
    import concurrent.futures

    poses = IIK_POSES[:40]
    with concurrent.futures.ThreadPoolExecutor(4) as pool:
        got = list(pool.map(IIK_C.solve, poses))
        lwa = list(pool.map(lambda c: LWA_C.solve_within_limits(c[0], c[1]), LWA_CASES[:40]))
    for a, b in zip(got, IIK_REF[:40]):
        assert_same_result(a, b, "threads")
    for r, (T, seed, _) in zip(lwa, LWA_CASES[:40]):
        assert_same_result(r, LWA_NP.solve_within_limits(T, seed), "threads lwa")


def test_newton_baseline_compiled_follows_the_numpy_iteration():
    # An iteration from a random seed: rounding (LAPACK's SVD vs the Jacobi one) can send a
    # chaotic start elsewhere, so agreement is counted, and where both converge in the same
    # number of steps the answers are the same solution.
    ch = IIK_CHAIN
    rng = np.random.default_rng(43)
    Q, seeds = ch.random_q(rng, 150), ch.random_q(rng, 150)
    c = iik6.NewtonSolver(ch, tol=1e-5, backend="native")
    p = iik6.NewtonSolver(ch, tol=1e-5, backend="numpy")
    assert c.backend == "native" and p.backend == "numpy"
    agree = converged = 0
    for q, seed in zip(Q, seeds):
        T = ch.fk(q)
        a, b = c.solve(T, seed), p.solve(T, seed)
        if len(a.solutions) == len(b.solutions) and a.iterations == b.iterations:
            agree += 1
            if b.solutions:
                converged += 1
                assert_same_result(a, b, "newton")
    assert agree >= 0.95 * len(Q) and converged >= 0.3 * len(Q), (agree, converged)
