"""Plans for the CLI: sampling a trajectory or a straight line into the setpoints that get
streamed (checked on the setpoints themselves), and planning a waypoint file from where
the arm is."""

from __future__ import annotations

import math
from dataclasses import dataclass
from collections.abc import Sequence

import numpy as np

from edarm_config.errors import UsageError
from ..kinematics import ARM_JOINTS, Kinematics
from .cartesian import MAX_LINE_S, CartesianPlan, cartesian_line
from .errors import BranchError, CollisionError, JointRateError, TrajectoryError
from .joint_path import joint_path
from .points_file import PointsFile
from .profiles import PROFILES, min_duration


@dataclass
class SampledPlan:
    """What gets streamed: joint values (deg; gripper mm) of `names` at times t."""

    names: tuple
    t: np.ndarray
    q: np.ndarray
    description: str = ""

    @property
    def duration(self) -> float:
        return float(self.t[-1]) if len(self.t) else 0.0


def sample_plan(plan, dt: float, names=ARM_JOINTS, description="", vmax=None, amax=None) -> SampledPlan:
    """Sample a plan every dt.

    A Cartesian plan is checked on the setpoints themselves: its duration is rounded up to a
    whole number of periods (every streamed segment is dt long), and with `vmax` / `amax`
    the line is slowed until no joint moves faster than vmax between two setpoints and no
    second difference (from rest before the first setpoint to rest after the last) exceeds
    amax — the rate check works on a finite grid and can miss the tip of a peak near a
    singularity.  It converges or refuses (JointRateError): never an endless slow-down.
    """
    if isinstance(plan, CartesianPlan):
        t, q = _sample_line(plan, dt, vmax, amax)
    else:
        t, q = plan.sample_uniform(dt)[:2]
    return SampledPlan(tuple(names), t, q, description)


def setpoint_rates(q, dt):
    """Largest |speed| and |acceleration| per joint of setpoints q (m, n) dt apart, starting
    and ending at rest (what the board's queue plays)."""
    q = np.asarray(q, dtype=float)
    if len(q) < 2:
        return np.zeros(q.shape[-1]), np.zeros(q.shape[-1])
    v = np.diff(q, axis=0) / dt
    z = np.zeros((1, q.shape[1]))
    a = np.diff(np.concatenate([z, v, z]), axis=0) / dt
    return np.abs(v).max(axis=0), np.abs(a).max(axis=0)


def _sample_line(plan, dt, vmax, amax, attempts=12):
    vmax = np.full(5, np.inf) if vmax is None else np.asarray(vmax, dtype=float)
    amax = np.full(5, np.inf) if amax is None else np.asarray(amax, dtype=float)
    for _ in range(attempts):
        n = max(1, int(math.ceil(plan.duration / dt - 1e-9)))
        if n * dt > MAX_LINE_S:
            break
        plan.duration = n * dt
        t = np.arange(n + 1) * dt
        q = plan.joints_at(plan.path_parameter(t)[0])
        v, a = setpoint_rates(q, dt)
        ratio = max(float(np.max(v / vmax)), math.sqrt(float(np.max(a / amax))))
        if ratio <= 1.0:
            _check_line_setpoints(plan, t, q)
            return t, q
        plan.duration = n * dt * ratio * 1.0005
    raise JointRateError(
        f"the straight line's setpoints cannot be brought inside the joint speed/acceleration "
        f"limits within {MAX_LINE_S:g} s (it passes too close to a singularity); use a joint-space move",
        min_duration_s=None,
    )


def _check_line_setpoints(plan, t, q):
    """The planner checked its grid; a setpoint between two grid samples could still peak
    past a limit or into an obstacle: refuse rather than stream it."""
    kin = plan.kin
    inside = kin.within_limits(q)
    clear = kin.clear(q)
    if inside.all() and clear.all():
        return
    i = int(np.flatnonzero(~(inside & clear))[0])
    p = kin.fk(q[i])[:3, 3]
    where = f"{t[i]:.2f} s in (tool at {p[0]:.1f}, {p[1]:.1f}, {p[2]:.1f} mm)"
    if not inside[i]:
        raise BranchError(
            f"straight line: the followed solution leaves the joint limits {where}: "
            f"{'; '.join(kin.limit_violations(q[i]))}; use a joint-space move"
        )
    raise CollisionError(f"straight line collides {where}: {kin.collision_report(q[i])}")


def check_clear(kin, plan: SampledPlan, what: str) -> None:
    """CollisionError if any setpoint of an arm plan hits the table, base column or links."""
    if kin.workspace is None or plan is None or list(plan.names[:5]) != list(ARM_JOINTS):
        return
    clear = kin.clear(plan.q[:, :5])
    if clear.all():
        return
    i = int(np.flatnonzero(~clear)[0])
    raise CollisionError(
        f"{what} collides {plan.t[i]:.2f} s in (joints {', '.join(f'{v:.1f}' for v in plan.q[i, :5])} "
        f"deg): {kin.collision_report(plan.q[i, :5])}; nothing was sent"
    )


def concatenate(plans: Sequence[SampledPlan], description="") -> SampledPlan:
    """Run plans one after the other (each starts where the previous ended)."""
    ts, qs, t0 = [], [], 0.0
    for k, pl in enumerate(plans):
        skip = 1 if k else 0  # the first sample repeats the previous end
        ts.append(pl.t[skip:] + t0)
        qs.append(pl.q[skip:])
        t0 += pl.duration
    return SampledPlan(plans[0].names, np.concatenate(ts), np.concatenate(qs), description)


def limits_for(cfg, names):
    """Speed/acceleration limits (units/s, units/s²) of config joints `names`."""
    v, a = [], []
    for name in names:
        j = cfg.joint(name)
        v.append(j.motion.max_speed_cps / abs(j.counts_per_unit))
        a.append(j.motion.max_accel_cps2 / abs(j.counts_per_unit))
    return np.array(v), np.array(a)


def plan_points_file(
    pf: PointsFile,
    kin: Kinematics,
    cfg,
    current: dict,
    dt: float,
    profile: str | None = None,
    linear: bool | None = None,
    elbow: str | None = None,
    limits=None,
    timing: str = "uniform",
) -> SampledPlan:
    """Plan a file's points from the arm's current joint values `current` {name: value}.

    The arm first moves from where it is to the first point (a joint-space move of the same
    profile); file times, if given, count from that first point.  `limits` (vmax, amax)
    for the file's joints override the config's.
    """
    profile = profile or pf.profile or "quintic"
    linear = bool(pf.linear if linear is None else linear)
    if profile not in PROFILES:
        raise TrajectoryError(f"profile must be one of {', '.join(PROFILES)}, got {profile!r}")
    if pf.space == "joint":
        if linear:
            raise TrajectoryError(f"{pf.path}: --linear needs Cartesian points (x, y, z, …)")
        names = pf.names
        start = np.array([current[n] for n in names], dtype=float)
        points = pf.values
        qs = [points[i] for i in range(len(points))]
        for i, q in enumerate(qs):
            if not kin.within_limits(q[:5]):
                raise TrajectoryError(
                    f"{pf.path}: point {i + 1} outside the joint limits ({'; '.join(kin.limit_violations(q[:5]))})"
                )
            if len(names) > 5:
                _check_extra(cfg, names[5:], q[5:], pf.path, i)
    else:
        names = ARM_JOINTS
        start = np.array([current[n] for n in names], dtype=float)
        pose = kin.fk_pose(start)
        pitch, roll = float(pose.pitch_deg), float(pose.roll_deg)
        qs, prev = [], start
        cart = []
        for i, (x, y, z, pt, rl) in enumerate(pf.values):
            pitch = pitch if math.isnan(pt) else pt
            roll = roll if math.isnan(rl) else rl
            cart.append(((x, y, z), pitch, roll))
            if not linear:
                try:
                    _, prev = kin.solve([x, y, z], pitch, roll, elbow=elbow, current_deg=prev)
                except UsageError as exc:
                    raise TrajectoryError(f"{pf.path}: point {i + 1}: {exc}") from None
                qs.append(prev)
    vmax, amax = limits if limits is not None else limits_for(cfg, names)
    if pf.space == "cartesian" and linear:
        return _plan_lines(pf, kin, start, cart, vmax, amax, profile, dt, elbow, timing)
    # Joint-space path: lead-in to the first point, then the file's points.
    lead = min_duration(qs[0] - start, vmax, amax, profile)
    pts = [start] + qs if lead > 1e-6 else list(qs)
    if len(pts) < 2:
        return SampledPlan(tuple(names), np.array([0.0]), np.array([start]), "already there")
    times = None
    if pf.times is not None:
        rel = pf.times - pf.times[0]
        times = np.concatenate([[0.0], lead + rel]) if lead > 1e-6 else rel
    traj = joint_path(np.array(pts), vmax, amax, profile, times=times, names=names)
    plan = sample_plan(traj, dt, names, f"{pf.space} path, {len(qs)} points, {profile}")
    check_clear(kin, plan, f"{pf.path}: the {pf.space} path")
    return plan


def _check_extra(cfg, names, values, path, i):
    for name, v in zip(names, values):
        j = cfg.joint(name)
        lo, hi = sorted((j.to_units(j.soft_limits[0]), j.to_units(j.soft_limits[1])))
        if not lo - 1e-9 <= v <= hi + 1e-9:
            raise TrajectoryError(f"{path}: point {i + 1}: {name} {v:g} {j.unit} outside [{lo:g}, {hi:g}]")


def _plan_lines(pf, kin, start, cart, vmax, amax, profile, dt, elbow, timing="uniform"):
    pieces, q = [], start
    first_p, first_pitch, first_roll = cart[0]
    # Lead-in to the first point in joint space (the arm may be anywhere).
    try:
        _, q_first = kin.solve(first_p, first_pitch, first_roll, elbow=elbow, current_deg=start)
    except UsageError as exc:
        raise TrajectoryError(f"{pf.path}: point 1: {exc}") from None
    if np.abs(q_first - start).max() > 1e-6:
        pieces.append(sample_plan(joint_path([start, q_first], vmax, amax, profile), dt))
        check_clear(kin, pieces[-1], f"{pf.path}: the move to point 1")
    q = q_first
    for i in range(1, len(cart)):
        p, pitch, roll = cart[i]
        T = None if pf.times is None else float(pf.times[i] - pf.times[i - 1])
        try:
            line = cartesian_line(kin, q, p, pitch, roll, vmax, amax, duration=T, profile=profile, timing=timing)
        except TrajectoryError as exc:
            raise type(exc)(f"{pf.path}: line to point {i + 1}: {exc}") from None
        pieces.append(sample_plan(line, dt, vmax=vmax, amax=amax))
        q = pieces[-1].q[-1]
    if not pieces:
        return SampledPlan(ARM_JOINTS, np.array([0.0]), np.array([start]), "already there")
    return concatenate(pieces, f"straight lines through {len(cart)} points, {profile}")


def rate_limits_deg(kin: Kinematics):
    """Per-joint speed and acceleration limits in deg/s and deg/s² from the config's counts."""
    joints = kin._need_joints()
    v = np.array([j.motion.max_speed_cps / abs(j.counts_per_unit) for j in joints])
    a = np.array([j.motion.max_accel_cps2 / abs(j.counts_per_unit) for j in joints])
    return v, a
