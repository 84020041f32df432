"""Time profiles of one segment per joint (vectorised over joints) and piecewise
trajectories: `cubic` (eq. 3.7–3.9, end velocities), `quintic` (eq. 3.10, end velocities and
accelerations), `lspb` (eq. 3.11–3.28, rest to rest, feasibility eq. 3.27 enforced),
`min_duration` (shortest rest-to-rest time inside per-joint limits), `Trajectory`.

Corrections to the paper's LSPB text: eq. 3.21 means q(t_f/2) = (q0 + qf)/2 (the midpoint),
not q(t_f); the last line of eq. 3.28 is qf - a t_f²/2 + a t_f t - a t²/2 (the printed
"- a t²" does not end at qf with zero speed).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .errors import LspbInfeasible, TrajectoryError

PROFILES = ("cubic", "quintic", "lspb")

# Peak |q̇| and |q̈| of a rest-to-rest segment of length Δ and duration T, in units of Δ/T
# and Δ/T²: cubic 3/2 and 6; quintic 15/8 and 10/√3.  (LSPB is solved exactly below.)
_PEAK = {"cubic": (1.5, 6.0), "quintic": (1.875, 10.0 / math.sqrt(3.0))}

_DENSE_PER_SEGMENT = 64  # samples per segment when measuring peak rates of a path


class Segment:
    """One piece of a trajectory for n joints: q, q̇, q̈ at local time τ ∈ [0, duration]."""

    duration: float

    def evaluate(self, tau):
        raise NotImplementedError


@dataclass
class PolySegment(Segment):
    """q_j(τ) = Σ_k coeffs[j, k] τ^k."""

    coeffs: np.ndarray  # (n, order + 1), lowest power first
    duration: float

    def evaluate(self, tau):
        tau = np.asarray(tau, dtype=float)[..., None]  # (m, 1)
        c = self.coeffs
        k = np.arange(c.shape[1], dtype=float)
        c1 = (c * k)[:, 1:]  # coefficients of q̇
        c2 = (c1 * k[:-1])[:, 1:]  # coefficients of q̈
        return _horner(c, tau), _horner(c1, tau), _horner(c2, tau)


def _horner(c, tau):
    out = np.zeros(tau.shape[:-1] + (c.shape[0],))
    for k in range(c.shape[1] - 1, -1, -1):
        out = out * tau + c[:, k]
    return out


def _as_vec(x, n=None):
    a = np.atleast_1d(np.asarray(x, dtype=float))
    if n is not None and a.shape != (n,):
        a = np.broadcast_to(a, (n,)).astype(float)
    return a


def _check_duration(T):
    if not (isinstance(T, (int, float, np.floating)) and math.isfinite(T) and T > 0):
        raise TrajectoryError(f"duration must be a positive number of seconds, got {T!r}")
    return float(T)


def cubic(q0, qf, duration, v0=0.0, vf=0.0) -> PolySegment:
    """Cubic through q0 → qf in `duration` s with end velocities v0, vf (eq. 3.7–3.9)."""
    T = _check_duration(duration)
    q0 = _as_vec(q0)
    n = q0.size
    qf, v0, vf = _as_vec(qf, n), _as_vec(v0, n), _as_vec(vf, n)
    dq = qf - q0
    a2 = (3.0 * dq - (2.0 * v0 + vf) * T) / T**2
    a3 = (-2.0 * dq + (v0 + vf) * T) / T**3
    return PolySegment(np.stack([q0, v0, a2, a3], axis=1), T)


def quintic(q0, qf, duration, v0=0.0, vf=0.0, a0=0.0, af=0.0) -> PolySegment:
    """Quintic q0 → qf in `duration` s with end velocities and accelerations (eq. 3.10)."""
    T = _check_duration(duration)
    q0 = _as_vec(q0)
    n = q0.size
    qf, v0, vf, a0, af = (_as_vec(v, n) for v in (qf, v0, vf, a0, af))
    dq = qf - q0
    # Closed form of the 6×6 boundary system (solved symbolically once).
    c3 = (20 * dq - (8 * vf + 12 * v0) * T - (3 * a0 - af) * T**2) / (2 * T**3)
    c4 = (-30 * dq + (14 * vf + 16 * v0) * T + (3 * a0 - 2 * af) * T**2) / (2 * T**4)
    c5 = (12 * dq - 6 * (vf + v0) * T - (a0 - af) * T**2) / (2 * T**5)
    return PolySegment(np.stack([q0, v0, a0 / 2.0, c3, c4, c5], axis=1), T)


@dataclass
class LspbSegment(Segment):
    """Linear segment with parabolic blends, rest to rest (eq. 3.28), one speed per joint."""

    q0: np.ndarray
    qf: np.ndarray
    duration: float
    speed: np.ndarray  # |V| per joint (0 for joints that do not move)
    blend: np.ndarray  # t_b per joint
    accel: np.ndarray  # |α| = V / t_b per joint

    def evaluate(self, tau):
        tau = np.clip(np.asarray(tau, dtype=float)[..., None], 0.0, self.duration)
        T = self.duration
        sgn = np.sign(self.qf - self.q0)
        V, tb, a = self.speed * sgn, self.blend, self.accel * sgn
        q0, qf = self.q0, self.qf
        first = tau <= tb
        last = tau > T - tb
        q = np.where(
            first,
            q0 + 0.5 * a * tau**2,
            np.where(last, qf - 0.5 * a * (T - tau) ** 2, 0.5 * (q0 + qf - V * T) + V * tau),
        )
        qd = np.where(first, a * tau, np.where(last, a * (T - tau), V))
        qdd = np.where(first, a, np.where(last, -a, 0.0)) * np.ones_like(tau)
        return q, qd, qdd


def lspb(q0, qf, duration, speed) -> LspbSegment:
    """LSPB q0 → qf in `duration` s at cruise speed |V| = speed (eq. 3.25–3.28).

    Feasible only if |Δ|/T < |V| ≤ 2|Δ|/T (eq. 3.27); otherwise LspbInfeasible says which
    joint and the admissible speed interval.  Joints with Δ = 0 stay put.
    """
    T = _check_duration(duration)
    q0 = _as_vec(q0)
    n = q0.size
    qf, V = _as_vec(qf, n), np.abs(_as_vec(speed, n))
    dist = np.abs(qf - q0)
    moving = dist > 0
    lo, hi = dist / T, 2.0 * dist / T
    bad = moving & ~((V > lo) & (V <= hi * (1 + 1e-12)))
    if np.any(bad):
        j = int(np.flatnonzero(bad)[0])
        raise LspbInfeasible(
            f"LSPB infeasible for joint {j}: speed {V[j]:g} must satisfy {lo[j]:g} < V <= {hi[j]:g} "
            f"to cover {dist[j]:g} in {T:g} s (paper eq. 3.27)"
        )
    Vm = np.where(moving, V, 0.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        tb = np.where(moving, (Vm * T - dist) / np.where(moving, Vm, 1.0), 0.0)  # eq. 3.25
        tb = np.minimum(tb, T / 2.0)
        acc = np.where(moving, Vm / np.where(tb > 0, tb, 1.0), 0.0)
    return LspbSegment(q0, qf, T, Vm, tb, acc)


def min_duration(delta, vmax, amax, profile="quintic") -> float:
    """Shortest rest-to-rest duration moving every joint by |delta| within its limits."""
    if profile not in PROFILES:
        raise TrajectoryError(f"profile must be one of {', '.join(PROFILES)}, got {profile!r}")
    d = np.abs(np.asarray(delta, dtype=float))
    v, a = np.asarray(vmax, dtype=float), np.asarray(amax, dtype=float)
    if profile == "lspb":
        # Trapezoid at full speed, or a triangle (t_b = T/2) when the speed is never reached.
        t = np.where(d > v * v / a, d / v + v / a, 2.0 * np.sqrt(d / a))
    else:
        kv, ka = _PEAK[profile]
        t = np.maximum(kv * d / v, np.sqrt(ka * d / a))
    return float(np.max(t)) if t.size else 0.0


def _lspb_speed_for(delta, T, amax):
    """Cruise speed for each joint so all finish together in T with |q̈| ≤ amax (if possible)."""
    d = np.abs(delta)
    disc = np.maximum(amax * amax * T * T - 4.0 * amax * d, 0.0)
    return (amax * T - np.sqrt(disc)) / 2.0  # between d/T and 2d/T


@dataclass
class Trajectory:
    """A piecewise trajectory for the joints `names` (degrees, or mm for the gripper)."""

    names: tuple
    segments: list
    profile: str = "quintic"
    starts: np.ndarray = field(init=False)

    def __post_init__(self):
        self.starts = np.concatenate([[0.0], np.cumsum([s.duration for s in self.segments])])

    @property
    def duration(self) -> float:
        return float(self.starts[-1])

    @property
    def waypoints_time(self) -> np.ndarray:
        return self.starts.copy()

    def sample(self, t):
        """(q, q̇, q̈) at times t (m,) -> three (m, n) arrays; clamps outside [0, duration]."""
        t = np.clip(np.atleast_1d(np.asarray(t, dtype=float)), 0.0, self.duration)
        idx = np.clip(np.searchsorted(self.starts, t, side="right") - 1, 0, len(self.segments) - 1)
        n = len(self.names)
        q, qd, qdd = (np.empty((t.size, n)) for _ in range(3))
        for k in np.unique(idx):
            m = idx == k
            q[m], qd[m], qdd[m] = self.segments[k].evaluate(t[m] - self.starts[k])
        return q, qd, qdd

    def sample_uniform(self, dt: float):
        """Times 0, dt, 2dt, … and the final time; with q, q̇, q̈ there."""
        n = max(1, int(math.ceil(self.duration / dt - 1e-9)))
        t = np.minimum(np.arange(n + 1) * dt, self.duration)
        return (t,) + self.sample(t)

    def peak_rates(self):
        """Largest |q̇| and |q̈| per joint, from dense sampling of every segment."""
        ts = [
            s0 + np.linspace(0.0, seg.duration, _DENSE_PER_SEGMENT + 1)
            for s0, seg in zip(self.starts[:-1], self.segments)
        ]
        _, qd, qdd = self.sample(np.concatenate(ts))
        return np.abs(qd).max(axis=0), np.abs(qdd).max(axis=0)


def scalar_profile(profile, T):
    """The rest-to-rest profile 0 -> 1 in T seconds (one "joint")."""
    if profile == "lspb":
        return lspb([0.0], [1.0], T, [1.5 / T])  # t_b = T/3
    if profile == "cubic":
        return cubic([0.0], [1.0], T)
    return quintic([0.0], [1.0], T)
