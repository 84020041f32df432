"""7-DoF SCHUNK LWA (Guo, Cheng, Xie; docs/references.md#lwa-algebraic): algebraic inverse kinematics with θ2 as the free parameter.

Frame chain of the paper (Fig. 5), with its garbled lines repaired (docs/robots.md):
  T01 = Rz(θ1) Tz(L1) Ry(90°)   T12 = Rz(θ2) Ry(−90°)   T23 = Rz(θ3) Tz(L2) Ry(90°)
  T34 = Rz(θ4) Ry(−90°)         T45 = Rz(θ5) Tz(L3) Ry(90°)   T56 = Rz(θ6) Ry(−90°)
  T67 = Rz(θ7) Tz(L4)
Since Ry(±90°) = Rz(90°) Rx(±90°) Rz(−90°), this is the standard-DH chain built below
(θ offsets +90° on joint 1 and −90° on joint 7). L1..L4 are not printed in the paper; the
defaults are assumptions close to the LWA's module sizes.

Method: wrist point pA = p − L4·a − L1·z gives θ4 from |pA|² = L2² + 2L2L3C4 + L3² (eq. 4);
θ2 is held at its current value when that is solvable, otherwise moved to the nearest end
of the solvable interval, which is closed form here (see `theta2_interval`); then θ3 from
eq. 5, θ1 from the linear pair in (C1, S1) (eqs. 7-8, rederived), and θ5..θ7 from the
remaining rotation Rz(θ5) Ry(−θ6) Rz(θ7 − 90°). Table 2's singular cases are handled by
keeping the joint nearer the base at its current value and giving the motion to the next
collinear joint (the paper's allocation rule).

Two implementations of the same formulas: this numpy/float code, and native/lwa.c (compiled
at first use, see edarm.robots.native), which the solver uses by default (`backend`); tests
hold them to the same solutions.
"""

from __future__ import annotations

import dataclasses
import math
import threading

import numpy as np

from . import native
from .chain import DHLink, IKResult, SerialChain, evaluate_solutions, wrap_angle

DEG = math.pi / 180.0
# Table 1 ranges (degrees).
JOINT_LIMITS_DEG = ((-180, 180), (-120, 120), (-180, 180), (-140, 140), (-180, 180), (-160, 160), (-180, 180))
SINGULAR_EPS = 1e-9  # |sin θ2|, |sin θ6| below this: joint treated as singular (Table 2)
# θ4 comes from C4 = cos θ4 via |pA|², which carries ~1e-16 relative rounding; sin θ4 =
# sqrt(1 − C4²) then carries ~1e-8, so the θ4 test is coarser (the pose error this adds is
# ~L·1e-12 m).
SINGULAR_EPS_THETA4 = 1e-6


@dataclasses.dataclass(frozen=True)
class LWAParams:
    """Lengths in metres: L1 base to shoulder, L2 upper arm, L3 forearm, L4 wrist to tool
    (assumed defaults, not printed in the paper)."""

    L1: float = 0.30
    L2: float = 0.33
    L3: float = 0.30
    L4: float = 0.12


def make_chain(params: LWAParams = LWAParams()) -> SerialChain:
    p = params
    lim = [(lo * DEG, hi * DEG) for lo, hi in JOINT_LIMITS_DEG]
    alpha = [90, -90, 90, -90, 90, -90, 0]
    d = [p.L1, 0, p.L2, 0, p.L3, 0, p.L4]
    offset = [90, 0, 0, 0, 0, 0, -90]
    links = [DHLink(0.0, alpha[i] * DEG, d[i], offset[i] * DEG, qlim=lim[i]) for i in range(7)]
    return SerialChain(links, "standard", name="schunk_lwa")


def paper_fk(q, params: LWAParams = LWAParams()) -> np.ndarray:
    """The paper's frame product, literally (for tests: it must equal make_chain().fk)."""

    def rz(t):
        c, s = math.cos(t), math.sin(t)
        return np.array([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]])

    def ry(t):
        c, s = math.cos(t), math.sin(t)
        return np.array([[c, 0, s, 0], [0, 1, 0, 0], [-s, 0, c, 0], [0, 0, 0, 1.0]])

    def tz(L):
        T = np.eye(4)
        T[2, 3] = L
        return T

    p = params
    t = list(q)
    r = 90 * DEG
    return (
        rz(t[0])
        @ tz(p.L1)
        @ ry(r)
        @ rz(t[1])
        @ ry(-r)
        @ rz(t[2])
        @ tz(p.L2)
        @ ry(r)
        @ rz(t[3])
        @ ry(-r)
        @ rz(t[4])
        @ tz(p.L3)
        @ ry(r)
        @ rz(t[5])
        @ ry(-r)
        @ rz(t[6])
        @ tz(p.L4)
    )


class LWASolver:
    """Algebraic IK; `solve(T, q_current)` returns every solution for the chosen θ2
    (up to 8: θ4 ±, θ3 ±, θ6 ±), with limit flags."""

    name = "algebraic-theta2"

    def __init__(self, params: LWAParams = LWAParams(), backend: str = "auto"):
        self.params = params
        self.chain = make_chain(params)
        self.backend = native.resolve_backend(backend, "lwa")
        self._native = _NativeLWA(self) if self.backend == "native" else None

    # ------------------------------------------------------------------ pieces
    def wrist_point(self, T) -> np.ndarray:
        p = self.params
        return T[:3, 3] - p.L4 * T[:3, 2] - np.array([0.0, 0.0, p.L1])

    def theta2_interval(self, pA, C4):
        """Solvable |θ2| range [lo, hi] (rad) from |C3| ≤ 1 (eq. 5), or None.

        |C3| ≤ 1  ⇔  (C2·K − z)² ≤ m²(1 − C2²) with K = L2 + L3C4, m = L3|S4|: a quadratic in
        C2 whose roots are C2 = (Kz ± m·sqrt(K² + m² − z²)) / (K² + m²), K² + m² = |pA|².
        """
        p = self.params
        K = p.L2 + p.L3 * C4
        m = p.L3 * math.sqrt(max(0.0, 1 - C4 * C4))
        z = pA[2]
        r2 = K * K + m * m
        disc = r2 - z * z
        if r2 < 1e-18 or disc < -1e-12:
            return None
        root = m * math.sqrt(max(disc, 0.0))
        c_hi = min(1.0, (K * z + root) / r2)
        c_lo = max(-1.0, (K * z - root) / r2)
        return math.acos(c_hi), math.acos(c_lo)

    def choose_theta2(self, interval, theta2_current):
        """θ2 nearest the current value inside the solvable set ±[lo, hi] ∩ joint limits."""
        lo, hi = interval
        lim_lo, lim_hi = self.chain.qlim[1]
        best = None
        for sgn in (1.0, -1.0):
            a, b = sorted((sgn * lo, sgn * hi))
            a, b = max(a, lim_lo), min(b, lim_hi)
            if a > b:
                continue
            cand = min(max(theta2_current, a), b)
            if best is None or abs(cand - theta2_current) < abs(best - theta2_current):
                best = cand
        return best

    def wrist(self, q4, T, theta5_current):
        """θ5, θ6, θ7 from R47 = Rz(θ5) Ry(−θ6) Rz(θ7 − 90°): both θ6 signs (one if θ6 = 0)."""
        A = self.chain.link_transforms(np.concatenate([q4, np.zeros(3)]))
        R04 = (A[0] @ A[1] @ A[2] @ A[3])[:3, :3]
        M = R04.T @ T[:3, :3]
        sb = math.hypot(M[0, 2], M[1, 2])
        out = []
        if sb < SINGULAR_EPS:
            # θ6 = 0 (or π): only θ5 + θ7 is defined; keep θ5, move θ7 (Table 2).
            b = 0.0 if M[2, 2] > 0 else math.pi
            total = math.atan2(M[1, 0], M[0, 0]) if b == 0.0 else math.atan2(-M[1, 0], -M[0, 0])
            t5 = theta5_current
            t7p = total - t5 if b == 0.0 else t5 - total
            out.append((t5, -b, t7p + 90 * DEG))
            return out
        for sgn in (1.0, -1.0):
            b = math.atan2(sgn * sb, M[2, 2])
            sbs = math.sin(b)
            a = math.atan2(M[1, 2] / sbs, M[0, 2] / sbs)
            c = math.atan2(M[2, 1] / sbs, -M[2, 0] / sbs)
            out.append((a, -b, c + 90 * DEG))
        return out

    # ------------------------------------------------------------------ solve
    def solve(self, T, q_current=None, theta2=None) -> IKResult:
        """All solutions with θ2 = `theta2` if given, else near q_current[1]."""
        if self._native is not None:
            return self._native.solve(T, q_current, theta2)
        return self._solve_numpy(T, q_current, theta2)

    def solve_within_limits(self, T, q_current, samples: int = 16) -> IKResult:
        """If the θ2 near q_current gives no in-limit solution, try θ2 values across the
        solvable interval in order of distance from the current one (the paper's search)."""
        if self._native is not None:
            return self._native.solve_within_limits(T, q_current, samples)
        return self._solve_within_limits_numpy(T, q_current, samples)

    def solve_batch(self, Ts, q_current, samples: int = 16) -> list[IKResult]:
        """`solve_within_limits` for each pose of Ts (N, 4, 4) with q_current (N, 7) (or one
        (7,) for all): one call into the compiled code for all of them."""
        Ts = np.asarray(Ts, dtype=float).reshape(-1, 4, 4)
        qc = np.broadcast_to(np.asarray(q_current, dtype=float), (len(Ts), 7))
        if self._native is not None:
            return self._native.solve_batch(Ts, qc, samples)
        return [self._solve_within_limits_numpy(T, q, samples) for T, q in zip(Ts, qc)]

    def _solve_numpy(self, T, q_current=None, theta2=None) -> IKResult:
        p = self.params
        T = np.asarray(T, dtype=float)
        qc = np.zeros(7) if q_current is None else np.asarray(q_current, dtype=float)
        if not (np.all(np.isfinite(T)) and np.all(np.isfinite(qc))):
            return IKResult([], solver=self.name, info={"reason": "target pose or current joints not finite"})
        pA = self.wrist_point(T)
        r2 = float(pA @ pA)
        C4 = (r2 - p.L2**2 - p.L3**2) / (2 * p.L2 * p.L3)
        info = {"singular": []}
        if abs(C4) > 1 + 1e-12:
            return IKResult([], solver=self.name, info={"reason": "wrist point out of reach"})
        C4 = max(-1.0, min(1.0, C4))
        S4abs = math.sqrt(1 - C4 * C4)
        candidates = []
        if S4abs < SINGULAR_EPS_THETA4:
            info["singular"].append("theta4")
            candidates += self._theta4_singular(pA, C4, qc, T)
            chosen_t2 = candidates[0][1] if candidates else None
        else:
            interval = self.theta2_interval(pA, C4)
            if interval is None:
                return IKResult([], solver=self.name, info={"reason": "no solvable theta2"})
            t2 = self.choose_theta2(interval, qc[1]) if theta2 is None else float(theta2)
            if t2 is None:
                return IKResult([], solver=self.name, info={"reason": "solvable theta2 outside joint limits"})
            chosen_t2 = t2
            for s4 in (S4abs, -S4abs):
                t4 = math.atan2(s4, C4)
                candidates += self._arm(pA, t2, t4, qc, T, info)
        # θ2 = 0 / θ6 = 0 (axes 1-3 / 5-7 collinear, Table 2) were handled where they arose
        # (the proximal joint kept); report them with θ4 whichever path found them.
        for j, name in ((1, "theta2"), (5, "theta6")):
            if any(abs(math.sin(c[j])) < SINGULAR_EPS for c in candidates) and name not in info["singular"]:
                info["singular"].append(name)
        sols = evaluate_solutions(self.chain, candidates, T, tol_position=1e-8, tol_orientation=1e-8)
        info["theta2"] = chosen_t2
        return IKResult(sols, solver=self.name, info=info)

    def _arm(self, pA, t2, t4, qc, T, info):
        p = self.params
        C2, S2, C4, S4 = math.cos(t2), math.sin(t2), math.cos(t4), math.sin(t4)
        out = []
        if abs(S2) < SINGULAR_EPS:
            # θ2 = 0: axes 1 and 3 collinear; pA fixes θ1 + θ3 only. Keep θ1, move θ3.
            info["singular"].append("theta2")
            ang = math.atan2(pA[0] / (p.L3 * S4), -pA[1] / (p.L3 * S4))  # θ1 + θ3
            t1 = qc[0]
            qs = [(t1, t2, ang - t1)]
        else:
            C3 = (C2 * (p.L3 * C4 + p.L2) - pA[2]) / (p.L3 * S2 * S4)  # eq. 5
            if abs(C3) > 1 + 1e-9:
                return []
            C3 = max(-1.0, min(1.0, C3))
            qs = []
            s3 = math.sqrt(1 - C3 * C3)
            for S3 in (s3, -s3) if s3 != 0.0 else (s3,):
                # pA_x = u·S1 + w·C1, pA_y = w·S1 − u·C1 (eqs. 7-8 rederived)
                u = p.L3 * (C2 * C3 * S4 + C4 * S2) + p.L2 * S2
                w = p.L3 * S3 * S4
                S1 = u * pA[0] + w * pA[1]
                C1 = w * pA[0] - u * pA[1]
                qs.append((math.atan2(S1, C1), t2, math.atan2(S3, C3)))
        for t1, t2_, t3 in qs:
            q4 = np.array([t1, t2_, t3, t4])
            for t5, t6, t7 in self.wrist(q4, T, qc[4]):
                out.append(wrap_angle(np.array([t1, t2_, t3, t4, t5, t6, t7])))
        return out

    def _theta4_singular(self, pA, C4, qc, T):
        """θ4 = 0 (arm stretched): θ3 and θ5 collinear. θ2, θ1 follow from pA's direction;
        keep θ3 at its current value (Table 2: θ3 + θ5 is what is defined)."""
        p = self.params
        t4 = 0.0 if C4 > 0 else math.pi
        reach = p.L2 + p.L3 * C4
        if abs(reach) < 1e-12:
            return []
        v = pA / reach  # (S1S2, −C1S2, C2)
        out = []
        rho = math.hypot(v[0], v[1])
        for sgn in (1.0, -1.0):
            t2 = math.atan2(sgn * rho, v[2])
            S2 = math.sin(t2)
            t1 = qc[0] if abs(S2) < SINGULAR_EPS else math.atan2(v[0] / S2, -v[1] / S2)
            t3 = qc[2]
            q4 = np.array([t1, t2, t3, t4])
            for t5, t6, t7 in self.wrist(q4, T, qc[4]):
                out.append(wrap_angle(np.array([t1, t2, t3, t4, t5, t6, t7])))
        return out

    def _solve_within_limits_numpy(self, T, q_current, samples: int = 16) -> IKResult:
        res = self._solve_numpy(T, q_current)
        if res.feasible() or "reason" in res.info:
            return res
        p = self.params
        pA = self.wrist_point(T)
        C4 = max(-1.0, min(1.0, (pA @ pA - p.L2**2 - p.L3**2) / (2 * p.L2 * p.L3)))
        interval = self.theta2_interval(pA, C4)
        if interval is None:
            return res
        lo, hi = interval
        t2c = float(np.asarray(q_current)[1])
        grid = np.concatenate([np.linspace(lo, hi, samples), -np.linspace(lo, hi, samples)])
        lim_lo, lim_hi = self.chain.qlim[1]
        grid = grid[(grid >= lim_lo) & (grid <= lim_hi)]
        for t2 in grid[np.argsort(np.abs(grid - t2c), kind="stable")]:
            trial = self._solve_numpy(T, q_current, theta2=t2)
            if trial.feasible():
                trial.info["searched"] = True
                return trial
        return res


_REASONS = {
    1: "wrist point out of reach",
    2: "no solvable theta2",
    3: "solvable theta2 outside joint limits",
    4: "target pose or current joints not finite",
}
_SINGULAR_NAMES = {2: "theta2", 4: "theta4", 6: "theta6"}
_ROWS = 8  # LWA_MAX_CANDIDATES in lwa.c
_STRIDE = 7 + native.SOLUTION_EXTRA
_CHUNK = 4096  # poses per C call in solve_batch


class _NativeLWA:
    """native/lwa.c behind the LWASolver methods (buffers allocated once per solver)."""

    def __init__(self, solver: LWASolver):
        import ctypes

        lib = native.load("lwa")
        vp, i, dbl = ctypes.c_void_p, ctypes.c_int, ctypes.c_double
        self._solve = native.bind(lib, "lwa_solve", i, vp, vp, vp, vp, dbl, i, i, vp, vp, vp)
        self._batch = native.bind(lib, "lwa_solve_batch", None, vp, vp, vp, vp, i, i, vp, vp, vp, vp)
        self.name = solver.name
        self._chain = native.kin_chain(solver.chain)
        p = solver.params
        self._L = np.array([p.L1, p.L2, p.L3, p.L4])
        self._T = np.zeros((4, 4))
        self._qc = np.zeros(7)
        self._out = np.zeros((_ROWS, _STRIDE))
        self._info = np.zeros(11, dtype=np.int32)
        self._t2 = np.zeros(1)
        self._args = (
            ctypes.addressof(self._chain),
            native.address(self._L),
            native.address(self._T),
            native.address(self._qc),
        )
        self._outs = tuple(native.address(a) for a in (self._out, self._info, self._t2))
        self._lock = threading.Lock()

    def _result(self, out, count, info, t2) -> IKResult:
        status = int(info[0])
        if status:
            return IKResult([], solver=self.name, info={"reason": _REASONS[status]})
        meta = {
            "singular": [_SINGULAR_NAMES[int(c)] for c in info[3 : 3 + info[2]]],
            "theta2": None if math.isnan(t2) else float(t2),
        }
        if info[1]:
            meta["searched"] = True
        return IKResult(native.solutions_from_buffer(out, count, 7), solver=self.name, info=meta)

    def _call(self, T, q_current, theta2, within, samples) -> IKResult:
        with self._lock:  # the one-pose buffers are shared by the solver's callers
            self._T[...] = T
            if q_current is None:
                self._qc[:] = 0.0
            else:
                self._qc[:] = q_current
            count = self._solve(
                *self._args, math.nan if theta2 is None else float(theta2), within, samples, *self._outs
            )
            return self._result(self._out, count, self._info, self._t2[0])

    def solve(self, T, q_current, theta2) -> IKResult:
        return self._call(T, q_current, theta2, 0, 16)

    def solve_within_limits(self, T, q_current, samples) -> IKResult:
        return self._call(T, q_current, None, 1, samples)

    def solve_batch(self, Ts, qc, samples) -> list[IKResult]:
        Ts = np.ascontiguousarray(Ts)
        qc = np.ascontiguousarray(qc)
        results: list[IKResult] = []
        for start in range(0, len(Ts), _CHUNK):  # bounded output buffers, whatever the count
            T, q = Ts[start : start + _CHUNK], qc[start : start + _CHUNK]
            n = len(T)
            out = np.empty((n, _ROWS, _STRIDE))
            counts = np.empty(n, dtype=np.int32)
            info = np.empty((n, 11), dtype=np.int32)
            t2 = np.empty(n)
            self._batch(
                self._args[0],
                self._args[1],
                native.address(T),
                native.address(q),
                n,
                samples,
                *(native.address(a) for a in (out, counts, info, t2)),
            )
            results += [self._result(out[k], int(counts[k]), info[k], t2[k]) for k in range(n)]
        return results
