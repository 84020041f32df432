"""Rest-to-rest joint paths through waypoints: via velocities by the usual heuristic (mean
of the neighbouring slopes, zero where the motion reverses), segment times from the
per-joint speed / acceleration limits, then one uniform time scaling so no joint exceeds
them."""

from __future__ import annotations

import numpy as np

from ..kinematics import ARM_JOINTS
from .errors import TrajectoryError
from .profiles import PROFILES, Trajectory, _lspb_speed_for, cubic, lspb, min_duration, quintic


def _via_velocities(points, times):
    """Heuristic via velocities: mean of neighbouring slopes, 0 where a joint reverses or rests."""
    slopes = np.diff(points, axis=0) / np.diff(times)[:, None]
    v = np.zeros_like(points)
    left, right = slopes[:-1], slopes[1:]
    same = np.sign(left) * np.sign(right) > 0
    v[1:-1] = np.where(same, 0.5 * (left + right), 0.0)
    return v


def _build(points, durations, profile, amax):
    times = np.concatenate([[0.0], np.cumsum(durations)])
    segs = []
    if profile == "lspb":
        # Rest at each via (LSPB is rest to rest), every joint synchronised to the segment.
        for k, T in enumerate(durations):
            q0, qf = points[k], points[k + 1]
            V = _lspb_speed_for(qf - q0, T, amax)
            d = np.abs(qf - q0)
            segs.append(lspb(q0, qf, T, np.clip(V, d / T * (1 + 1e-9), 2.0 * d / T)))
        return segs
    v = _via_velocities(points, times)
    for k, T in enumerate(durations):
        if profile == "cubic":
            segs.append(cubic(points[k], points[k + 1], T, v[k], v[k + 1]))
        else:
            segs.append(quintic(points[k], points[k + 1], T, v[k], v[k + 1]))
    return segs


def joint_path(points, vmax, amax, profile="quintic", times=None, names=ARM_JOINTS, min_segment_s=0.05) -> Trajectory:
    """A rest-to-rest path through waypoints `points` (m, n) within per-joint limits.

    `times` (m,), optional: waypoint times from 0; the path is slowed down uniformly if those
    times would break a limit (never sped up).  Without times each segment gets the shortest
    duration its largest joint move allows, then the whole path is scaled once so the via
    velocities do not push a joint past its limits either.
    """
    if profile not in PROFILES:
        raise TrajectoryError(f"profile must be one of {', '.join(PROFILES)}, got {profile!r}")
    P = np.asarray(points, dtype=float)
    if P.ndim != 2 or P.shape[0] < 2 or P.shape[1] != len(names):
        raise TrajectoryError(f"a path needs at least 2 points of {len(names)} values, got shape {P.shape}")
    if not np.all(np.isfinite(P)):
        raise TrajectoryError("path points must be finite numbers")
    vmax = np.broadcast_to(np.asarray(vmax, dtype=float), (P.shape[1],))
    amax = np.broadcast_to(np.asarray(amax, dtype=float), (P.shape[1],))
    if times is not None:
        tt = np.asarray(times, dtype=float)
        if tt.shape != (P.shape[0],) or tt[0] != 0.0 or np.any(np.diff(tt) <= 0):
            raise TrajectoryError("waypoint times must start at 0 and increase strictly, one per point")
        durations = np.diff(tt)
    else:
        durations = np.array(
            [max(min_duration(P[k + 1] - P[k], vmax, amax, profile), min_segment_s) for k in range(P.shape[0] - 1)]
        )
    if profile == "lspb":
        # Each segment needs aT² ≥ 4Δ to be reachable with the limited acceleration.
        need = np.array([min_duration(P[k + 1] - P[k], vmax, amax, "lspb") for k in range(len(durations))])
        durations = np.maximum(durations, need)
    traj = Trajectory(tuple(names), _build(P, durations, profile, amax), profile)
    vpk, apk = traj.peak_rates()
    scale = max(1.0, float(np.max(vpk / vmax)), float(np.sqrt(np.max(apk / amax))))
    if scale > 1.0 + 1e-9:
        # Uniform time scaling: via velocities scale as 1/k and accelerations as 1/k².
        traj = Trajectory(tuple(names), _build(P, durations * scale * (1 + 1e-9), profile, amax), profile)
    return traj
