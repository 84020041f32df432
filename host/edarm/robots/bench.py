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

from . import comau_track, iik6, ruu4, schunk_lwa
from .chain import pose_error

TOL = 1e-5
RTB_DEFAULT = "/tmp/rtb/bin/python"


def _row(robot, solver, poses, ok, ep, eo, elapsed, **extra):
    ep = [e for e, good in zip(ep, ok) if good]
    eo = [e for e, good in zip(eo, ok) if good]
    row = {"robot": robot, "solver": solver, "poses": int(poses),
           "success_rate": float(np.mean(ok)) if poses else 0.0,
           "max_position_error_m": float(max(ep, default=0.0)),
           "max_orientation_error_rad": float(max(eo, default=0.0)),
           "mean_solve_us": elapsed / max(poses, 1) * 1e6}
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
    for T, res in zip(poses, results):
        feas = res.feasible()
        nsol.append(len(res.solutions))
        good = bool(feas) and all(s.position_error <= TOL and s.orientation_error <= TOL for s in feas)
        ok.append(good)
        # Report the worst error over every solution returned, not just the best one.
        ep.append(max((s.position_error for s in res.solutions), default=np.inf))
        eo.append(max((s.orientation_error for s in res.solutions), default=np.inf))
    return _row(robot, label, len(Q), ok, ep, eo, elapsed, mean_solutions=float(np.mean(nsol)),
                max_solutions=int(max(nsol)))


def bench_lwa(n, rng):
    solver = schunk_lwa.LWASolver()
    ch = solver.chain
    Q, seeds = ch.random_q(rng, n), ch.random_q(rng, n)
    return [_serial_rows("schunk_lwa", ch, solver.solve_within_limits, Q, seeds, solver.name)], \
        (ch, Q, seeds)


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
    ok = [bool(r.feasible()) and all(s.position_error <= TOL and s.orientation_error <= TOL
                                     for s in r.solutions) for r in batch]
    ep = [max((s.position_error for s in r.solutions), default=np.inf) for r in batch]
    eo = [max((s.orientation_error for s in r.solutions), default=np.inf) for r in batch]
    nsol = [len(r.solutions) for r in batch]
    rows.append(_row("iik6", solver.name + " (batched)", n, ok, ep, eo, elapsed,
                     mean_solutions=float(np.mean(nsol)), max_solutions=int(max(nsol))))
    newton = iik6.NewtonSolver(ch, tol=TOL)
    rows.append(_serial_rows("iik6", ch, newton.solve, Q, seeds, newton.name))
    return rows, (ch, Q, seeds)


def bench_comau(n, rng):
    clik = comau_track.ComauTrackClik()
    ch = clik.chain
    Q, seeds = ch.random_q(rng, n), ch.random_q(rng, n)
    poses = ch.fk(Q)
    t0 = time.perf_counter()
    q, done, iters = clik.solve_batch(poses, seeds, tol=TOL, max_iter=300, restarts=3, rng=rng)
    elapsed = time.perf_counter() - t0
    ep, eo = pose_error(ch.fk(q), poses)
    ok = done & ch.within_limits(q) & (ep <= TOL) & (eo <= TOL)
    return [_row("comau_track", clik.name + " (batched)", n, ok, ep, eo, elapsed,
                 mean_iterations=float(np.mean(iters)))], (ch, Q, seeds)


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
    both, reach = robot.inverse(poses)                       # vectorised over all poses
    elapsed = time.perf_counter() - t0
    diff = np.abs(np.angle(np.exp(1j * (both - thetas[..., None]))))
    recovered = np.all(reach, axis=-1) & np.all(np.min(diff, axis=-1) < 1e-8, axis=-1)
    best = np.where(diff[..., 0] <= diff[..., 1], both[..., 0], both[..., 1])
    closure = np.max(np.abs(robot.closure_error(poses, np.nan_to_num(best))), axis=-1)
    ok = recovered & (closure <= 1e-9)
    rows.append(_row("ruu4", "ik-closed-form (vectorised)", n, ok, closure,
                     np.zeros(n), elapsed))
    # FK: random reachable platform poses -> IK (random working mode) -> FK must contain them.
    Xs, ths = [], []
    while len(Xs) < n:
        X = np.array([rng.uniform(-0.1, 0.1), rng.uniform(-0.1, 0.1), rng.uniform(0.0, 0.18),
                      rng.uniform(-np.pi, np.pi)])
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
    rows.append(_row("ruu4", "fk-sextic (all assembly modes)", n, ok, ep, eo, elapsed,
                     mean_solutions=float(np.mean(nm)), max_solutions=int(max(nm))))
    return rows


def _chain_json(name, ch, Q, seeds):
    links = [{"a": l.a, "alpha": l.alpha, "d": l.d, "offset": l.theta_offset, "kind": l.kind,
              "qlim": list(l.qlim)} for l in ch.links]
    return {"robot": name, "convention": ch.convention, "links": links,
            "poses": ch.fk(Q).reshape(len(Q), 16).tolist(), "seeds": seeds.tolist(),
            "check_q": Q[0].tolist(), "check_T": ch.fk(Q[0]).reshape(16).tolist()}


def rtb_interpreter():
    """Path of a Python that can import roboticstoolbox, or None."""
    exe = os.environ.get("EDARM_RTB_PYTHON", RTB_DEFAULT)
    if not pathlib.Path(exe).exists():
        return None
    probe = subprocess.run([exe, "-c", "import roboticstoolbox"], capture_output=True)
    return exe if probe.returncode == 0 else None


def bench_rtb(serial_sets):
    exe = rtb_interpreter()
    if exe is None:
        return [], "roboticstoolbox-python not available (set EDARM_RTB_PYTHON to a Python that has it)"
    req = {"tol": TOL, "robots": [_chain_json(*s) for s in serial_sets]}
    script = pathlib.Path(__file__).with_name("rtb_compare.py")
    proc = subprocess.run([exe, str(script)], input=json.dumps(req), capture_output=True,
                          text=True)
    if proc.returncode != 0:
        msg = (proc.stderr.strip().splitlines() or ["no output"])[-1]
        return [], f"roboticstoolbox-python comparison failed: {msg}"
    out = json.loads(proc.stdout)
    return out["robots"], f"roboticstoolbox-python {out['rtb_version']} ({exe})"


def run(poses: int = 10000, seed: int = 1, robots=("schunk_lwa", "iik6", "comau_track", "ruu4"),
        compare_rtb: bool = True, progress=None):
    """All benchmark rows; progress(str) is called before each robot."""
    rng = np.random.default_rng(seed)
    rows, serial_sets = [], []
    say = progress or (lambda msg: None)
    for name, fn in (("schunk_lwa", bench_lwa), ("iik6", bench_iik6),
                     ("comau_track", bench_comau)):
        if name in robots:
            say(f"{name}: {poses} poses")
            r, (ch, Q, seeds) = fn(poses, rng)
            rows += r
            serial_sets.append((name, ch, Q, seeds))
    if "ruu4" in robots:
        say(f"ruu4: {poses} poses")
        rows += bench_ruu4(poses, rng)
    rtb_note = "not requested"
    if compare_rtb and serial_sets:
        say("roboticstoolbox-python on the same poses")
        rtb_rows, rtb_note = bench_rtb(serial_sets)
        rows += rtb_rows
    return {"robots": rows, "tolerance": TOL, "seed": seed, "rtb": rtb_note}


def format_table(result) -> str:
    head = f"{'robot':<12} {'solver':<34} {'poses':>6} {'success':>8} {'max pos err':>12} " \
           f"{'max ori err':>12} {'mean us':>10}"
    lines = [head, "-" * len(head)]
    for r in result["robots"]:
        lines.append(f"{r['robot']:<12} {r['solver']:<34} {r['poses']:>6} "
                     f"{100 * r['success_rate']:>7.2f}% {r['max_position_error_m']:>12.2e} "
                     f"{r['max_orientation_error_rad']:>12.2e} {r['mean_solve_us']:>10.1f}")
    lines.append(f"tolerance {result['tolerance']:g}; seed {result['seed']}; rtb: {result['rtb']}")
    return "\n".join(lines)


if __name__ == "__main__":
    print(json.dumps(run(int(sys.argv[1]) if len(sys.argv) > 1 else 200), indent=1))
