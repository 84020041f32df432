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

from edarm.robots import schunk_lwa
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
    assert len(got.solutions) == len(ref.solutions), (context, [s.q for s in got.solutions],
                                                      [s.q for s in ref.solutions])
    for a, b in zip(got.solutions, ref.solutions):
        assert np.abs(wrap_angle(a.q - b.q)).max() < 1e-9, (context, a.q, b.q)
        assert a.within_limits == b.within_limits, (context, a.q, b.q)
        assert a.sigma_min == pytest.approx(b.sigma_min, rel=1e-7, abs=1e-10), context
        assert a.manipulability == pytest.approx(b.manipulability, rel=1e-7, abs=1e-10), context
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
        t2 = rng.uniform(-2.0, 2.0)                 # often outside the solvable interval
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
    assert schunk_lwa.LWASolver().backend == "native"     # auto, with a compiler here
    with pytest.raises(ValueError, match="backend must be one of"):
        schunk_lwa.LWASolver(backend="C")


def test_lwa_edge_values():
    q = np.zeros(7)
    T = LWA_CHAIN.fk(q)                                  # every singular case at once
    for seed in (np.zeros(7), np.full(7, 0.3), np.full(7, math.pi)):
        assert_same_result(LWA_C.solve_within_limits(T, seed), LWA_NP.solve_within_limits(T, seed), "home")
    bad = T.copy()
    bad[0, 3] = np.nan
    assert_same_result(LWA_C.solve_within_limits(bad, q), LWA_NP.solve_within_limits(bad, q), "nan")
