"""`edarm kin bench`: the TRAC-IK benchmark method for every seed robot.

For each robot: random joint samples inside the limits -> FK -> poses; each solver gets the
poses and (where it needs one) an independent random joint sample as seed; a solve succeeds
when it returns a configuration within the joint limits whose pose error is ≤ tol in
position (m) and orientation (rad). Times are wall-clock per pose on this machine; the
batched CLIK reports total time / poses. roboticstoolbox-python, when an interpreter with it
is available (EDARM_RTB_PYTHON, default /tmp/rtb/bin/python), solves the same poses in the
same run in a separate process (it is not a project dependency).
"""

from __future__ import annotations

import json
import os
import pathlib
import subprocess
import sys
import time

import numpy as np

from . import comau_track, ed7220c, iik6, native, ruu4, schunk_lwa
from .chain import pose_error, pose_error_vector, wrap_angle

TOL = 1e-5
RTB_DEFAULT = "/tmp/rtb/bin/python"


def _row(robot, solver, poses, ok, ep, eo, elapsed, **extra):
    ep = [e for e, good in zip(ep, ok) if good]
    eo = [e for e, good in zip(eo, ok) if good]
    row = {
        "robot": robot,
        "solver": solver,
        "poses": int(poses),
        "success_rate": float(np.mean(ok)) if poses else 0.0,
        "max_position_error_m": float(max(ep, default=0.0)),
        "max_orientation_error_rad": float(max(eo, default=0.0)),
        "mean_solve_us": elapsed / max(poses, 1) * 1e6,
    }
    row.update(extra)
    return row


def _serial_rows(robot, chain, solve, Q, seeds, label):
    """Run a per-pose serial solver; solve(T, seed) -> IKResult."""
    poses = chain.fk(Q)
    results = []
    t0 = time.perf_counter()
    for T, seed in zip(poses, seeds):
        results.append(solve(T, seed))
    elapsed = time.perf_counter() - t0
    ok, ep, eo, nsol = [], [], [], []
    for res in results:
        feas = res.feasible()
        nsol.append(len(res.solutions))
        good = bool(feas) and all(s.position_error <= TOL and s.orientation_error <= TOL for s in feas)
        ok.append(good)
        # Report the worst error over every solution returned, not just the best one.
        ep.append(max((s.position_error for s in res.solutions), default=np.inf))
        eo.append(max((s.orientation_error for s in res.solutions), default=np.inf))
    return _row(
        robot, label, len(Q), ok, ep, eo, elapsed, mean_solutions=float(np.mean(nsol)), max_solutions=int(max(nsol))
    )


def bench_lwa(n, rng):
    solver = schunk_lwa.LWASolver()
    ch = solver.chain
    Q, seeds = ch.random_q(rng, n), ch.random_q(rng, n)
    rows = [_serial_rows("schunk_lwa", ch, solver.solve_within_limits, Q, seeds, solver.name)]
    # The same solver on all poses in one call.
    poses = ch.fk(Q)
    t0 = time.perf_counter()
    batch = solver.solve_batch(poses, seeds)
    elapsed = time.perf_counter() - t0
    rows.append(_results_row("schunk_lwa", solver.name + " (batched)", batch, elapsed))
    for r in rows:
        r["backend"] = solver.backend
    return rows, (ch, Q, seeds)


def _results_row(robot, label, results, elapsed):
    """Row for a list of IKResults (as _serial_rows scores them)."""
    ok = [
        bool(r.feasible()) and all(s.position_error <= TOL and s.orientation_error <= TOL for s in r.feasible())
        for r in results
    ]
    ep = [max((s.position_error for s in r.solutions), default=np.inf) for r in results]
    eo = [max((s.orientation_error for s in r.solutions), default=np.inf) for r in results]
    nsol = [len(r.solutions) for r in results]
    return _row(
        robot,
        label,
        len(results),
        ok,
        ep,
        eo,
        elapsed,
        mean_solutions=float(np.mean(nsol)),
        max_solutions=int(max(nsol)),
    )


def bench_iik6(n, rng):
    solver = iik6.IIK6Solver()
    ch = solver.chain
    Q, seeds = ch.random_q(rng, n), ch.random_q(rng, n)
    rows = [_serial_rows("iik6", ch, lambda T, s: solver.solve(T), Q, seeds, solver.name)]
    # The same solver on all poses in one call.
    poses = ch.fk(Q)
    t0 = time.perf_counter()
    batch = solver.solve_batch(poses)
    elapsed = time.perf_counter() - t0
    rows.append(_results_row("iik6", solver.name + " (batched)", batch, elapsed))
    for r in rows:
        r["backend"] = solver.backend
    newton = iik6.NewtonSolver(ch, tol=TOL)
    rows.append(_serial_rows("iik6", ch, newton.solve, Q, seeds, newton.name))
    rows[-1]["backend"] = newton.backend
    return rows, (ch, Q, seeds)


def bench_comau(n, rng):
    clik = comau_track.ComauTrackClik()
    ch = clik.chain
    Q, seeds = ch.random_q(rng, n), ch.random_q(rng, n)
    poses = ch.fk(Q)
    impl = "" if clik.backend == "native" else ", numpy"  # compiled unless no C compiler
    rows = [_serial_rows("comau_track", ch, clik.solve, Q, seeds, clik.name + f" (one pose per call{impl})")]
    for label, centre in ((f" (batched{impl})", False), (f" + track centring (batched{impl})", True)):
        t0 = time.perf_counter()
        q, done, iters = clik.solve_batch(
            poses, seeds, tol=TOL, max_iter=300, restarts=10, rng=np.random.default_rng(7), centre_track=centre
        )
        elapsed = time.perf_counter() - t0
        ep, eo = pose_error(ch.fk(q), poses)
        ok = done & ch.within_limits(q) & (ep <= TOL) & (eo <= TOL)
        rows.append(
            _row("comau_track", clik.name + label, n, ok, ep, eo, elapsed, mean_iterations=float(np.mean(iters)))
        )
    return rows, (ch, Q, seeds)


def bench_ed(n, rng):
    """ED-7220C: closed form, one pose per call (scalar path) and batched."""
    solver = ed7220c.ED7220CSolver()
    ch = solver.chain
    Q, seeds = ch.random_q(rng, n), ch.random_q(rng, n)
    poses = ch.fk(Q)
    as_lists = [T.tolist() for T in poses]
    t0 = time.perf_counter()
    raw = [solver.solve_one(T) for T in as_lists]
    elapsed = time.perf_counter() - t0
    rows = [_solutions_row("ed7220c", ch, solver.name, poses, raw, elapsed)]
    t0 = time.perf_counter()
    qb, reach = solver.solve_batch(poses)
    elapsed = time.perf_counter() - t0
    raw = [list(qb[k][reach[k]]) for k in range(n)]
    rows.append(_solutions_row("ed7220c", ch, solver.name + " (batched)", poses, raw, elapsed))
    return rows, (ch, Q, seeds)


def _solutions_row(robot, ch, label, poses, raw, elapsed):
    """Row for solvers returning every solution (lists of joint vectors per pose)."""
    counts = np.array([len(r) for r in raw])
    flat = np.array([q for r in raw for q in r]) if counts.sum() else np.zeros((0, ch.n))
    owner = np.repeat(np.arange(len(poses)), counts)
    ep, eo = pose_error(ch.fk(flat), poses[owner]) if len(flat) else (np.zeros(0), np.zeros(0))
    inside = ch.within_limits(wrap_into_limits_batch(ch, flat)) if len(flat) else np.zeros(0, bool)
    worst_p = np.where(counts > 0, _group_max(ep, owner, len(poses)), np.inf)
    worst_o = np.where(counts > 0, _group_max(eo, owner, len(poses)), np.inf)
    any_in = np.zeros(len(poses), bool)
    np.logical_or.at(any_in, owner, inside)
    ok = any_in & (worst_p <= TOL) & (worst_o <= TOL)
    return _row(
        robot,
        label,
        len(poses),
        ok,
        worst_p,
        worst_o,
        elapsed,
        mean_solutions=float(counts.mean()),
        max_solutions=int(counts.max()),
    )


def _group_max(v, owner, n):
    out = np.full(n, -np.inf)
    if len(v):
        np.maximum.at(out, owner, v)
    return out


def wrap_into_limits_batch(ch, Q):
    """Revolute joints shifted by ±2π where that brings them inside their limits."""
    Q = np.array(Q, dtype=float)
    lo, hi = ch.qlim[:, 0], ch.qlim[:, 1]
    rev = ~ch._prismatic
    for k in (-1, 1):
        alt = Q + 2 * np.pi * k * rev
        take = ((Q < lo - 1e-9) | (Q > hi + 1e-9)) & (alt >= lo - 1e-9) & (alt <= hi + 1e-9)
        Q = np.where(take, alt, Q)
    return Q


# ---------------------------------------------------------------------- what the bench used to skip


def numeric_search(ch, targets, seeds_per_pose, rng, iters=60, fixed=None):
    """Many-seed Newton (pseudo-inverse, batched over targets × seeds) on the full pose: the
    distinct solutions found per target (wrapped to (−π, π], limits ignored).  `fixed`:
    (joint index, values per target) held fixed (e.g. the LWA's θ2)."""
    n = len(targets)
    S = seeds_per_pose
    q = rng.uniform(-np.pi, np.pi, size=(n * S, ch.n))
    pris = ch._prismatic
    if pris.any():
        q[:, pris] = rng.uniform(ch.qlim[pris, 0], ch.qlim[pris, 1], size=(n * S, int(pris.sum())))
    tgt = np.repeat(targets, S, axis=0)
    mask = np.ones(ch.n)
    if fixed is not None:
        j, vals = fixed
        q[:, j] = np.repeat(vals, S)
        mask[j] = 0.0
    for _ in range(iters):
        T, J = ch.fk_jacobian(q)
        e = pose_error_vector(T, tgt)
        dq = (np.linalg.pinv(J * mask, rcond=1e-10) @ e[..., None])[..., 0]
        step = np.linalg.norm(dq, axis=-1, keepdims=True)
        q = q + dq * np.minimum(1.0, 0.5 / np.maximum(step, 1e-300))  # bounded steps
        q[:, ~pris] = wrap_angle(q[:, ~pris])
        if fixed is not None:
            # pinv leaves ~1e-16 in the masked column, which near a small singular value
            # grows into a real drift: a "solution" for a different θ2 is not one of this
            # problem's, so hold the joint exactly.
            q[:, j] = np.repeat(vals, S)
    ep, eo = pose_error(ch.fk(q), tgt)
    good = (ep < 1e-9) & (eo < 1e-9)
    out = []
    for k in range(n):
        sols = []
        for qq in q[k * S : (k + 1) * S][good[k * S : (k + 1) * S]]:
            if not any(np.max(np.abs(wrap_angle(qq - f))) < 1e-5 for f in sols):
                sols.append(qq)
        out.append(sols)
    return out


def _count_found(found, exist):
    return sum(1 for e in exist if any(np.max(np.abs(wrap_angle(e - f))) < 1e-5 for f in found))


def _completeness_row(robot, solver, mine_per_pose, numeric_per_pose):
    """One completeness row: the solver's solutions against their union with the numerical
    search's (a numerical solution within 1e-5 rad of one of the solver's is the same one)."""
    found = exist = worse = 0
    for mine, numeric in zip(mine_per_pose, numeric_per_pose):
        union = list(mine) + [q for q in numeric if not any(np.max(np.abs(wrap_angle(q - m))) < 1e-5 for m in mine)]
        f = _count_found(mine, union)
        found += f
        exist += len(union)
        worse += f < len(union)
    return {
        "robot": robot,
        "solver": solver,
        "poses": len(mine_per_pose),
        "found": found,
        "exist": exist,
        "poses_missing_some": worse,
        "success_rate": found / max(exist, 1),
    }


def completeness_rows(n, rng):
    """Solutions found / solutions that exist (union with a many-seed numerical search) for
    the solvers that return every solution."""
    rows = []
    iik = iik6.IIK6Solver()
    ch = iik.chain
    poses = ch.fk(ch.random_q(rng, n))
    t0 = time.perf_counter()
    res = iik.solve_batch(poses)
    ref = numeric_search(ch, poses, 64, rng)
    row = _completeness_row("iik6", "iik-bisection: completeness", [[s.q for s in r.solutions] for r in res], ref)
    rows.append({**row, "seconds": time.perf_counter() - t0})
    ed = ed7220c.ED7220CSolver()
    ch = ed.chain
    poses = ch.fk(ch.random_q(rng, n))
    qb, reach = ed.solve_batch(poses)
    ref = numeric_search(ch, poses, 32, rng)
    exact = []
    for k in range(n):
        mine = [wrap_angle(q) for q in qb[k][reach[k]]]
        ep, eo = pose_error(ch.fk(np.array(mine)), poses[k])
        exact.append([m for m, a, b in zip(mine, ep, eo) if a < 1e-9 and b < 1e-9])
    rows.append(_completeness_row("ed7220c", "closed-form: completeness", exact, ref))
    lwa = schunk_lwa.LWASolver()
    ch = lwa.chain
    Q = ch.random_q(rng, n)
    poses = ch.fk(Q)
    # θ2 = the sampled one (generic; the solver keeps the current θ2 when it can)
    res = [lwa.solve(T, q) for T, q in zip(poses, Q)]
    t2 = np.array([r.info.get("theta2", 0.0) if r.info.get("theta2") is not None else 0.0 for r in res])
    ref = numeric_search(ch, poses, 48, rng, fixed=(1, t2))
    mine = [[s.q for s in r.solutions] for r in res]
    rows.append(_completeness_row("schunk_lwa", "algebraic-theta2: completeness (theta2 fixed)", mine, ref))
    return rows


def refusal_rows(n, rng):
    """Targets with no answer: out of reach (position pushed 1 m beyond the longest reach),
    and reachable only outside the joint limits (FK of joints with one outside its limits,
    kept when two many-seed searches, 32 then 128 seeds, find no in-limit solution).  Success = the solver
    returns no in-limit solution."""
    rows = []
    setups = [("ed7220c", ed7220c.ED7220CSolver()), ("schunk_lwa", schunk_lwa.LWASolver()), ("iik6", iik6.IIK6Solver())]
    clik = comau_track.ComauTrackClik()
    for name, solver in setups + [("comau_track", clik)]:
        ch = solver.chain
        reach = float(np.sum(np.abs([l.a for l in ch.links])) + np.sum(np.abs([l.d for l in ch.links])))
        reach += float(ch.qlim[:, 1].max()) if ch._prismatic.any() else 0.0
        poses = ch.fk(ch.random_q(rng, n))
        d = poses[:, :3, 3]
        poses[:, :3, 3] = d / np.linalg.norm(d, axis=1, keepdims=True) * (reach + 1.0)
        t0 = time.perf_counter()
        got = _any_in_limit(name, solver, ch, poses, rng)
        rows.append(
            {
                "robot": name,
                "solver": f"{getattr(solver, 'name', name)}: out of reach refused",
                "poses": n,
                "success_rate": float(np.mean(~got)),
                "mean_solve_us": (time.perf_counter() - t0) / n * 1e6,
            }
        )
        if name == "comau_track":
            continue  # ±π revolute ranges: nothing is reachable only outside them
        # reachable only outside the limits
        Q = ch.random_q(rng, 4 * n)
        j = rng.integers(0, ch.n, 4 * n)
        lo, hi = ch.qlim[j, 0], ch.qlim[j, 1]
        span = 2 * np.pi - (hi - lo)
        ok_span = span > 0.2
        Q, j, lo, hi, span = Q[ok_span], j[ok_span], lo[ok_span], hi[ok_span], span[ok_span]
        Q[np.arange(len(Q)), j] = hi + rng.uniform(0.05, 0.95, len(Q)) * span
        poses = ch.fk(Q)
        poses = poses[~_in_limit_solution_found(ch, poses, 32, rng)]
        # 32 seeds can miss the basin of the one in-limit solution; a pose is labelled
        # "outside limits only" after a second, 128-seed search also finds none.
        poses = poses[: 2 * n]
        poses = poses[~_in_limit_solution_found(ch, poses, 128, rng)][:n]
        if not len(poses):
            continue
        got = _any_in_limit(name, solver, ch, poses, rng)
        rows.append(
            {
                "robot": name,
                "solver": f"{solver.name}: reachable only outside limits refused",
                "poses": int(len(poses)),
                "success_rate": float(np.mean(~got)),
            }
        )
    return rows


def _in_limit_solution_found(ch, poses, seeds, rng):
    """Per pose: does a many-seed numerical search find a solution inside the limits?"""
    ref = numeric_search(ch, poses, seeds, rng) if len(poses) else []
    return np.array(
        [any(ch.within_limits(wrap_into_limits_batch(ch, np.array([q])))[0] for q in r) for r in ref], dtype=bool
    )


def _any_in_limit(name, solver, ch, poses, rng):
    if name == "comau_track":
        q, done, _ = solver.solve_batch(
            poses, ch.random_q(rng, len(poses)), tol=TOL, restarts=10, rng=np.random.default_rng(3)
        )
        return done & ch.within_limits(q)
    if name == "ed7220c":
        qb, reach = solver.solve_batch(poses)
        out = []
        for k in range(len(poses)):
            sols = [q for q in qb[k][reach[k]]]
            if not sols:
                out.append(False)
                continue
            Q = wrap_into_limits_batch(ch, np.array(sols))
            ep, eo = pose_error(ch.fk(Q), poses[k])
            out.append(bool(np.any(ch.within_limits(Q) & (ep <= TOL) & (eo <= TOL))))
        return np.array(out)
    if name == "iik6":
        return np.array([bool(r.feasible()) for r in solver.solve_batch(poses)])
    return np.array([bool(solver.solve_within_limits(T, np.zeros(ch.n)).feasible()) for T in poses])


def bench_ruu4(n, rng):
    robot = ruu4.RUU4()
    rows = []
    # IK: poses from random joint samples (θ uniform; keep samples that assemble).
    thetas, poses = [], []
    while len(poses) < n:
        th = rng.uniform(-np.pi, np.pi, 4)
        modes = robot.forward(th)
        if len(modes):
            thetas.append(th)
            poses.append(modes[rng.integers(len(modes))])
    thetas, poses = np.array(thetas), np.array(poses)
    t0 = time.perf_counter()
    both, reach = robot.inverse(poses)  # vectorised over all poses
    elapsed = time.perf_counter() - t0
    diff = np.abs(np.angle(np.exp(1j * (both - thetas[..., None]))))
    recovered = np.all(reach, axis=-1) & np.all(np.min(diff, axis=-1) < 1e-8, axis=-1)
    best = np.where(diff[..., 0] <= diff[..., 1], both[..., 0], both[..., 1])
    closure = np.max(np.abs(robot.closure_error(poses, np.nan_to_num(best))), axis=-1)
    ok = recovered & (closure <= 1e-9)
    rows.append(_row("ruu4", "ik-closed-form (vectorised)", n, ok, closure, np.zeros(n), elapsed))
    # FK: random reachable platform poses -> IK (random working mode) -> FK must contain them.
    Xs, ths = [], []
    while len(Xs) < n:
        X = np.array(
            [rng.uniform(-0.1, 0.1), rng.uniform(-0.1, 0.1), rng.uniform(0.0, 0.18), rng.uniform(-np.pi, np.pi)]
        )
        th, okk = robot.inverse(X)
        if okk.all():
            Xs.append(X)
            ths.append(th[np.arange(4), rng.integers(0, 2, 4)])
    ok, ep, eo, nm = [], [], [], []
    t0 = time.perf_counter()
    fks = [robot.forward(th) for th in ths]
    elapsed = time.perf_counter() - t0
    for X, modes in zip(Xs, fks):
        nm.append(len(modes))
        if not len(modes):
            ok.append(False)
            ep.append(np.inf)
            eo.append(np.inf)
            continue
        k = np.argmin(np.linalg.norm(modes[:, :3] - X[:3], axis=1))
        e_p = float(np.linalg.norm(modes[k, :3] - X[:3]))
        e_o = float(abs(np.angle(np.exp(1j * (modes[k, 3] - X[3])))))
        ok.append(e_p <= 1e-9 and e_o <= 1e-9)
        ep.append(e_p)
        eo.append(e_o)
    rows.append(
        _row(
            "ruu4",
            "fk-sextic (all assembly modes)",
            n,
            ok,
            ep,
            eo,
            elapsed,
            mean_solutions=float(np.mean(nm)),
            max_solutions=int(max(nm)),
        )
    )
    return rows


def _chain_json(name, ch, Q, seeds):
    links = [
        {"a": l.a, "alpha": l.alpha, "d": l.d, "offset": l.theta_offset, "kind": l.kind, "qlim": list(l.qlim)}
        for l in ch.links
    ]
    return {
        "robot": name,
        "convention": ch.convention,
        "links": links,
        "poses": ch.fk(Q).reshape(len(Q), 16).tolist(),
        "seeds": seeds.tolist(),
        "check_q": Q[0].tolist(),
        "check_T": ch.fk(Q[0]).reshape(16).tolist(),
    }


def rtb_interpreter():
    """Path of a Python that can import roboticstoolbox, or None: EDARM_RTB_PYTHON when set,
    else this interpreter when it has the package, else /tmp/rtb/bin/python when that has it."""
    import importlib.util

    override = os.environ.get("EDARM_RTB_PYTHON")
    if override is None and importlib.util.find_spec("roboticstoolbox") is not None:
        return sys.executable
    exe = override or RTB_DEFAULT
    if not pathlib.Path(exe).exists():
        return None
    probe = subprocess.run([exe, "-c", "import roboticstoolbox"], capture_output=True)
    return exe if probe.returncode == 0 else None


RTB_MISSING = (
    "RTB not installed: roboticstoolbox-python is not importable here (pip install "
    "roboticstoolbox-python, or set EDARM_RTB_PYTHON to a Python that has it)"
)


def bench_rtb(serial_sets):
    exe = rtb_interpreter()
    if exe is None:
        return [], RTB_MISSING
    req = {"tol": TOL, "robots": [_chain_json(*s) for s in serial_sets]}
    script = pathlib.Path(__file__).with_name("rtb_compare.py")
    proc = subprocess.run([exe, str(script)], input=json.dumps(req), capture_output=True, text=True)
    if proc.returncode != 0:
        msg = (proc.stderr.strip().splitlines() or ["no output"])[-1]
        return [], f"roboticstoolbox-python comparison failed: {msg}"
    out = json.loads(proc.stdout)
    return out["robots"], f"roboticstoolbox-python {out['rtb_version']} ({exe})"


ROBOTS = ("ed7220c", "schunk_lwa", "iik6", "comau_track", "ruu4")


def run(
    poses: int = 10000,
    seed: int = 1,
    robots=ROBOTS,
    compare_rtb: bool = True,
    progress=None,
    extra_poses: int | None = None,
):
    """All benchmark rows; progress(str) is called before each robot."""
    rng = np.random.default_rng(seed)
    rows, serial_sets = [], []
    say = progress or (lambda msg: None)
    for name, fn in (
        ("ed7220c", bench_ed),
        ("schunk_lwa", bench_lwa),
        ("iik6", bench_iik6),
        ("comau_track", bench_comau),
    ):
        if name in robots:
            say(f"{name}: {poses} poses")
            r, (ch, Q, seeds) = fn(poses, rng)
            rows += r
            serial_sets.append((name, ch, Q, seeds))
    if "ruu4" in robots:
        say(f"ruu4: {poses} poses")
        rows += bench_ruu4(poses, rng)
    extra = min(poses, 500) if extra_poses is None else extra_poses
    if extra > 0:
        say(f"refusals and completeness: {extra} poses each")
        rows += [r for r in refusal_rows(extra, rng) if r["robot"] in robots]
        rows += [r for r in completeness_rows(extra, rng) if r["robot"] in robots]
    rtb_note = "not requested"
    if compare_rtb and serial_sets:
        say("roboticstoolbox-python on the same poses")
        rtb_rows, rtb_note = bench_rtb(serial_sets)
        rows += rtb_rows
    return add_ratios(
        {"robots": rows, "tolerance": TOL, "seed": seed, "rtb": rtb_note, "backend": native.backend_note("lwa")}
    )


def add_ratios(result):
    """Per row: mean time over roboticstoolbox ik_LM's for the same robot in the same run."""
    lm = {r["robot"]: r["mean_solve_us"] for r in result["robots"] if r["solver"] == "rtb-ik_LM"}
    for r in result["robots"]:
        if r["robot"] in lm and "mean_solve_us" in r and r["solver"] != "rtb-ik_LM" and "max_position_error_m" in r:
            r["vs_rtb_ik_LM"] = r["mean_solve_us"] / lm[r["robot"]]
    return result


def format_table(result) -> str:
    head = (
        f"{'robot':<12} {'solver':<46} {'poses':>6} {'success':>8} {'max pos err':>12} "
        f"{'max ori err':>12} {'mean us':>10} {'/ik_LM':>7}"
    )
    lines = [head, "-" * len(head)]
    for r in result["robots"]:
        if "found" in r:
            lines.append(
                f"{r['robot']:<12} {r['solver']:<46} {r['poses']:>6} "
                f"{100 * r['success_rate']:>7.2f}%  found {r['found']} / exist {r['exist']} "
                f"({r['poses_missing_some']} poses missing some)"
            )
            continue
        ep = f"{r['max_position_error_m']:>12.2e}" if "max_position_error_m" in r else f"{'-':>12}"
        eo = f"{r['max_orientation_error_rad']:>12.2e}" if "max_orientation_error_rad" in r else f"{'-':>12}"
        us = f"{r['mean_solve_us']:>10.1f}" if "mean_solve_us" in r else f"{'-':>10}"
        ratio = f"{r['vs_rtb_ik_LM']:>7.2f}" if "vs_rtb_ik_LM" in r else f"{'':>7}"
        lines.append(
            f"{r['robot']:<12} {r['solver']:<46} {r['poses']:>6} "
            f"{100 * r['success_rate']:>7.2f}% {ep} {eo} {us} {ratio}"
        )
    lines.append(f"tolerance {result['tolerance']:g}; seed {result['seed']}; rtb: {result['rtb']}")
    if "backend" in result:
        lines.append(
            f"LWA, IIK and Newton solvers: {result['backend']}; /ik_LM = mean us over roboticstoolbox "
            "ik_LM's on the same poses in this run"
        )
    return "\n".join(lines)


if __name__ == "__main__":
    print(json.dumps(run(int(sys.argv[1]) if len(sys.argv) > 1 else 200), indent=1))
