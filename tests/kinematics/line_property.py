"""Shared by the straight-line property tests: random Cartesian lines (seeded) planned with
both timings and checked on the streamed setpoints, and an independent check of the
refusals.

Two things here do not use the planner's code:

* `solution_labels`: which of the closed-form IK solutions (BRANCHES order) each setpoint
  *is* — the configuration label — found by solving the setpoint's own pose again and
  matching joints; a line must be one solution from start to end.
* `follow_numerically`: the arm's own solution continued along the line by Newton's method
  on the forward kinematics alone (numerical Jacobian, small steps halved where Newton
  struggles).  Where it leaves the joint limits, hits something or cannot continue, the
  line cannot be run from that start; a refusal is correct when this follower fails in the
  way and at the place the refusal names.  It is itself checked against planned lines.
"""

import re

import numpy as np

from edarm.kinematics import ARM_JOINTS, BRANCHES, pitch_roll, wrap_deg
from edarm.trajectory import PathError, cartesian_line, sample_plan, setpoint_rates

DT = 0.02  # the CLI's default 50 Hz
SINGULAR_DEG = 1e-6  # a joint this close to a branch boundary belongs to both labels


def random_lines(kin, n, seed):
    """n (q_start, goal_position, goal_pitch, goal_roll): half near the start (joint
    perturbations of ~30 deg), half anywhere in the joint limits; starts clear of obstacles."""
    rng = np.random.default_rng(seed)
    lo, hi = kin.limits_deg[:, 0], kin.limits_deg[:, 1]
    out = []
    while len(out) < n:
        q0 = rng.uniform(lo, hi)
        if not kin.clear(q0):
            continue
        if len(out) % 2:
            q1 = rng.uniform(lo, hi)
        else:
            q1 = np.clip(q0 + rng.normal(0.0, 30.0, 5), lo, hi)
        pose = kin.fk_pose(q1)
        out.append((q0, pose.position.copy(), float(pose.pitch_deg), float(pose.roll_deg)))
    return out


def solution_labels(kin, q):
    """(m, 4) bool: setpoint i is IK solution k of its own pose (joints equal mod 360 within
    1e-6 deg; at a singularity two solutions coincide and both labels apply)."""
    pose = kin.fk_pose(q)
    sol = kin.ik(pose.position, pose.pitch_deg, pose.roll_deg, base_hint_deg=q[:, 0], collisions=False)
    d = np.abs(wrap_deg(sol.joints_deg - q[:, None, :])).max(axis=-1)
    return sol.reachable & (d < SINGULAR_DEG)


def check_lines(kin, limits, lines, timing, record=None):
    """Plan and sample every line; returns (planned, refusals by kind).  Fails on anything
    other than a documented refusal, on any setpoint outside the limits, and on a line
    that is not one IK solution all the way.  `record` (list): gets (index, exc) per
    refusal and (index, plan) per planned line."""
    vmax, amax = limits
    planned, refused = 0, {}
    for index, (q0, p1, pitch, roll) in enumerate(lines):
        try:
            line = cartesian_line(kin, q0, p1, pitch, roll, vmax, amax, timing=timing)
            plan = sample_plan(line, DT, vmax=vmax, amax=amax)
        except PathError as exc:  # the documented refusals (all PathError subclasses)
            refused[exc.kind] = refused.get(exc.kind, 0) + 1
            if record is not None:
                record.append((index, exc))
            continue
        planned += 1
        if record is not None:
            record.append((index, plan))
        q = plan.q
        v, a = setpoint_rates(q, DT)
        assert np.all(v <= vmax * (1 + 1e-9)), (q0, p1, pitch, roll, v / vmax)
        assert np.all(a <= amax * (1 + 1e-9)), (q0, p1, pitch, roll, a / amax)
        assert np.allclose(plan.t, np.arange(len(plan.t)) * DT)
        # One configuration all the way: some label fits every setpoint, and it is the
        # branch the planner says it follows.
        labels = solution_labels(kin, q)
        assert labels.any(axis=1).all(), ("a setpoint is no IK solution of its own pose", q0, p1, pitch, roll)
        common = labels.all(axis=0)
        assert common.any(), ("branch change mid-line", q0, p1, pitch, roll, labels.argmax(axis=1))
        assert common[BRANCHES.index(line.branch)], (line.branch, common)
        assert kin.within_limits(q).all() and kin.clear(q).all()
        # Still the straight line, ending at the goal.
        pos = kin.fk(q)[:, :3, 3]
        p0 = pos[0]
        d = p1 - p0
        rel = pos - p0
        if d @ d > 1e-12:
            off = np.linalg.norm(rel - np.outer(rel @ d / (d @ d), d), axis=1)
            assert off.max() < 1e-6
        assert np.linalg.norm(pos[-1] - p1) < 1e-6
    return planned, refused


# =========================================================================== independent follower


def line_targets(kin, q0, p1, goal_pitch, goal_roll):
    """The line as the planner defines it (docs/kinematics.md): position linear, pitch and
    roll linear in the angle-wrapped difference (the roll to the goal's representative in the
    roll range nearest to the start).  Returns f(s) -> (position, pitch, roll)."""
    pose0 = kin.fk_pose(q0)
    p0, pitch0, roll0 = pose0.position.copy(), float(pose0.pitch_deg), float(pose0.roll_deg)
    d_pitch = float(wrap_deg(goal_pitch - pitch0))
    lo, hi = kin.limits_deg[4]
    target = q0[4] + float(wrap_deg(goal_roll - roll0))
    options = [target + 360.0 * k for k in (-1, 0, 1) if lo - 1e-9 <= target + 360.0 * k <= hi + 1e-9]
    d_roll = (min(options, key=lambda v: abs(v - q0[4])) if options else target) - q0[4]
    p1 = np.asarray(p1, dtype=float)

    def at(s):
        return p0 + s * (p1 - p0), pitch0 + s * d_pitch, roll0 + s * d_roll

    extent = max(float(np.linalg.norm(p1 - p0)), abs(d_pitch), abs(d_roll))
    return at, extent


def _residual(kin, q, target):
    """Task error (x, y, z mm, pitch, roll deg) of joint vectors q (..., 5) against target."""
    T = kin.fk(q)
    pitch, roll = pitch_roll(T, base_ref_deg=q[..., 0])
    p, tp, tr = target
    return np.concatenate([T[..., :3, 3] - p, wrap_deg(pitch - tp)[..., None], wrap_deg(roll - tr)[..., None]], axis=-1)


def _newton(kin, q, target, iters=12, tol=1e-7):
    """Newton on the 5 task coordinates from q (central-difference Jacobian); (q, converged)."""
    h = 1e-5
    probes = np.empty((11, 5))
    for _ in range(iters):
        probes[0] = q
        probes[1:6] = q + h * np.eye(5)
        probes[6:] = q - h * np.eye(5)
        r = _residual(kin, probes, target)
        if np.abs(r[0]).max() < tol:
            return q, True
        J = (r[1:6] - r[6:11]).T / (2 * h)
        try:
            dq = np.linalg.solve(J, -r[0])
        except np.linalg.LinAlgError:
            dq = np.linalg.lstsq(J, -r[0], rcond=1e-12)[0]
        n = np.abs(dq).max()
        if n > 5.0:
            dq *= 5.0 / n
        q = q + dq
    return q, bool(np.abs(_residual(kin, q[None], target)[0]).max() < tol)


def follow_numerically(kin, q0, p1, goal_pitch, goal_roll, step=2.0, max_joint_step=5.0, min_ds=1e-7, dense_near=None):
    """Continue the arm's solution from q0 along the line.  Returns (status, s, q_path):
    status "ok" (reached the goal), "limits" / "collision" (first path point outside the
    joint limits / hitting something, at s, located by bisection), "stuck" (no continuation
    at s: a singularity the task cannot pass, e.g. pitch and roll turning over on the waist
    axis).  Steps of `step` mm (or deg), halved where Newton fails or a joint would move more
    than `max_joint_step` deg; each step starts from a linear prediction.  A step with a joint
    within 0.5 deg of a limit, or with the tool within 5 mm of `dense_near` (a position), is
    checked at 16 points inside it too: a joint can peak past its limit between two steps."""
    at, extent = line_targets(kin, q0, p1, goal_pitch, goal_roll)
    lo_lim, hi_lim = kin.limits_deg[:, 0], kin.limits_deg[:, 1]
    q = np.asarray(q0, dtype=float).copy()
    path = [q]
    s, ds0 = 0.0, step / max(extent, 1e-9)
    ds = ds0
    velocity = np.zeros(5)  # dq/ds of the last step

    def fault(qq):  # limits to 1e-6 deg: Newton's own accuracy (a goal may sit on a limit)
        inside = np.all((qq >= lo_lim - 1e-6) & (qq <= hi_lim + 1e-6))
        return "limits" if not inside else "collision" if not kin.clear(qq) else None

    while s < 1.0:
        s_next = min(1.0, s + ds)
        qn, ok = _newton(kin, q + velocity * (s_next - s), at(s_next))
        if not ok or np.abs(qn - q).max() > max_joint_step:
            ds *= 0.5
            if ds < min_ds:
                return "stuck", s, np.array(path)
            continue
        near_limit = np.minimum(np.minimum(q, qn) - lo_lim, hi_lim - np.maximum(q, qn)).min() < 0.5
        near_place = (
            dense_near is not None
            and min(np.linalg.norm(at(s)[0] - dense_near), np.linalg.norm(at(s_next)[0] - dense_near)) < 5.0
        )
        checks = [(s_next, qn)]
        if near_limit or near_place:
            checks, qs = [], q
            for sub in s + (s_next - s) * np.arange(1, 17) / 16:
                qs, ok = _newton(kin, qs + velocity * (s_next - s) / 16, at(sub))
                checks.append((sub, qs))
        prev_s, prev_q = s, q
        for sub, qs in checks:
            bad = fault(qs)
            if bad:
                lo_s, hi_s, q_lo, q_hi = prev_s, sub, prev_q, qs  # bisect to the first bad point
                for _ in range(12):
                    mid = 0.5 * (lo_s + hi_s)
                    qm, ok = _newton(kin, q_lo + velocity * (mid - lo_s), at(mid))
                    if ok and fault(qm) != bad:
                        lo_s, q_lo = mid, qm
                    else:
                        hi_s, q_hi = mid, qm
                path.append(q_hi)
                return bad, hi_s, np.array(path)
            prev_s, prev_q = sub, qs
        velocity = (qn - q) / (s_next - s)
        s, q = s_next, qn
        path.append(q)
        ds = min(ds0, 2.0 * ds)
    return "ok", 1.0, np.array(path)


def _path_parameters(kin, path, at):
    """s of each follower point: the tool's fraction of the way (by position, else angle)."""
    p0, pitch0, roll0 = at(0.0)
    p1, pitch1, roll1 = at(1.0)
    T = kin.fk(path)
    d = p1 - p0
    if d @ d > 1e-12:
        return np.clip((T[:, :3, 3] - p0) @ d / (d @ d), 0.0, 1.0)
    pitch, roll = pitch_roll(T, base_ref_deg=path[:, 0])
    if abs(pitch1 - pitch0) >= abs(roll1 - roll0):
        return np.clip(wrap_deg(pitch - pitch0) / (pitch1 - pitch0), 0.0, 1.0)
    return np.clip(np.unwrap(np.radians(roll - roll0)) * 180 / np.pi / (roll1 - roll0), 0.0, 1.0)


_WHERE = re.compile(r"(\d+(?:\.\d+)?)% of the way")


def reported_place(exc):
    """Fraction of the way the refusal names (None: it names no place, or 'at the goal' -> 1)."""
    m = _WHERE.search(str(exc))
    if m:
        return float(m.group(1)) / 100.0
    return 1.0 if "at the goal" in str(exc) else None


def verify_refusal(kin, line, exc, limits, timing):
    """Assert that a refusal is correct, by the independent follower.  Returns the follower's
    status.  Place tolerances: the message rounds to 0.1 %, the planner samples every 1 mm
    (refined near trouble), the follower every 0.5 mm."""
    q0, p1, pitch, roll = line
    text = str(exc)
    if " s in (tool at " in text:
        return _verify_setpoint_refusal(kin, line, exc)
    status, s_fail, path = follow_numerically(kin, q0, p1, pitch, roll)
    where = reported_place(exc)
    at, extent = line_targets(kin, q0, p1, pitch, roll)
    tol = 0.0015 + 1.5 / max(extent, 1.0)  # 0.1 % rounding + the planner's 1 mm grid
    if exc.kind == "workspace":
        # some point has no usable solution at all: the arm's own one fails there or earlier
        assert status != "ok" and s_fail <= where + tol, (status, s_fail, where, text)
    elif exc.kind == "branch" and "not in one IK solution" in text:
        assert status == "limits" and abs(s_fail - where) <= tol, (status, s_fail, where, text)
        named = re.findall(r"(base|shoulder|elbow|wrist_pitch|wrist_roll) -?\d", text.split("following it")[1])
        lo, hi = kin.limits_deg[:, 0], kin.limits_deg[:, 1]
        out = [ARM_JOINTS[j] for j in range(5) if not lo[j] - 1e-9 <= path[-1][j] <= hi[j] + 1e-9]
        assert set(out) & set(named), (out, named, text)
    elif exc.kind == "branch":  # a jump at the finest step: the follower cannot pass either
        assert status in ("stuck", "limits") and abs(s_fail - where) <= tol, (status, s_fail, where, text)
    elif exc.kind == "collision":
        assert status == "collision" and abs(s_fail - where) <= tol, (status, s_fail, where, text)
    elif exc.kind == "joint-rate":
        # longer than MAX_LINE_S: the follower passes, but only slowly
        from edarm.trajectory.cartesian import MAX_LINE_S

        assert status == "ok", (status, s_fail, text)
        vmax = limits[0]
        status, _, path = follow_numerically(kin, q0, p1, pitch, roll, step=1.0, max_joint_step=1.0)
        sv = _path_parameters(kin, path, at)
        rate = np.abs(np.diff(path, axis=0)) / np.maximum(np.diff(sv), 1e-15)[:, None]  # |q'(s)|
        if timing == "uniform":
            # uniform timing: one rest-to-rest quintic over the line, T >= max |q'| σ'(τ(s)) / vmax
            tau = np.linspace(0.0, 1.0, 20001)
            sigma = 10 * tau**3 - 15 * tau**4 + 6 * tau**5
            mid = 0.5 * (sv[1:] + sv[:-1])
            t_mid = np.interp(mid, sigma, tau)
            need = float(np.max(rate * (30 * t_mid**2 * (1 - t_mid) ** 2)[:, None] / vmax))
        else:
            # any timing needs at least the time at full joint speed: Σ max_j |Δq_j| / vmax_j
            need = float(np.sum(np.max(np.abs(np.diff(path, axis=0)) / vmax, axis=1)))
        assert need > 0.9 * MAX_LINE_S, (need, text)
    else:
        raise AssertionError(f"undocumented refusal kind {exc.kind!r}: {text}")
    return status


_TOOL_AT = re.compile(r"tool at (-?[\d.]+), (-?[\d.]+), (-?[\d.]+) mm")


def _verify_setpoint_refusal(kin, line, exc):
    """A refusal by the streamed-setpoint check (named by time and tool position, not % of
    the way): the line, followed finely near that position, leaves the limits (naming the
    same joint) or collides there."""
    q0, p1, pitch, roll = line
    text = str(exc)
    place = np.array([float(v) for v in _TOOL_AT.search(text).groups()])
    status, _, path = follow_numerically(kin, q0, p1, pitch, roll, dense_near=place)
    tool = kin.fk(path[-1])[:3, 3]
    want = "limits" if exc.kind == "branch" else "collision"
    assert status == want and np.linalg.norm(tool - place) < 5.0, (status, tool, place, text)
    if want == "limits":
        lo, hi = kin.limits_deg[:, 0], kin.limits_deg[:, 1]
        out = [ARM_JOINTS[j] for j in range(5) if not lo[j] - 1e-9 <= path[-1][j] <= hi[j] + 1e-9]
        assert any(name in text for name in out), (out, text)
    return status


def verify_planned(kin, line, plan):
    """The follower on a planned line: it must reach the goal in the same joints."""
    q0, p1, pitch, roll = line
    status, _, path = follow_numerically(kin, q0, p1, pitch, roll)
    assert status == "ok", (status, line)
    assert np.abs(path[-1] - plan.q[-1]).max() < 1e-4, (path[-1], plan.q[-1])


def refusal_classes(records):
    """Counts of refusals by kind and, for branch refusals, by cause."""
    out = {}
    for _, item in records:
        if isinstance(item, PathError):
            key = item.kind
            if " s in (tool at " in str(item):
                key += ": a setpoint"  # found by the streamed-setpoint check
            elif key == "branch":
                key += ": leaves the limits" if "not in one IK solution" in str(item) else ": jump"
            out[key] = out.get(key, 0) + 1
    return out


__all__ = [
    "DT",
    "check_lines",
    "follow_numerically",
    "line_targets",
    "random_lines",
    "refusal_classes",
    "reported_place",
    "solution_labels",
    "verify_planned",
    "verify_refusal",
]
