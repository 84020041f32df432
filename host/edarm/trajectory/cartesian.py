"""Straight tool lines for the ED-7220C, checked for the three problems of paper §3.2
before anything moves (docs/kinematics.md, "Trajectories").

How a line is planned:

1. The tool point moves on the segment, pitch and roll change linearly (a 5-axis arm's
   gripper axis always lies in the vertical plane through the waist axis, so orientation is
   interpolated in the two angles it can set).  The line is sampled every 1 mm / 1°.
2. **Following the arm's own solution.**  At each sample the IK solution that continues the
   previous one is the one of the same elbow (base side front/back may swap where the line
   passes the waist axis: the motion is continuous there, only the label changes) whose
   angle-wrapped joint difference is smallest.  Joints are then unwrapped, so a joint that
   would have to turn past its end (the roll past ±180°, the base past ±155°) is seen
   leaving its limits instead of silently jumping to another solution.
3. **Refinement.**  Wherever the followed joints move more than `_REFINE_DEG` between two
   samples (near a singularity: the waist axis, full stretch) the interval is halved, down to
   `_MIN_STEP_MM` of tool travel.  A jump that does not shrink with the interval is a change of
   branch and is refused (`BranchError`), naming the joint, the jump and the place.
4. **Rates.**  q'(s) and q''(s) on the refined grid give the slowest joint.  "uniform" timing
   stretches one rest-to-rest profile over the whole line; "adaptive" integrates the path
   speed forward and backward under every joint's speed limit and half its acceleration
   limit (the other half is kept for the curvature term q''ṡ²), and plays it back as an
   exact piecewise-quadratic s(t) (constant s̈ per cell, so ṡ is continuous).  A line that
   would need more than `MAX_LINE_S` seconds is refused instead of planned.
5. `sampling.sample_plan` then checks the streamed setpoints themselves (speed and
   acceleration of the 50 Hz samples, from rest to rest) and slows the line until they pass,
   or refuses.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from ..kinematics import ARM_JOINTS, BRANCHES, IKSolutions, Kinematics, wrap_deg
from .errors import BranchError, CollisionError, JointRateError, TrajectoryError, WorkspaceError
from .profiles import PROFILES, _check_duration, scalar_profile

MAX_LINE_S = 600.0  # a line slower than this passes too close to a singularity: refused
_REFINE_DEG = 1.0  # halve an interval while a followed joint moves more than this across it
_JUMP_DEG = 2.0  # ... and call it a branch change if it still moves more at the finest step
_MIN_STEP_MM = 1e-4  # finest refinement, in mm of tool travel (or 1e-4 deg of pitch/roll)
_MAX_SAMPLES = 200_000
_MAX_ROUNDS = 40
_AXIS_TOL_MM = 1e-9


@dataclass
class CartesianPlan:
    """A straight tool line sampled along the path parameter s ∈ [0, 1] (refined near
    singularities), followed by continuity from the arm's current solution.

    `q_deg` (m, 5) are the followed joints, unwrapped (continuous, may show e.g. roll 180);
    `branches` names the IK branch per sample (front/back may swap at the waist axis, the
    motion does not).  Adaptive timing stores the time and path speed at each sample.
    """

    kin: Kinematics
    start_position: np.ndarray
    goal_position: np.ndarray
    start_pitch: float
    delta_pitch: float
    start_roll: float
    delta_roll: float
    s: np.ndarray
    q_deg: np.ndarray
    branches: tuple
    duration: float
    profile: str = "quintic"
    timing_t: np.ndarray | None = None  # adaptive: time at each s (for the fastest timing)
    timing_sd: np.ndarray | None = None  # adaptive: ṡ at each s (same time base)
    labels: np.ndarray | None = None  # branch index per sample

    @property
    def timing(self) -> str:
        return "uniform" if self.timing_t is None else "adaptive"

    @property
    def branch(self) -> str:
        return self.branches[0]

    def poses(self, s):
        s = np.asarray(s, dtype=float)
        p = self.start_position + s[..., None] * (self.goal_position - self.start_position)
        return p, self.start_pitch + s * self.delta_pitch, self.start_roll + s * self.delta_roll

    def path_parameter(self, t):
        """s(t), ṡ(t), s̈(t) for the plan's duration."""
        t = np.asarray(t, dtype=float)
        if self.timing_t is None:
            seg = scalar_profile(self.profile, self.duration)
            s, sd, sdd = seg.evaluate(t)
            return np.clip(s[..., 0], 0.0, 1.0), sd[..., 0], sdd[..., 0]
        k = self.duration / self.timing_t[-1]  # time stretch of the fastest timing
        tau = np.clip(t / k, 0.0, self.timing_t[-1])
        tt, sd, s = self.timing_t, self.timing_sd, self.s
        i = np.clip(np.searchsorted(tt, tau, side="right") - 1, 0, len(tt) - 2)
        ds = s[i + 1] - s[i]
        u = (sd[i + 1] ** 2 - sd[i] ** 2) / (2.0 * np.where(ds > 0, ds, 1.0))  # s̈ in the cell
        x = tau - tt[i]
        si = np.minimum(s[i] + sd[i] * x + 0.5 * u * x * x, s[i + 1])
        return si, (sd[i] + u * x) / k, u / (k * k)

    def joints_at(self, s) -> np.ndarray:
        """Exact IK on the line at path parameters s, continuing the followed solution."""
        s = np.clip(np.asarray(s, dtype=float), 0.0, 1.0)
        ref = np.stack([np.interp(s, self.s, self.q_deg[:, j]) for j in range(5)], axis=-1)
        p, pitch, roll = self.poses(s)
        sol = self.kin.ik(p, pitch, roll, base_hint_deg=ref[..., 0], collisions=False)
        e = int(self.labels[0]) & 1 if self.labels is not None else 0
        cand = sol.joints_deg[..., [e, e | 2], :]  # same elbow, both sides
        d = np.abs(wrap_deg(cand - ref[..., None, :])).max(axis=-1)
        k = np.argmin(d, axis=-1)
        q = np.take_along_axis(cand, k[..., None, None], axis=-2)[..., 0, :]
        return ref + wrap_deg(q - ref)

    def sample_uniform(self, dt: float):
        """Times 0, dt, …, duration and the joints (deg) there."""
        n = max(1, int(math.ceil(self.duration / dt - 1e-9)))
        t = np.minimum(np.arange(n + 1) * dt, self.duration)
        s, _, _ = self.path_parameter(t)
        return t, self.joints_at(s)


# =========================================================================== following


def _follow(q, start_q, elbow_bit):
    """Follow one elbow's solutions from start_q.  q (n, 4, 5) canonical IK joints.

    Returns (q_followed (n, 5) unwrapped, labels (n,), jump (n-1,) largest joint move per
    interval)."""
    qa, qb = q[:, elbow_bit], q[:, elbow_bit | 2]  # front, back
    d0 = np.abs(wrap_deg(qa[0] - start_q)).max()
    d1 = np.abs(wrap_deg(qb[0] - start_q)).max()
    side0 = 0 if d0 <= d1 else 1
    same_a = np.abs(wrap_deg(np.diff(qa, axis=0))).max(axis=-1)
    same_b = np.abs(wrap_deg(np.diff(qb, axis=0))).max(axis=-1)
    cross_ab = np.abs(wrap_deg(qb[1:] - qa[:-1])).max(axis=-1)
    cross_ba = np.abs(wrap_deg(qa[1:] - qb[:-1])).max(axis=-1)
    flip_a, flip_b = cross_ab < same_a, cross_ba < same_b
    n = len(q)
    side = np.empty(n, dtype=np.int64)
    cur, last = side0, 0
    for i in np.flatnonzero(flip_a | flip_b):  # rare: only where the line passes the axis
        side[last : i + 1] = cur
        if flip_a[i] if cur == 0 else flip_b[i]:
            cur ^= 1
        last = i + 1
    side[last:] = cur
    qc = np.where(side[:, None] == 0, qa, qb)
    steps = wrap_deg(np.diff(qc, axis=0))
    first = start_q + wrap_deg(qc[0] - start_q)
    qf = np.concatenate([first[None], first + np.cumsum(steps, axis=0)])
    return qf, elbow_bit | (side << 1), np.abs(steps).max(axis=-1)


def _start_elbow(sol0, start_q):
    d = np.abs(wrap_deg(sol0 - start_q)).max(axis=-1)
    return int(np.argmin(d)) & 1


# =========================================================================== the planner


def cartesian_line(
    kin: Kinematics,
    start_q_deg,
    goal_position,
    goal_pitch_deg,
    goal_roll_deg=None,
    vmax_deg=None,
    amax_deg=None,
    duration=None,
    profile="quintic",
    timing="uniform",
    step_mm=1.0,
    step_deg=1.0,
    max_samples=20000,
) -> CartesianPlan:
    """Plan a straight tool line from the arm's current joints to a goal pose.

    Raises, before anything moves (paper §3.2): WorkspaceError (a point of the line has no
    solution inside the limits and clear of the table/base/links), BranchError (the arm's own
    solution would leave the joint limits, or would have to jump to another branch, on the
    way), CollisionError (the followed solution hits something), JointRateError (`duration`
    too short for the joint limits, typically near a singularity — carries the slowest safe
    duration and a retimed plan — or the line would take more than MAX_LINE_S).  With
    `duration=None` the shortest duration inside the limits is used.
    """
    if timing not in ("uniform", "adaptive"):
        raise TrajectoryError(f"timing must be 'uniform' or 'adaptive', got {timing!r}")
    if profile not in PROFILES:
        raise TrajectoryError(f"profile must be one of {', '.join(PROFILES)}, got {profile!r}")
    start_q = np.asarray(start_q_deg, dtype=float).reshape(5)
    vmax = np.asarray(vmax_deg if vmax_deg is not None else [np.inf] * 5, dtype=float)
    amax = np.asarray(amax_deg if amax_deg is not None else [np.inf] * 5, dtype=float)
    if not kin.within_limits(start_q):
        raise TrajectoryError(f"the arm is outside its joint limits ({'; '.join(kin.limit_violations(start_q))})")
    pose0 = kin.fk_pose(start_q)
    p0 = pose0.position.copy()
    p1 = np.asarray(goal_position, dtype=float).reshape(3)
    if not np.all(np.isfinite(p1)):
        raise TrajectoryError("goal position must be finite")
    pitch0, roll0 = float(pose0.pitch_deg), float(pose0.roll_deg)
    d_pitch = float(wrap_deg(goal_pitch_deg - pitch0))
    if goal_roll_deg is None:
        d_roll = 0.0
    else:
        # Goal roll joint: the representative inside the roll joint's range nearest to now.
        lo, hi = kin.limits_deg[4]
        target = start_q[4] + float(wrap_deg(goal_roll_deg - roll0))
        options = [target + 360.0 * k for k in (-1, 0, 1) if lo - 1e-9 <= target + 360.0 * k <= hi + 1e-9]
        d_roll = (min(options, key=lambda v: abs(v - start_q[4])) if options else target) - start_q[4]
    goal_text = f"({p1[0]:g}, {p1[1]:g}, {p1[2]:g}) mm pitch {float(goal_pitch_deg):g} deg"
    length = float(np.linalg.norm(p1 - p0))
    extent = max(length, abs(d_pitch), abs(d_roll))
    m = int(
        min(max(16, math.ceil(length / step_mm), math.ceil(max(abs(d_pitch), abs(d_roll)) / step_deg)), max_samples)
    )
    plan = CartesianPlan(
        kin, p0, p1, pitch0, d_pitch, roll0, d_roll, np.linspace(0.0, 1.0, m + 1), np.empty((0, 5)), (), 1.0, profile
    )

    def solve_at(s, hint):
        p, pitch, roll = plan.poses(s)
        # Collisions are checked on the followed solution only (one joint vector per sample).
        return kin.ik(p, pitch, roll, base_hint_deg=hint, collisions=False)

    def where_text(si):
        p, _, _ = plan.poses(si)
        pct = "at the goal" if si >= 1.0 else f"{100 * si:.1f}% of the way"
        return f"{pct} (tool at {p[0]:.1f}, {p[1]:.1f}, {p[2]:.1f} mm)"

    def check_workspace(s, sol):
        none_ok = ~sol.usable.any(axis=-1)
        if none_ok.any():
            i = int(np.flatnonzero(none_ok)[np.argmin(s[none_ok])])
            p, pitch, roll = plan.poses(s[i])
            sub = IKSolutions(
                sol.joints_deg[i], sol.reachable[i], sol.within_limits[i], collision_free=sol.collision_free[i]
            )
            raise WorkspaceError(
                f"straight line to {goal_text} leaves the workspace {where_text(s[i])}: "
                f"{kin.explain(p, pitch, roll, sub)}; use a joint-space move"
            )

    # ---- sample, follow, refine (§3.2.1 and the branch check)
    s = plan.s
    sol = solve_at(s, start_q[0])
    check_workspace(s, sol)
    q_all, usable = sol.joints_deg, sol.usable
    elbow_bit = _start_elbow(q_all[0], start_q)
    min_ds = _MIN_STEP_MM / max(extent, 1e-9)
    for _ in range(_MAX_ROUNDS):
        qf, labels, jump = _follow(q_all, start_q, elbow_bit)
        ds = np.diff(s)
        need = jump > _REFINE_DEG
        # A joint turning back within 1 deg of a limit: resolve its extremum, so a peak just
        # beyond the limit between two samples is seen.
        d = np.diff(qf, axis=0)
        turn = (d[:-1] * d[1:] < 0) & (
            np.minimum(qf[1:-1] - kin.limits_deg[:, 0], kin.limits_deg[:, 1] - qf[1:-1]) < 1.0
        )
        turn = turn.any(axis=-1) & (np.maximum(np.abs(d[:-1]), np.abs(d[1:])).max(axis=-1) > 1e-7)
        need[:-1] |= turn
        need[1:] |= turn
        # ... and one whose extremum lies inside a cell (the slope, second-order at the ends,
        # changes sign across it), e.g. a peak just past the limit in the last cell before a
        # goal that sits on it.
        if len(s) > 2:
            g = np.gradient(qf, s, axis=0, edge_order=2)
            near = (
                np.minimum(
                    np.minimum(qf[:-1], qf[1:]) - kin.limits_deg[:, 0],
                    kin.limits_deg[:, 1] - np.maximum(qf[:-1], qf[1:]),
                )
                < 1.0
            )
            peak = (g[:-1] * g[1:] < 0) & near & (np.maximum(np.abs(g[:-1]), np.abs(g[1:])) * ds[:, None] > 1e-7)
            need |= peak.any(axis=-1)
        need &= ds > 2.0 * min_ds
        if not need.any() or len(s) + int(need.sum()) > _MAX_SAMPLES:
            break
        mids = 0.5 * (s[:-1][need] + s[1:][need])
        new = solve_at(mids, np.interp(mids, s, qf[:, 0]))
        check_workspace(mids, new)
        at = np.flatnonzero(need) + 1
        s = np.insert(s, at, mids)
        q_all = np.insert(q_all, at, new.joints_deg, axis=0)
        usable = np.insert(usable, at, new.usable, axis=0)
    # On the waist axis any base angle works: take the neighbour's, then follow again.
    d_axis = np.hypot(*plan.poses(s)[0][:, :2].T)
    on_axis = np.flatnonzero(d_axis < _AXIS_TOL_MM)
    if on_axis.size:
        hint = qf[np.maximum(on_axis - 1, 0), 0]
        again = solve_at(s[on_axis], hint)
        q_all[on_axis], usable[on_axis] = again.joints_deg, again.usable
        qf, labels, jump = _follow(q_all, start_q, elbow_bit)

    big = np.flatnonzero(jump > _JUMP_DEG)
    if big.size:
        i = int(big[0])
        step = qf[i + 1] - qf[i]
        jumps = ", ".join(f"{ARM_JOINTS[j]} {step[j]:+.1f} deg" for j in range(5) if abs(step[j]) > _JUMP_DEG)
        p_i = plan.poses(s[i])[0]
        why = "a change of IK branch"
        if np.hypot(p_i[0], p_i[1]) < 1.0:
            why += (
                ": the line crosses the waist axis, where pitch and roll (measured from the "
                "direction away from the axis) turn over"
            )
        raise BranchError(
            f"straight line to {goal_text}: the arm's {BRANCHES[labels[i]]} solution cannot follow it "
            f"{where_text(s[i])}: {jumps} in one step ({why}"
            f"{_singularity_note(kin, *plan.poses(s[i])[:2])}); use a joint-space move"
        )
    # The first thing that goes wrong along the way is reported: a collision before the
    # followed solution leaves its limits, or the limit exit.
    inside = kin.within_limits(qf)
    i_out = int(np.flatnonzero(~inside)[0]) if not inside.all() else len(qf)
    clear = kin.clear(qf[:i_out])
    if not clear.all():
        i = int(np.flatnonzero(~clear)[0])
        raise CollisionError(f"straight line to {goal_text} collides {where_text(s[i])}: {kin.collision_report(qf[i])}")
    if i_out < len(qf):
        i = i_out
        goal_ok = [BRANCHES[k] for k in range(4) if usable[-1, k]]
        whole = [BRANCHES[k] for k in range(4) if usable[:, k].all()]
        advice = (
            f"the {'/'.join(whole)} solution covers the whole line: get there with a joint-space move first"
            if whole
            else "no single solution covers it: use a joint-space move"
        )
        raise BranchError(
            f"straight line to {goal_text}: every point is reachable, but not in one IK solution "
            f"(paper 3.2.3): the arm starts {BRANCHES[labels[0]]} and following it "
            f"{'; '.join(kin.limit_violations(qf[i]))} {where_text(s[i])}; "
            f"the goal is reachable as {'/'.join(goal_ok) or 'nothing'}; {advice}"
        )

    plan.s, plan.q_deg, plan.labels = s, qf, labels
    plan.branches = tuple(BRANCHES[k] for k in labels)

    # ---- §3.2.2: joint rates.  With s = σ(τ), τ = t/T:  q̇ T = q'(s) σ'(τ) and
    # q̈ T² = q''(s) σ'(τ)² + q'(s) σ''(τ).
    dq = np.gradient(qf, s, axis=0)
    ddq = np.gradient(dq, s, axis=0)
    tau = _profile_inverse(profile, s)
    _, sig_d, sig_dd = (v[:, 0] for v in scalar_profile(profile, 1.0).evaluate(tau))
    vel_T = np.abs(dq * sig_d[:, None])
    acc_T2 = np.abs(ddq * sig_d[:, None] ** 2 + dq * sig_dd[:, None])
    t_uniform = max(float(np.max(vel_T / vmax)), float(np.sqrt(np.max(acc_T2 / amax))), 1e-3)
    timing_t, timing_sd = _adaptive_timing(s, dq, ddq, vmax, amax)
    t_adaptive = max(float(timing_t[-1]), 1e-3)
    if timing == "adaptive":
        plan.timing_t, plan.timing_sd = timing_t, timing_sd
    t_min = t_uniform if timing == "uniform" else t_adaptive
    if not math.isfinite(t_min) or t_min > MAX_LINE_S:
        i = int(np.argmax(np.max(np.abs(dq) / vmax, axis=1)))
        shown = f"{t_min:.3g} s" if math.isfinite(t_min) else "forever"
        raise JointRateError(
            f"straight line to {goal_text} would take {shown} inside the joint speed and "
            f"acceleration limits (more than {MAX_LINE_S:g} s): the slowest point is "
            f"{where_text(s[i])}{_singularity_note(kin, *plan.poses(s[i])[:2])}; use a joint-space move",
            min_duration_s=t_min if math.isfinite(t_min) else None,
        )
    if duration is None:
        plan.duration = t_min
        return plan
    T = _check_duration(duration)
    if T * (1 + 1e-9) >= t_min:
        plan.duration = T
        return plan
    retimed = replace(plan, duration=t_min)
    if timing == "uniform":
        ratio = np.maximum(vel_T / (vmax * T), acc_T2 / (amax * T * T))
        i, j = np.unravel_index(int(np.argmax(ratio)), ratio.shape)
        if vel_T[i, j] / (vmax[j] * T) >= acc_T2[i, j] / (amax[j] * T * T):
            need = f"{vel_T[i, j] / T:.0f} deg/s (limit {vmax[j]:.0f})"
        else:
            need = f"{acc_T2[i, j] / T**2:.0f} deg/s² (limit {amax[j]:.0f})"
        p_i, pitch_i, _ = plan.poses(s[i])
        offer = (
            f"the slowest safe time scaling takes {t_uniform:.2f} s (use --duration "
            f"{math.ceil(t_uniform * 100) / 100:.2f}); slowing down only where needed takes "
            f"{t_adaptive:.2f} s (--timing adaptive)"
        )
        head = f"{ARM_JOINTS[j]} would need {need} {100 * s[i]:.0f}% of the way{_singularity_note(kin, p_i, pitch_i)}"
    else:
        i = int(np.argmax(np.max(np.abs(dq) / vmax, axis=1)))
        offer = (
            f"the fastest safe timing takes {t_adaptive:.2f} s (use --duration {math.ceil(t_adaptive * 100) / 100:.2f})"
        )
        head = f"too short for the joint limits{_singularity_note(kin, *plan.poses(s[i])[:2])}"
    raise JointRateError(
        f"straight line to {goal_text} in {T:g} s: {head}; {offer}", min_duration_s=t_min, retimed=retimed
    )


def _profile_inverse(profile, s):
    """τ with σ(τ) = s for the monotonic rest-to-rest profile σ (table inversion)."""
    tau_tab = np.linspace(0.0, 1.0, 8193)
    sig = np.clip(scalar_profile(profile, 1.0).evaluate(tau_tab)[0][:, 0], 0.0, 1.0)
    sig = np.maximum.accumulate(sig)
    return np.interp(s, sig, tau_tab)


def _adaptive_timing(s, dq, ddq, vmax, amax):
    """Time and path speed ṡ at each sample for the fastest timing inside the joint limits.

    Path speed x = ṡ² is capped by every joint's speed (q'² x ≤ vmax²) and by half its
    acceleration budget for the curvature term (|q''| x ≤ amax/2); the other half bounds the
    path acceleration (|q'| |s̈| ≤ amax/2).  A forward pass limits speeding up, a backward
    pass slowing down (both as closed-form running minima, no Python loop); the line starts
    and ends at rest.  s̈ is constant in each cell, so s(t) is piecewise quadratic.
    """
    tiny = 1e-12
    with np.errstate(divide="ignore", invalid="ignore"):
        x_lim = np.min(
            np.minimum(vmax**2 / np.maximum(dq**2, tiny), 0.5 * amax / np.maximum(np.abs(ddq), tiny)), axis=1
        )
        u_max = np.min(0.5 * amax / np.maximum(np.abs(dq), tiny), axis=1)
    x_lim = np.minimum(x_lim, 1e12)
    u_max = np.minimum(u_max, 1e6)
    x_lim[0] = x_lim[-1] = 0.0
    ds = np.diff(s)
    # forward: x[i+1] = min(x_lim[i+1], x[i] + 2 u[i] ds[i])  <=>  x = C + cummin(x_lim - C)
    C = np.concatenate([[0.0], np.cumsum(2.0 * u_max[:-1] * ds)])
    x = C + np.minimum.accumulate(x_lim - C)
    # backward: x[i] = min(x[i], x[i+1] + 2 u[i+1] ds[i])
    D = np.concatenate([np.cumsum((2.0 * u_max[1:] * ds)[::-1])[::-1], [0.0]])
    x = D + np.minimum.accumulate((x - D)[::-1])[::-1]
    sd = np.sqrt(np.maximum(x, 0.0))
    with np.errstate(divide="ignore"):
        dt = 2.0 * ds / (sd[:-1] + sd[1:])
    return np.concatenate([[0.0], np.cumsum(dt)]), sd


def _singularity_note(kin: Kinematics, p, pitch):
    """Text naming the singularity close to pose (p, pitch), if any."""
    g = kin.geometry
    d = float(np.hypot(p[0], p[1]))
    psi = math.radians(float(pitch))
    r4 = d - g.d5 * math.cos(psi)
    z4 = p[2] - g.d1 - g.d5 * math.sin(psi)
    s = math.hypot(r4, z4)
    notes = []
    if d < 0.1 * (g.a2 + g.a3):
        notes.append(f"{d:.1f} mm from the waist axis")
    if s > 0.97 * (g.a2 + g.a3):
        notes.append(f"arm {100 * s / (g.a2 + g.a3):.1f}% stretched")
    return f", near a singularity ({', '.join(notes)})" if notes else ""


__all__ = ["MAX_LINE_S", "CartesianPlan", "cartesian_line"]
