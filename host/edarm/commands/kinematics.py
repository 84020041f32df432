"""Kinematics commands: fk, ik, goto, traj (conventions: docs/kinematics.md)."""

from __future__ import annotations

import contextlib

import math

import numpy as np

from edarm_config.errors import BoardRefused, UsageError
from .common import (
    examples,
    add_json_argument,
    add_port_argument,
    load_local_config,
    open_arm,
    print_json,
    progress,
    want_progress,
)

DEFAULT_RATE_HZ = 50.0  # setpoints per second streamed to the board's queue
SETTLE_TIMEOUT_S = 5.0  # after the last setpoint, time allowed to settle onto it


def register(sub) -> None:
    p = sub.add_parser(
        "fk",
        help="forward kinematics: tool pose for five joint angles (deg)",
        description="Tool position, rotation, pitch and roll for joint angles "
        "base shoulder elbow wrist_pitch wrist_roll (degrees; see docs/kinematics.md).",
        epilog=examples("edarm fk 0 45 -30 -90 0", "edarm fk 7500 1200 900 2000 3115 --counts --json"),
    )
    p.add_argument("joints", nargs=5, metavar="Q", help="joint angles in degrees (or counts with --counts)")
    p.add_argument("--counts", action="store_true", help="the five values are encoder counts")
    add_json_argument(p)
    p.set_defaults(func=cmd_fk)

    p = sub.add_parser(
        "ik",
        help="inverse kinematics: every joint solution for a tool position + pitch",
        description="All four solutions (front/back base, elbow up/down) for tool position "
        "X Y Z in mm, each flagged for the joint limits.",
        epilog=examples("edarm ik 300 0 400 --pitch -90", "edarm ik 300 0 400 --pitch -90 --roll 45 --json"),
    )
    _add_xyz(p)
    p.add_argument(
        "--pitch",
        type=float,
        default=0.0,
        metavar="DEG",
        help="gripper angle above the horizontal (default 0; -90 = pointing down)",
    )
    p.add_argument("--roll", type=float, default=0.0, metavar="DEG", help="wrist roll (default 0)")
    add_json_argument(p)
    p.set_defaults(func=cmd_ik)

    p = sub.add_parser(
        "goto",
        help="move the tool to X Y Z (joint-space, or a straight line with --linear)",
        description="Move the tool to X Y Z (mm). Pitch and roll default to the arm's current "
        "ones. Joint-space by default; --linear keeps the tool on a straight line "
        "and refuses, before moving, lines that leave the workspace, pass a "
        "singularity too fast, or need another IK solution.",
        epilog=examples("edarm --port sim:// goto 300 100 300", "edarm goto 300 100 300 --linear --dry-run --json"),
    )
    _add_xyz(p)
    p.add_argument("--pitch", type=float, default=None, metavar="DEG", help="gripper pitch (default: keep)")
    p.add_argument("--roll", type=float, default=None, metavar="DEG", help="wrist roll (default: keep)")
    p.add_argument("--elbow", choices=("up", "down"), default=None, help="IK branch (default: nearest to now)")
    p.add_argument("--linear", action="store_true", help="straight tool line (Cartesian path)")
    _add_motion_options(p)
    _add_from_option(p)
    add_port_argument(p)
    add_json_argument(p)
    p.set_defaults(func=cmd_goto)

    p = sub.add_parser(
        "traj",
        help="stream a trajectory file (CSV/TOML of joint or Cartesian points)",
        description="Plan the file's points from the arm's current position and stream them "
        "through the board's setpoint queue. File format: docs/kinematics.md.",
        epilog=examples("edarm --port sim:// traj points.csv", "edarm traj points.toml --dry-run --json"),
    )
    p.add_argument("file", metavar="FILE", help=".csv or .toml")
    p.add_argument(
        "--linear",
        action="store_true",
        default=None,
        help="Cartesian points: straight lines between them (default: the file's `linear`, else off)",
    )
    p.add_argument("--elbow", choices=("up", "down"), default=None, help="IK branch for Cartesian points")
    p.add_argument("--plot", metavar="PNG", default=None, help="plot planned vs measured joints")
    _add_motion_options(p, duration=False)
    _add_from_option(p)
    add_port_argument(p)
    add_json_argument(p)
    p.set_defaults(func=cmd_traj)


def _add_xyz(p):
    for axis in "XYZ":
        p.add_argument(axis.lower(), type=float, metavar=axis, help=f"tool {axis.lower()} in mm")


def _add_from_option(p) -> None:
    p.add_argument(
        "--from",
        dest="from_deg",
        nargs=5,
        type=float,
        metavar="Q",
        default=None,
        help="with --dry-run: plan from these joint angles (deg) instead of asking the board",
    )


def _add_motion_options(p, duration=True):
    p.add_argument(
        "--profile", choices=("cubic", "quintic", "lspb"), default=None, help="time profile (default quintic)"
    )
    if duration:
        p.add_argument(
            "--duration",
            type=float,
            default=None,
            metavar="S",
            help="duration in seconds (default: as fast as the joint limits allow)",
        )
    else:
        p.set_defaults(duration=None)
    p.add_argument(
        "--timing",
        choices=("uniform", "adaptive"),
        default="uniform",
        help="straight lines: one speed scaling for the whole line (default), or slow down only near singularities",
    )
    p.add_argument(
        "--rate",
        type=float,
        default=DEFAULT_RATE_HZ,
        metavar="HZ",
        help=f"setpoints per second (default {DEFAULT_RATE_HZ:g})",
    )
    p.add_argument("--dry-run", action="store_true", help="plan and print, do not move")


# ---------------------------------------------------------------------------- helpers


def _kin(args):
    from ..kinematics import Kinematics

    cfg = load_local_config(args)
    return cfg, Kinematics.from_config(cfg)


def _finite(name, v):
    if v is not None and not math.isfinite(v):
        raise UsageError(f"{name} must be a finite number, got {v}")
    return v


def _numbers(values, what):
    out = []
    for v in values:
        try:
            f = float(v)
        except ValueError:
            raise UsageError(f"{what}: {v!r} is not a number") from None
        _finite(what, f)
        out.append(f)
    return np.array(out)


def _check_motion_args(args):
    if args.duration is not None and not (math.isfinite(args.duration) and args.duration > 0):
        raise UsageError(f"--duration must be a positive number of seconds, got {args.duration:g}")
    if not (math.isfinite(args.rate) and 1.0 <= args.rate <= 1000.0):
        raise UsageError(f"--rate must be between 1 and 1000 Hz, got {args.rate:g}")
    if args.from_deg is not None and not args.dry_run:
        raise UsageError("--from plans without the board: use it with --dry-run")


def _fmt_q(q):
    return " ".join(f"{v:8.2f}" for v in q)


def _stream_points(cfg, plan):
    """SampledPlan -> [(duration_s, {joint: counts})] for Arm.stream (skips the start sample).

    Durations are whole milliseconds (what the board takes) rounded on the cumulative time,
    so the stream does not drift.  Every segment is checked against the firmware's own
    speed rule (max_speed_cps over the segment, plus half a count) before anything is sent.
    """
    from ..trajectory import TrajectoryError

    joints = [cfg.joint(n) for n in plan.names]
    counts = np.stack([np.rint(j.to_counts(plan.q[:, i])) for i, j in enumerate(joints)], axis=1).astype(int)
    ms = np.rint(plan.t * 1000.0).astype(int)
    keep = [0]
    for k in range(1, len(ms)):
        if ms[k] > ms[keep[-1]]:
            keep.append(k)
        elif k == len(ms) - 1 and len(keep) > 1:
            keep[-1] = k  # same millisecond as the previous sample: the final one wins
    cps = np.array([j.motion.max_speed_cps for j in joints])
    cps2 = np.array([j.motion.max_accel_cps2 for j in joints])
    points = []
    v_prev, s_prev = np.zeros(len(joints)), 0.0
    for a, b in zip(keep[:-1], keep[1:]):
        dur = int(ms[b] - ms[a])
        sec = dur / 1000.0
        step = np.abs(counts[b] - counts[a])
        bad = step > cps * sec + 0.5
        if bad.any():
            j = int(np.flatnonzero(bad)[0])
            raise TrajectoryError(
                f"planned setpoint {len(points)} moves {plan.names[j]} {step[j]} counts in {dur} ms, "
                f"faster than its {cps[j]:g} counts/s (nothing was sent)"
            )
        # The firmware's acceleration rule for streamed segments (docs/kinematics.md).
        v = (counts[b] - counts[a]) / sec
        slack = 1.0 / sec + 1.0 / (s_prev if s_prev > 0 else sec)
        bad = np.abs(v - v_prev) > cps2 * 0.5 * (sec + s_prev) + slack
        if bad.any():
            j = int(np.flatnonzero(bad)[0])
            raise TrajectoryError(
                f"planned setpoint {len(points)} changes {plan.names[j]}'s speed by "
                f"{abs(v[j] - v_prev[j]):.0f} counts/s in {dur} ms, beyond its "
                f"{cps2[j]:g} counts/s² (nothing was sent)"
            )
        v_prev, s_prev = v, sec
        points.append((sec, {n: int(c) for n, c in zip(plan.names, counts[b])}))
    return points


def _current(arm, cfg, names, measured=False):
    """{joint: value in its unit}: where the board holds each joint (its reference: setpoints
    continue from there), or with `measured` the encoder positions.  Unhomed joints have no
    meaningful angle: refused before anything is planned."""
    joints = arm.status()["joints"]
    cur = {}
    for n in names:
        if n not in joints:
            raise UsageError(f"board reported no joint {n!r}")
        if not joints[n].get("homed", True):
            raise BoardRefused(
                f"joint {n} is not homed: its angle is unknown (run `edarm home` first)", code="E_NOT_HOMED"
            )
        counts = joints[n]["position" if measured else "reference"]
        cur[n] = float(cfg.joint(n).to_units(counts))
    return cur


def _settle(arm, cfg, plan):
    """Wait until the joints sit on the plan's last setpoint (within a count) or stop moving."""
    goal = {n: int(round(float(cfg.joint(n).to_counts(v)))) for n, v in zip(plan.names, plan.q[-1])}
    arm.wait_until_there(goal, timeout=SETTLE_TIMEOUT_S)


def stream_limits(cfg, names, rate_hz):
    """Planning limits for streamed setpoints: the config's speed less what rounding can add
    (one count per segment from whole-count setpoints, half a millisecond from whole-ms
    durations; the firmware refuses segments above its speed limit), and the config's
    acceleration."""
    from ..trajectory import limits_for

    vmax, amax = limits_for(cfg, names)
    dt = 1.0 / rate_hz
    cps = np.array([cfg.joint(n).motion.max_speed_cps for n in names])
    # one count of rounding per segment, and half a millisecond of rounding on its duration
    return vmax * np.maximum(0.5, 1.0 - 1.0 / (cps * dt) - 0.0005 / dt), amax


def _run(arm, cfg, plan, args, record=False):
    """Stream a SampledPlan; returns (stream summary, telemetry dict or None)."""
    points = _stream_points(cfg, plan)
    if not points:
        return {"setpoints": 0}, None
    bar = progress(len(points), "traj" if record else "goto", want_progress(args), unit=" setpoints")
    measured = None
    recording = arm.recording() if record else contextlib.nullcontext()
    try:
        with recording as rec, bar:
            summary = arm.stream(points, progress=bar)
    except KeyboardInterrupt:
        arm.stop()  # queued setpoints would keep the arm moving for a while: hold it now
        raise
    if record:
        measured = rec.arrays()
    return summary, measured


# ---------------------------------------------------------------------------- fk / ik


def cmd_fk(args) -> int:
    cfg, kin = _kin(args)
    vals = _numbers(args.joints, "fk")
    q = kin.from_counts(vals) if args.counts else vals
    pose = kin.fk_pose(q)
    out = {
        "position_mm": pose.position.tolist(),
        "rotation": pose.rotation.tolist(),
        "pitch_deg": float(pose.pitch_deg),
        "roll_deg": float(pose.roll_deg),
        "joints_deg": q.tolist(),
        "within_limits": bool(kin.within_limits(q)),
    }
    if getattr(args, "json", False):
        print_json(out)
        return 0
    x, y, z = out["position_mm"]
    print(f"position  x {x:.3f}  y {y:.3f}  z {z:.3f} mm")
    print(f"pitch {out['pitch_deg']:.3f} deg  roll {out['roll_deg']:.3f} deg")
    print("rotation (columns: tool x, y, z in the base frame)")
    for row in pose.rotation:
        print("  " + " ".join(f"{v:9.6f}" for v in row))
    bad = kin.limit_violations(q)
    print("joint limits: " + ("ok" if not bad else "; ".join(bad)))
    return 0


def cmd_ik(args) -> int:
    from ..kinematics import ARM_JOINTS, BRANCHES, ReachError

    cfg, kin = _kin(args)
    p = np.array([_finite("X", args.x), _finite("Y", args.y), _finite("Z", args.z)])
    _finite("--pitch", args.pitch)
    _finite("--roll", args.roll)
    sol = kin.ik(p, args.pitch, args.roll)
    solutions = []
    for k, name in enumerate(BRANCHES):
        if not sol.reachable[k]:
            continue
        q = sol.joints_deg[k]
        solutions.append(
            {
                "branch": name,
                "joints_deg": q.tolist(),
                "within_limits": bool(sol.within_limits[k]),
                "collision_free": bool(sol.collision_free[k]),
                "counts": kin.counts_dict(q),
            }
        )
    any_ok = bool(sol.usable.any())
    if getattr(args, "json", False):
        print_json({"solutions": solutions})
    else:
        if solutions:
            print(f"{'branch':11s}" + "".join(f"{n:>12s}" for n in ARM_JOINTS) + "  limits")
            for s in solutions:
                q = np.array(s["joints_deg"])
                flag = "ok" if s["within_limits"] else "; ".join(kin.limit_violations(q))
                if s["within_limits"] and not s["collision_free"]:
                    flag = "collides: " + kin.collision_report(q)
                print(f"{s['branch']:11s}" + "".join(f"{v:12.3f}" for v in q) + f"  {flag}")
                print(f"{'  counts':11s}" + "".join(f"{s['counts'][n]:12d}" for n in ARM_JOINTS))
    if not any_ok:
        raise ReachError(kin.explain(p, args.pitch, args.roll, sol))
    return 0


# ---------------------------------------------------------------------------- goto


def plan_goto(
    kin,
    cfg,
    q_now,
    target,
    pitch=None,
    roll=None,
    elbow=None,
    linear=False,
    duration=None,
    profile=None,
    rate_hz=DEFAULT_RATE_HZ,
    timing="uniform",
):
    """Plan a goto from joints q_now (deg). Returns (SampledPlan, info dict). Raises
    ReachError / TrajectoryError (exit 2) before anything could move."""
    from ..kinematics import ARM_JOINTS, BRANCHES
    from ..trajectory import BranchError, cartesian_line, check_clear, joint_path, sample_plan

    profile = profile or "quintic"
    q_now = np.asarray(q_now, dtype=float)
    pose = kin.fk_pose(q_now)
    pitch = float(pose.pitch_deg) if pitch is None else float(pitch)
    vmax, amax = stream_limits(cfg, ARM_JOINTS, rate_hz)
    dt = 1.0 / rate_hz
    if linear:
        if elbow is not None:
            k = int(
                np.argmin(
                    np.abs(
                        kin.ik(pose.position, pose.pitch_deg, pose.roll_deg, base_hint_deg=q_now[0]).joints_deg - q_now
                    ).max(axis=-1)
                )
            )
            if not BRANCHES[k].endswith(elbow):
                raise BranchError(
                    f"--elbow {elbow} with --linear: the arm is {BRANCHES[k]} and a straight "
                    f"line keeps its IK solution; move without --linear to change branch"
                )
        line = cartesian_line(
            kin, q_now, target, pitch, roll, vmax, amax, duration=duration, profile=profile, timing=timing
        )
        plan = sample_plan(line, dt, ARM_JOINTS, f"straight line, {timing} timing", vmax=vmax, amax=amax)
        branch, q_goal = line.branches[-1], plan.q[-1]
    else:
        branch, q_goal = kin.solve(target, pitch, 0.0 if roll is None else roll, elbow=elbow, current_deg=q_now)
        if roll is None:
            # keep the roll joint where it is (the pose's roll changes with the branch side)
            q_goal[4] = q_now[4]
        times = None if duration is None else [0.0, duration]
        if np.abs(q_goal - q_now).max() < 1e-9:
            times = None
        traj = (
            joint_path([q_now, q_goal], vmax, amax, profile, times=times)
            if np.abs(q_goal - q_now).max() > 1e-9
            else None
        )
        plan = sample_plan(traj, dt, ARM_JOINTS, "joint space") if traj is not None else None
        check_clear(kin, plan, f"the joint-space move to ({target[0]:g}, {target[1]:g}, {target[2]:g}) mm")
    info = {
        "target_mm": [float(v) for v in target],
        "pitch_deg": pitch,
        "roll_deg": float(kin.fk_pose(q_goal).roll_deg),
        "branch": branch,
        "mode": "linear" if linear else "joint",
        "profile": profile,
        "duration_s": plan.duration if plan is not None else 0.0,
        "joints_deg": [float(v) for v in q_goal],
        "counts": kin.counts_dict(q_goal),
    }
    return plan, info


def cmd_goto(args) -> int:
    cfg, kin = _kin(args)
    _check_motion_args(args)
    target = np.array([_finite("X", args.x), _finite("Y", args.y), _finite("Z", args.z)])
    _finite("--pitch", args.pitch)
    _finite("--roll", args.roll)
    plan_args = dict(
        pitch=args.pitch,
        roll=args.roll,
        elbow=args.elbow,
        linear=args.linear,
        duration=args.duration,
        profile=args.profile,
        rate_hz=args.rate,
        timing=args.timing,
    )
    if args.dry_run and args.from_deg is not None:
        q_now = np.asarray(args.from_deg, dtype=float)
        if not kin.within_limits(q_now):
            raise UsageError(f"--from is outside the joint limits ({'; '.join(kin.limit_violations(q_now))})")
        plan, info = plan_goto(kin, cfg, q_now, target, **plan_args)
        return _report_goto(args, plan, info)
    from ..kinematics import ARM_JOINTS

    with open_arm(args) as arm:
        cur = _current(arm, cfg, ARM_JOINTS)
        q_now = np.array([cur[n] for n in ARM_JOINTS])
        plan, info = plan_goto(kin, cfg, q_now, target, **plan_args)
        if args.dry_run:
            return _report_goto(args, plan, info)
        summary = {"setpoints": 0}
        if plan is not None:
            summary, _ = _run(arm, cfg, plan, args)
            _settle(arm, cfg, plan)
        end = _current(arm, cfg, ARM_JOINTS, measured=True)
        q_end = np.array([end[n] for n in ARM_JOINTS])
    reached = kin.fk(q_end)[:3, 3]
    info.update(
        {
            "setpoints": summary.get("setpoints", 0),
            "reached_mm": reached.tolist(),
            "reached_joints_deg": q_end.tolist(),
            "error_mm": float(np.linalg.norm(reached - target)),
            "resolution_mm": float(kin.cartesian_resolution_mm(q_end)),
            "stream": summary,
        }
    )
    return _report_goto(args, plan, info, moved=True)


def _report_goto(args, plan, info, moved=False) -> int:
    if getattr(args, "json", False):
        print_json(info)
        return 0
    x, y, z = info["target_mm"]
    what = "would move" if not moved else "moved"
    n = 0 if plan is None else max(len(plan.t) - 1, 0)
    print(
        f"goto ({x:g}, {y:g}, {z:g}) mm pitch {info['pitch_deg']:.2f} roll {info['roll_deg']:.2f} deg: "
        f"{info['branch']}, {info['mode']} {info['profile']}, {info['duration_s']:.2f} s, {n} setpoints ({what})"
    )
    print(f"joints  {_fmt_q(info['joints_deg'])} deg")
    print("counts  " + " ".join(f"{k}={v}" for k, v in info["counts"].items()))
    if moved:
        rx, ry, rz = info["reached_mm"]
        print(
            f"reached ({rx:.3f}, {ry:.3f}, {rz:.3f}) mm: error {info['error_mm']:.3f} mm "
            f"(one count per joint moves the tool up to {info['resolution_mm']:.3f} mm here)"
        )
    return 0


# ---------------------------------------------------------------------------- traj


def cmd_traj(args) -> int:
    from ..kinematics import ARM_JOINTS
    from ..trajectory import plan_points_file, read_points_file

    cfg, kin = _kin(args)
    _check_motion_args(args)
    pf = read_points_file(args.file)
    names = pf.names if pf.space == "joint" else ARM_JOINTS
    plan_kw = dict(
        profile=args.profile,
        linear=args.linear,
        elbow=args.elbow,
        limits=stream_limits(cfg, names, args.rate),
        timing=args.timing,
    )
    dt = 1.0 / args.rate
    if args.dry_run and args.from_deg is not None:
        current = dict(zip(ARM_JOINTS, args.from_deg))
        for extra in names[5:]:
            j = cfg.joint(extra)
            current[extra] = float(j.to_units(j.homing.park_counts))
        plan = plan_points_file(pf, kin, cfg, current, dt, **plan_kw)
        return _report_traj(args, plan, None, None, cfg)
    with open_arm(args) as arm:
        current = _current(arm, cfg, names)
        plan = plan_points_file(pf, kin, cfg, current, dt, **plan_kw)
        if args.dry_run:
            return _report_traj(args, plan, None, None, cfg)
        summary, measured = _run(arm, cfg, plan, args, record=bool(args.plot))
        _settle(arm, cfg, plan)
        final = _current(arm, cfg, names, measured=True)
    if args.plot:
        plot_planned_vs_measured(args.plot, plan, measured, cfg)
    return _report_traj(args, plan, summary, final, cfg)


def _report_traj(args, plan, summary, final, cfg) -> int:
    end = plan.q[-1]
    out = {
        "description": plan.description,
        "duration_s": plan.duration,
        "setpoints": max(len(plan.t) - 1, 0),
        "joints": list(plan.names),
        "final_planned": end.tolist(),
    }
    if final is not None:
        out["final_measured"] = [final[n] for n in plan.names]
        out["stream"] = summary
    if getattr(args, "json", False):
        print_json(out)
        return 0
    print(
        f"traj: {plan.description}: {plan.duration:.2f} s, {out['setpoints']} setpoints"
        + ("" if final is not None else " (dry run, nothing moved)")
    )
    print("end planned  " + _fmt_q(end))
    if final is not None:
        print("end measured " + _fmt_q(out["final_measured"]))
        if args.plot:
            print(f"plot: {args.plot}")
    return 0


def plot_planned_vs_measured(path, plan, measured, cfg) -> None:
    """One axis per joint: planned angle over time, measured position on top (if recorded)."""
    from ..plotting import atomic_path
    from ..plotting import pyplot_free as plt  # no global backend switch

    n = len(plan.names)
    fig, axes = plt.subplots(n, 1, figsize=(8, 1.8 * n + 0.6), sharex=True)
    axes = np.atleast_1d(axes)
    t_meas = None
    if measured is not None and len(measured.get("t", [])):
        t_meas = measured["t"]
        # Align the recording with the plan: the plan starts where the reference first moves.
        moved = np.flatnonzero(
            np.any([np.abs(measured[nm]["ref"] - measured[nm]["ref"][0]) > 0 for nm in plan.names], axis=0)
        )
        if moved.size:
            t_meas = t_meas - t_meas[max(moved[0] - 1, 0)]
    for ax, i, name in zip(axes, range(n), plan.names):
        j = cfg.joint(name)
        ax.plot(plan.t, plan.q[:, i], label="planned", lw=1.5)
        if t_meas is not None:
            ax.plot(t_meas, j.to_units(measured[name]["pos"]), label="measured", lw=1.0, ls="--")
        ax.set_ylabel(f"{name}\n[{j.unit}]")
        ax.grid(True, alpha=0.3)
    axes[0].legend(loc="best", fontsize=8)
    axes[0].set_title(plan.description + ("" if t_meas is not None else " (no telemetry recorded)"))
    axes[-1].set_xlabel("time [s]")
    fig.tight_layout()
    with atomic_path(path, ".png") as tmp:
        fig.savefig(tmp, dpi=100, format="png")
    plt.close(fig)
