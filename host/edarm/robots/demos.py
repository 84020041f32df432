"""`edarm kin demo ROBOT --out DIR`: each cited paper's experiment (docs/references.md), reproduced in simulation,
with PNG plots and a JSON summary. Every file is written to a temporary name and renamed."""

from __future__ import annotations

import json
import math
import os
import pathlib
import time

import numpy as np

from . import comau_track, iik6, ruu4, schunk_lwa
from .chain import wrap_angle

ROBOTS = ("schunk_lwa", "iik6", "comau_track", "ruu4")


def _pyplot():
    from ..plotting import pyplot_free  # Figures without pyplot: no global backend switch

    return pyplot_free


def _save_fig(fig, path: pathlib.Path):
    tmp = path.with_name(f".{path.stem}.tmp{os.getpid()}.png")
    fig.savefig(tmp, dpi=110)
    os.replace(tmp, path)


def _save_json(obj, path: pathlib.Path):
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    tmp.write_text(json.dumps(obj, indent=2) + "\n")
    os.replace(tmp, path)


# ---------------------------------------------------------------------- 002 COMAU on a track
def demo_comau_track(out: pathlib.Path):
    """Experiment 1: 6 s quintic straight line, algorithm (17,18) and (21,18) with q1 → 1.05 m;
    experiment 2: reconfiguration out of the singular start with q3 → −π/2 (paper §5)."""
    plt = _pyplot()
    clik = comau_track.ComauTrackClik()
    ch = clik.chain
    Ti, Tf = comau_track.experiment1_poses()
    # The paper does not give the start joints: solve Ti from a fixed elbow-up seed.
    from .chain import newton_ik

    q0, ok, _ = newton_ik(ch, Ti, np.array([1.5, -0.5, -0.5, -1.0, 0.0, 1.5, 0.5]), tol=1e-12)
    if not ok:
        raise RuntimeError("comau demo: no start configuration for the paper's T_i")
    line = comau_track.straight_line(Ti, Tf, 6.0)
    # 6 s of motion as in the paper, then 2 s at rest to show how the errors settle.
    horizon = 8.0
    plain = clik.track(q0, line, horizon)
    redundant = clik.track(q0, line, horizon, constraint_fn=comau_track.joint_constraint(0, q0[0], 1.05, 6.0))
    q_s = np.array([1.05, -math.pi / 2, -2.5, 0, 0, 0, 0])
    T_s = ch.fk(q_s)
    reconf = clik.track(
        q_s,
        lambda t: (T_s, np.zeros((4, 4))),
        horizon,
        constraint_fn=comau_track.joint_constraint(2, -2.5, -math.pi / 2, 6.0),
    )
    files = []
    for log, name, title in (
        (plain, "comau_exp1_algorithm_17_18.png", "Exp. 1, algorithm (17,18)"),
        (redundant, "comau_exp1_algorithm_21_18.png", "Exp. 1, algorithm (21,18): q1 → 1.05 m"),
        (reconf, "comau_exp2_reconfiguration.png", "Exp. 2: reconfiguration, q3 → −π/2"),
    ):
        with_c = log is not plain
        fig, ax = plt.subplots(3 if with_c else 2, 1, figsize=(7, 7 if with_c else 5), sharex=True)
        ax[0].semilogy(log["t"], np.maximum(log["ea_p"], 1e-16))
        ax[0].set_ylabel("‖e_a,p‖ [m]")
        ax[0].set_title(title)
        ax[1].semilogy(log["t"], np.maximum(log["ea_o"], 1e-16))
        ax[1].set_ylabel("‖e_a,o‖")
        if with_c:
            ax[2].plot(log["t"], np.abs(log["e_c"]))
            ax[2].set_ylabel("|e_c| (constraint)")
        ax[-1].set_xlabel("t [s]  (task ends at 6 s)")
        for a in ax:
            a.grid(True, which="both", alpha=0.3)
            a.axvline(6.0, color="grey", ls=":", lw=1)
        fig.tight_layout()
        _save_fig(fig, out / name)
        plt.close(fig)
        files.append(name)
    fig, ax = plt.subplots(figsize=(7, 3))
    ax.plot(reconf["t"], reconf["sigma_min"], label="σmin(J_p)")
    ax.plot(reconf["t"], reconf["lambda"], label="λ (damping)")
    ax.set_xlabel("t [s]")
    ax.legend()
    ax.grid(alpha=0.3)
    fig.tight_layout()
    _save_fig(fig, out / "comau_exp2_damping.png")
    plt.close(fig)
    files.append("comau_exp2_damping.png")

    def summary(log):
        return {
            "max_algorithm_position_error_m": float(log["ea_p"].max()),
            "max_algorithm_orientation_error": float(log["ea_o"].max()),
            "constraint_error_at_6s": float(log["e_c"][int(round(6.0 / clik.gains.dt))]),
            "final_constraint_error": float(log["e_c"][-1]),
            "max_abs_constraint_error": float(np.abs(log["e_c"]).max()),
            "max_joint_rate": float(np.abs(log["qdot"]).max()),
            "final_q": log["q"][-1].tolist(),
        }

    return {
        "files": files,
        "start_q_exp1": q0.tolist(),
        "gains": vars(clik.gains),
        "exp1_17_18": summary(plain),
        "exp1_21_18": summary(redundant),
        "exp2_reconfiguration": summary(reconf),
    }


# ---------------------------------------------------------------------- 003 4-RUU
def demo_ruu4(out: pathlib.Path, params: ruu4.RUUParams | None = None):
    """Workspace cross-sections at z = 70, 100, 140, 170 mm (paper Figs. 9 and 12) with
    singular and near-singular points marked, plus an x-z section."""
    plt = _pyplot()
    from matplotlib.colors import ListedColormap

    robot = ruu4.RUU4(params or ruu4.RUUParams())
    p = robot.params
    span = p.a + p.l + p.r
    xs = np.linspace(-span, span, 161)
    cmap = ListedColormap(["white", "tab:blue", "orange", "red"])
    fig, axes = plt.subplots(2, 2, figsize=(9, 8.5))
    stats = {}
    for ax, z in zip(axes.ravel(), (0.07, 0.10, 0.14, 0.17)):
        code, _, _ = robot.workspace_map(xs, xs, z)
        ax.imshow(
            code,
            origin="lower",
            extent=(xs[0], xs[-1], xs[0], xs[-1]),
            cmap=cmap,
            vmin=0,
            vmax=3,
            interpolation="nearest",
        )
        ax.set_title(f"z = {1000 * z:.0f} mm")
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        stats[f"z={z}"] = {
            k: int(np.count_nonzero(code == i))
            for i, k in enumerate(("unreachable", "regular", "near_singular", "singular"))
        }
    fig.suptitle(
        f"4-RUU workspace, φ = 0, working mode (+,−,+,−); a={p.a} b={p.b} l={p.l} r={p.r} c={p.c}\n"
        "blue regular · orange near-singular (measure < 0.1) · red singular (< 1e-3)"
    )
    fig.tight_layout()
    _save_fig(fig, out / "ruu4_workspace_sections.png")
    plt.close(fig)
    # x-z section through y = 0: rows are z.
    zs = np.linspace(0.0, p.r, 121)
    code = np.stack([robot.workspace_map(xs, np.array([0.0]), z)[0][0] for z in zs])
    fig, ax = plt.subplots(figsize=(8, 4))
    ax.imshow(
        code,
        origin="lower",
        extent=(xs[0], xs[-1], zs[0], zs[-1]),
        cmap=cmap,
        vmin=0,
        vmax=3,
        aspect="auto",
        interpolation="nearest",
    )
    ax.set_xlabel("x [m]")
    ax.set_ylabel("z [m]")
    ax.set_title("4-RUU x-z section (y = 0): z → 0 is a direct singularity")
    fig.tight_layout()
    _save_fig(fig, out / "ruu4_workspace_xz.png")
    plt.close(fig)
    # FK assembly modes for one joint vector.
    X = np.array([0.01, -0.02, 0.11, 0.3])
    theta = robot.inverse_mode(X, (1, -1, 1, -1))[0]
    modes = robot.forward(theta)
    return {
        "files": ["ruu4_workspace_sections.png", "ruu4_workspace_xz.png"],
        "params": vars(p),
        "cell_counts": stats,
        "example": {"theta": theta.tolist(), "assembly_modes": modes.tolist()},
    }


# ---------------------------------------------------------------------- 001 six-DOF IIK
def demo_iik6(out: pathlib.Path, n_compare: int = 200, seed: int = 3):
    """Path following with all solutions and the nearest-to-previous rule, and the paper's
    comparison with the pseudo-inverse Newton method on the same poses."""
    plt = _pyplot()
    solver = iik6.IIK6Solver()
    ch = solver.chain
    from .comau_track import straight_line

    qa = np.array([0.3, -0.6, 0.4, 1.0, 0.5, 0.2])
    # Path A stays on one branch. Path B passes close to a singularity (σmin ≈ 0.003): the
    # joints race, the followed branch merges with another and ends, and later the nearest
    # one leaves the limits. Steps over 10° are marked.
    ends = {"A": np.array([1.0, -0.2, 0.2, 0.5, 0.9, 1.0]), "B": np.array([1.2, 0.1, -0.3, 0.6, -0.4, 1.0])}
    s = np.linspace(0, 1, 60)
    fig, ax = plt.subplots(2, 2, figsize=(12, 6), sharex=True)
    path_info = {}
    for col, (label, qb) in enumerate(ends.items()):
        line = straight_line(ch.fk(qa), ch.fk(qb), 1.0)
        poses = [line(t)[0] for t in s]
        counts = [len(solver.solve(T).solutions) for T in poses]
        path = iik6.path_solutions(solver, poses, qa)
        steps = np.degrees(np.abs(wrap_angle(np.diff(path, axis=0))).max(axis=1))
        jumps = np.nonzero(steps > 10.0)[0]
        for j in range(6):
            ax[0, col].plot(s, np.degrees(path[:, j]), label=f"θ{j + 1}")
        for k in jumps:
            for a in ax[:, col]:
                a.axvline(0.5 * (s[k] + s[k + 1]), color="grey", ls=":", lw=1)
        ax[0, col].set_title(
            f"path {label}: nearest in-limit solution to the previous one"
            + (" (dotted: step > 10°)" if len(jumps) else ""),
            fontsize=10,
        )
        ax[1, col].step(s, counts, where="mid")
        ax[1, col].set_xlabel("path parameter")
        path_info[label] = {
            "end_q": qb.tolist(),
            "solution_counts": counts,
            "max_step_deg": float(steps.max()),
            "jumps_deg": steps[jumps].tolist(),
        }
    ax[0, 0].set_ylabel("joint [deg]")
    ax[1, 0].set_ylabel("solutions found")
    ax[0, 0].legend(ncol=6, fontsize=8)
    for a in ax.ravel():
        a.grid(alpha=0.3)
    fig.tight_layout()
    _save_fig(fig, out / "iik6_path.png")
    plt.close(fig)
    # IIK vs Newton on the same poses.
    rng = np.random.default_rng(seed)
    Q, seeds = ch.random_q(rng, n_compare), ch.random_q(rng, n_compare)
    newton = iik6.NewtonSolver(ch)
    t_iik, t_newton, n_iik, n_newton = [], [], [], []
    for q, sd in zip(Q, seeds):
        T = ch.fk(q)
        t0 = time.perf_counter()
        r = solver.solve(T)
        t_iik.append(time.perf_counter() - t0)
        n_iik.append(len(r.solutions))
        t0 = time.perf_counter()
        r = newton.solve(T, sd)
        t_newton.append(time.perf_counter() - t0)
        n_newton.append(len(r.solutions))
    fig, ax = plt.subplots(1, 2, figsize=(9, 3.5))
    ax[0].bar(["IIK (all)", "Newton (one seed)"], [1e3 * np.mean(t_iik), 1e3 * np.mean(t_newton)])
    ax[0].set_ylabel("mean time per pose [ms]")
    ax[1].bar(["IIK", "Newton"], [np.mean(n_iik), np.mean(n_newton)])
    ax[1].set_ylabel("mean solutions per pose")
    fig.suptitle(f"{n_compare} random reachable poses")
    fig.tight_layout()
    _save_fig(fig, out / "iik6_vs_newton.png")
    plt.close(fig)
    return {
        "files": ["iik6_path.png", "iik6_vs_newton.png"],
        "params": vars(solver.params),
        "paths": path_info,
        "compare": {
            "poses": n_compare,
            "iik_mean_ms": 1e3 * float(np.mean(t_iik)),
            "newton_mean_ms": 1e3 * float(np.mean(t_newton)),
            "iik_mean_solutions": float(np.mean(n_iik)),
            "newton_success_rate": float(np.mean(n_newton)),
        },
    }


# ---------------------------------------------------------------------- 000 SCHUNK LWA
def demo_schunk_lwa(out: pathlib.Path, repeats: int = 200):
    """PTP motion with θ2 held near its current value, and solve times per singular class
    of the paper's Table 3."""
    plt = _pyplot()
    solver = schunk_lwa.LWASolver()
    ch = solver.chain
    qa = np.array([0.2, 0.6, -0.3, 1.2, 0.4, 0.8, -0.2])
    qb = np.array([1.1, 0.9, 0.5, 0.6, -0.6, 1.1, 0.7])
    from .comau_track import straight_line

    line = straight_line(ch.fk(qa), ch.fk(qb), 1.0)
    s = np.linspace(0, 1, 80)
    q = qa.copy()
    path = []
    for t in s:
        res = solver.solve_within_limits(line(t)[0], q)
        best = res.nearest(q)
        if best is None:
            raise RuntimeError(f"LWA demo: no in-limit solution at s={t:.3f}")
        q = best.q
        path.append(q)
    path = np.array(path)
    classes = {}
    rng = np.random.default_rng(5)
    for z2 in (True, False):
        for z4 in (True, False):
            for z6 in (True, False):
                qq = rng.uniform(-1, 1, 7)
                for flag, j in ((z2, 1), (z4, 3), (z6, 5)):
                    if flag:
                        qq[j] = 0.0
                T = ch.fk(qq)
                t0 = time.perf_counter()
                for _ in range(repeats):
                    r = solver.solve(T, qq)
                dt = (time.perf_counter() - t0) / repeats
                label = f"θ2{'=' if z2 else '≠'}0 θ4{'=' if z4 else '≠'}0 θ6{'=' if z6 else '≠'}0"
                classes[label] = {
                    "us": 1e6 * dt,
                    "solutions": len(r.solutions),
                    "max_position_error_m": max(x.position_error for x in r.solutions),
                }
    fig, ax = plt.subplots(1, 2, figsize=(11, 4))
    for j in range(7):
        ax[0].plot(s, np.degrees(path[:, j]), label=f"θ{j + 1}")
    ax[0].set_xlabel("path parameter")
    ax[0].set_ylabel("joint [deg]")
    ax[0].legend(ncol=4, fontsize=8)
    ax[0].set_title("PTP straight line, θ2 kept near its current value")
    ax[1].barh(list(classes), [v["us"] for v in classes.values()])
    ax[1].set_xlabel("solve time [µs] (Python)")
    ax[1].set_title("Table 3 classes")
    fig.tight_layout()
    _save_fig(fig, out / "schunk_lwa_ptp.png")
    plt.close(fig)
    return {
        "files": ["schunk_lwa_ptp.png"],
        "params": vars(solver.params),
        "table3_classes": classes,
        "max_joint_step_deg": float(np.degrees(np.abs(np.diff(path, axis=0)).max())),
    }


def run(robot: str, out_dir) -> dict:
    out = pathlib.Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    fn = {"schunk_lwa": demo_schunk_lwa, "iik6": demo_iik6, "comau_track": demo_comau_track, "ruu4": demo_ruu4}[robot]
    result = fn(out)
    result["robot"] = robot
    _save_json(result, out / f"{robot}_summary.json")
    result["files"] = result["files"] + [f"{robot}_summary.json"]
    return result
