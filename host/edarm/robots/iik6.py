"""6-DOF modular arm (docs/references.md#iik6): iterative inverse kinematics by sign change + bisection.

Geometry (paper Table II, Craig's modified DH; joint limits Table I). Link lengths l1..l5 are
not printed in the paper: they are parameters; the defaults below are assumptions of the
same order as the modules in the paper's photos.

Method (paper, with the corrections listed in docs/robots.md):
  D = p + l5·a        wrist point (joint-5 origin), a = third column of R
  B(θ1), C(θ1,θ2)     joint-3 base point and joint-4 point, C = B + l3·z3(θ1, θ2)
  eq. 1  coplanarity of B, C, D, E:  z3 · ((D − B) × (E − D)) = 0  ->  tan θ2 (two branches)
  eq. 2  ‖E‖(θ1) = |D − C|² − l4² = 0, scanned over θ1 for sign changes, then bisection
  θ4 from the law of cosines in B-C-D, θ3 from the direction of D, θ5, θ6 from the
  remaining rotation. Each (θ1, θ2) root gives two arm configurations (θ4 sign).

Two implementations of the same steps: the vectorised numpy code here, and native/iik6.c
(compiled at first use, see edarm.robots.native), which the solver uses by default
(`backend`); tests hold them to the same solutions.
"""

from __future__ import annotations

import dataclasses
import math
import threading

import numpy as np

from . import native
from .chain import (
    DHLink,
    IKResult,
    IKSolution,
    SerialChain,
    evaluate_solutions,
    newton_ik,
    pose_error,
    pose_error_vector,
    wrap_angle,
    wrap_into_limits,
)

DEG = math.pi / 180.0

# Table I joint limits (degrees).
JOINT_LIMITS_DEG = ((-160, 160), (-120, 95), (-160, 160), (-119, 119), (-119, 119), (-180, 180))


@dataclasses.dataclass(frozen=True)
class IIK6Params:
    """Link lengths in metres (assumed defaults: not printed in the paper)."""

    l1: float = 0.35  # base to shoulder height
    l2: float = 0.08  # shoulder offset (a1)
    l3: float = 0.35  # upper arm (d3)
    l4: float = 0.30  # forearm (a4)
    l5: float = 0.10  # wrist to tool point (−d6)


def make_chain(params: IIK6Params = IIK6Params()) -> SerialChain:
    p = params
    lim = [(lo * DEG, hi * DEG) for lo, hi in JOINT_LIMITS_DEG]
    links = [
        DHLink(0.0, 0.0, p.l1, 0.0, qlim=lim[0]),
        DHLink(p.l2, -90 * DEG, 0.0, -90 * DEG, qlim=lim[1]),
        DHLink(0.0, -90 * DEG, p.l3, 0.0, qlim=lim[2]),
        DHLink(0.0, -90 * DEG, 0.0, -90 * DEG, qlim=lim[3]),
        DHLink(p.l4, 0.0, 0.0, 90 * DEG, qlim=lim[4]),
        DHLink(0.0, -90 * DEG, -p.l5, 0.0, qlim=lim[5]),
    ]
    return SerialChain(links, "modified", name="iik6")


def _rx_m90():
    return np.array([[1.0, 0, 0], [0, 0, 1], [0, -1, 0]])  # Rx(−90°)


class IIK6Solver:
    """All inverse-kinematics solutions of the 001 arm, each with limit flags.

    `solve(T)` for one pose, `solve_batch(Ts)` for many at once (the same code: every step
    is vectorised over poses and root brackets)."""

    name = "iik-bisection"

    def __init__(
        self, params: IIK6Params = IIK6Params(), scan_points: int = 360, bisect_iters: int = 18, backend: str = "auto"
    ):
        if not 4 <= scan_points <= 100_000 or not 0 <= bisect_iters <= 200:
            raise ValueError(
                f"iik6: scan_points must be in [4, 100000] and bisect_iters in [0, 200], "
                f"got {scan_points} and {bisect_iters}"
            )
        self.params = params
        self.chain = make_chain(params)
        self.scan_points = scan_points
        self.bisect_iters = bisect_iters
        self.backend = native.resolve_backend(backend, "iik6")
        self._native = _NativeIIK6(self) if self.backend == "native" else None

    # ------------------------------------------------------------------ eq. 1 and eq. 2
    def _error_function(self, theta1, D, E, branch):
        """‖E‖ for θ1 on θ2 branch 0 or 1; D, E (..., 3) broadcast against θ1. Returns
        (‖E‖, θ2)."""
        p = self.params
        c1, s1 = np.cos(theta1), np.sin(theta1)
        # B = (l2c1, l2s1, l1);  w = (D − B) × (E − D) written out to stay cheap.
        Dx, Dy, Dz = D[..., 0], D[..., 1], D[..., 2]
        ux, uy, uz = Dx - p.l2 * c1, Dy - p.l2 * s1, Dz - p.l1
        vx, vy, vz = E[..., 0] - Dx, E[..., 1] - Dy, E[..., 2] - Dz
        wx, wy, wz = uy * vz - uz * vy, uz * vx - ux * vz, ux * vy - uy * vx
        # z3 = (c1c2, s1c2, −s2): eq. 1 is c2(c1wx + s1wy) − s2wz = 0.
        num = c1 * wx + s1 * wy
        sgn = 1.0 - 2.0 * np.asarray(branch)
        theta2 = np.arctan2(sgn * num, sgn * wz)
        c2, s2 = np.cos(theta2), np.sin(theta2)
        ex, ey, ez = ux - p.l3 * c1 * c2, uy - p.l3 * s1 * c2, uz + p.l3 * s2
        return ex * ex + ey * ey + ez * ez - p.l4**2, theta2

    def _roots(self, D, E):
        """All (θ1, θ2) roots of eq. 1 + eq. 2 on both θ2 branches for poses D, E (N, 3).

        Brackets come from sign changes of ‖E‖ on a uniform θ1 grid; a pair of roots closer
        than one grid cell shows no sign change, so every local minimum of |‖E‖| without
        one is split at the extremum found by golden-section search. Brackets are then
        narrowed by bisection and finished with secant steps (all brackets at once).
        Returns (pose index, θ1, θ2) arrays."""
        n = self.scan_points
        grid1 = np.linspace(-math.pi, math.pi, n + 1)
        scale = self.params.l4**2
        branch_grid = np.array([[0.0], [1.0]])
        f, _ = self._error_function(grid1, D[:, None, None, :], E[:, None, None, :], branch_grid)
        sign = np.sign(f)  # (N, 2, n+1)
        pi, br, idx = np.nonzero(sign[..., :-1] * sign[..., 1:] <= 0)
        lo, hi, bb, pp = [grid1[idx]], [grid1[idx + 1]], [br.astype(float)], [pi]
        af = np.abs(f)
        k = np.arange(1, n)
        mask = (
            (sign[..., k - 1] == sign[..., k])
            & (sign[..., k] == sign[..., k + 1])
            & (af[..., k] <= af[..., k - 1])
            & (af[..., k] <= af[..., k + 1])
        )
        epi, eb, ek = np.nonzero(mask)
        if ek.size:
            ext = k[ek]
            ebf = eb.astype(float)
            sg = sign[epi, eb, ext]
            t_ext = self._golden_extremum(grid1[ext - 1], grid1[ext + 1], D[epi], E[epi], ebf, sg)
            f_ext, _ = self._error_function(t_ext, D[epi], E[epi], ebf)
            # A tangent (double) root touches zero without crossing: keep it as it is
            # (this is where two solutions merge, e.g. θ4 = 0).
            split = np.sign(f_ext) != sg
            touch = (np.abs(f_ext) < 1e-10 * scale) & ~split
            tangent = (epi[touch], t_ext[touch], ebf[touch])
            ext, t_ext, ebf, epi = ext[split], t_ext[split], ebf[split], epi[split]
            lo += [grid1[ext - 1], t_ext]
            hi += [t_ext, grid1[ext + 1]]
            bb += [ebf, ebf]
            pp += [epi, epi]
        else:
            tangent = (np.zeros(0, int), np.zeros(0), np.zeros(0))
        lo, hi, bb, pp = (np.concatenate(x) for x in (lo, hi, bb, pp))
        t_pp, t_t1, t_bb = tangent
        _, t_t2 = self._error_function(t_t1, D[t_pp], E[t_pp], t_bb)
        if not lo.size:
            return t_pp, t_t1, t_t2
        Dp, Ep = D[pp], E[pp]
        flo, _ = self._error_function(lo, Dp, Ep, bb)
        lo, hi, flo = self._bisect(lo, hi, flo, Dp, Ep, bb, self.bisect_iters)
        t1 = self._secant(lo, hi, flo, Dp, Ep, bb)
        fr, t2 = self._error_function(t1, Dp, Ep, bb)
        # Where θ2(θ1) turns steeply (eq. 1 nearly degenerate) three secant steps are not
        # enough: finish those brackets by bisection to machine precision instead.
        slow = ~(np.abs(fr) < 1e-9 * scale)
        if slow.any():
            lo_s, hi_s, _ = self._bisect(lo[slow], hi[slow], flo[slow], Dp[slow], Ep[slow], bb[slow], 36)
            t1[slow] = 0.5 * (lo_s + hi_s)
            fr[slow], t2[slow] = self._error_function(t1[slow], Dp[slow], Ep[slow], bb[slow])
        # A sign change across a branch discontinuity is not a root: |‖E‖| stays large.
        good = np.abs(fr) < 1e-9 * scale
        return (np.concatenate([pp[good], t_pp]), np.concatenate([t1[good], t_t1]), np.concatenate([t2[good], t_t2]))

    def _bisect(self, lo, hi, flo, D, E, branch, iters):
        for _ in range(iters):
            mid = 0.5 * (lo + hi)
            fm, _ = self._error_function(mid, D, E, branch)
            left = np.sign(fm) == np.sign(flo)
            lo, flo, hi = np.where(left, mid, lo), np.where(left, fm, flo), np.where(left, hi, mid)
        return lo, hi, flo

    def _secant(self, lo, hi, flo, D, E, branch, steps=3):
        fhi, _ = self._error_function(hi, D, E, branch)
        x0, f0, x1, f1 = lo, flo, hi, fhi
        for _ in range(steps):
            with np.errstate(divide="ignore", invalid="ignore"):
                x2 = x1 - f1 * (x1 - x0) / (f1 - f0)
            x2 = np.where(np.isfinite(x2), x2, x1)  # converged: f equal
            x0, f0, x1 = x1, f1, x2
            f1, _ = self._error_function(x1, D, E, branch)
        return x1

    def _golden_extremum(self, a, b, D, E, branch, sign):
        """Vectorised golden-section search for the minimum of sign·‖E‖ on [a, b]."""
        g = (math.sqrt(5) - 1) / 2
        a, b = np.array(a, dtype=float), np.array(b, dtype=float)
        for _ in range(24):
            c, d = b - g * (b - a), a + g * (b - a)
            fc, _ = self._error_function(c, D, E, branch)
            fd, _ = self._error_function(d, D, E, branch)
            keep_left = sign * fc < sign * fd
            b = np.where(keep_left, d, b)
            a = np.where(keep_left, a, c)
        return 0.5 * (a + b)

    # ------------------------------------------------------------------ θ3..θ6
    def _complete(self, theta1, theta2, T, theta3_free):
        """The two arm configurations for each (θ1, θ2) root; T (M, 4, 4) the matching
        targets. Returns candidates (2M, 6)."""
        p = self.params
        chain = self.chain
        M = len(theta1)
        q = np.zeros((M, 6))
        q[:, 0], q[:, 1] = theta1, theta2
        A = chain.link_transforms(q)
        F = A[:, 0] @ A[:, 1]
        RF = F[:, :3, :3] @ _rx_m90()  # α2 = −90°, a2 = 0: frame before Rz(θ3)
        D = T[:, :3, 3] + p.l5 * T[:, :3, 2]
        P = np.einsum("mji,mj->mi", RF, D - F[:, :3, 3])
        c4 = np.clip((P[:, 2] - p.l3) / p.l4, -1.0, 1.0)
        rho = np.hypot(P[:, 0], P[:, 1])
        free = rho < 1e-12  # D on the joint-3 axis: θ3 free
        out = []
        for sgn in (1.0, -1.0):
            theta3 = np.where(free, theta3_free, np.arctan2(sgn * P[:, 1], sgn * P[:, 0]))
            theta4 = np.arctan2(sgn * rho / p.l4, c4)
            q = np.stack([theta1, theta2, theta3, theta4, np.zeros(M), np.zeros(M)], axis=-1)
            A = chain.link_transforms(q)
            R04 = (A[:, 0] @ A[:, 1] @ A[:, 2] @ A[:, 3])[:, :3, :3]
            Mr = np.swapaxes(R04, -1, -2) @ T[:, :3, :3]
            psi = np.arctan2(-Mr[:, 0, 2], Mr[:, 1, 2])  # ψ = θ5 + 90°
            cz, sz = np.cos(psi), np.sin(psi)
            RzT = np.zeros((M, 3, 3))
            RzT[:, 0, 0], RzT[:, 0, 1], RzT[:, 1, 0], RzT[:, 1, 1], RzT[:, 2, 2] = cz, sz, -sz, cz, 1.0
            N = _rx_m90().T @ RzT @ Mr
            theta6 = np.arctan2(N[:, 1, 0], N[:, 0, 0])
            q[:, 4] = psi - 90 * DEG
            q[:, 5] = theta6
            out.append(wrap_angle(q))
        return np.concatenate(out), np.concatenate([np.ones(M, bool), ~free])

    def _degenerate_roots(self, D, E, near=1e-6):
        """(pose index, θ1, θ2) where eq. 1 degenerates. With w = (D − B) × (E − D) and
        z3 = c2·(c1, s1, 0) + s2·(0, 0, −1), eq. 1 holds for *every* θ2 when w has no
        component along (c1, s1, 0) nor z, i.e. the plane B-D-E contains the base axis
        direction (the θ3 = 0 family). Then θ2 comes from eq. 2 alone. wz(θ1) = 0 is
        closed form (≤ 2 roots); near-degenerate poses (|num| < near) are included too and
        finished by the Gauss-Newton polish."""
        p = self.params
        out = ([], [], [])
        for i in range(len(D)):
            v = E[i] - D[i]
            # wz = (Dx vy − Dy vx) − l2 (c1 vy − s1 vx) = 0  ->  R cos(θ1 + φ) = rhs
            rhs = (D[i, 0] * v[1] - D[i, 1] * v[0]) / p.l2
            R = math.hypot(v[0], v[1])
            if R < 1e-12 or abs(rhs) > R:
                continue
            phi = math.atan2(v[0], v[1])  # c1 vy − s1 vx = R cos(θ1 + φ)
            for t1 in (-phi + math.acos(rhs / R), -phi - math.acos(rhs / R)):
                c1, s1 = math.cos(t1), math.sin(t1)
                u = D[i] - np.array([p.l2 * c1, p.l2 * s1, p.l1])
                w = np.cross(u, v)
                if abs(c1 * w[0] + s1 * w[1]) > near * max(1.0, np.linalg.norm(w)):
                    continue
                k = (u @ u + p.l3**2 - p.l4**2) / (2 * p.l3)
                alpha, beta = c1 * u[0] + s1 * u[1], -u[2]  # u·z3 = α c2 + β s2
                Rz = math.hypot(alpha, beta)
                if Rz < 1e-12 or abs(k) > Rz * (1 + 1e-9):
                    continue
                psi, delta = math.atan2(beta, alpha), math.acos(max(-1.0, min(1.0, k / Rz)))
                for t2 in (psi + delta, psi - delta):
                    out[0].append(i)
                    out[1].append(t1)
                    out[2].append(t2)
        return np.array(out[0], dtype=int), np.array(out[1]), np.array(out[2])

    def _polish(self, Q, targets, steps=10):
        """A few Gauss-Newton steps on candidates that are close but not exact (roots near
        a tangency are only found to ~1e-8 rad); exact ones are left untouched."""
        Q = np.array(Q, dtype=float)
        for _ in range(steps):
            T, J = self.chain.fk_jacobian(Q)
            ep, eo = pose_error(T, targets)
            fix = (np.maximum(ep, eo) > 1e-13) & (np.maximum(ep, eo) < 1e-3)
            if not fix.any():
                break
            e = pose_error_vector(T[fix], targets[fix])
            Q[fix] += np.einsum("mij,mj->mi", np.linalg.pinv(J[fix], rcond=1e-10), e)
        return Q

    def solve_batch(self, Ts, q_prev=None, tol=1e-7) -> list[IKResult]:
        """Every solution for each pose in Ts (N, 4, 4); q_prev (N, 6) only supplies θ3 when
        it is free (wrist point on the joint-3 axis)."""
        if self._native is not None:
            return self._native.solve_batch(Ts, q_prev, tol)
        return self._solve_batch_numpy(Ts, q_prev, tol)

    def _solve_batch_numpy(self, Ts, q_prev=None, tol=1e-7) -> list[IKResult]:
        Ts = np.asarray(Ts, dtype=float).reshape(-1, 4, 4)
        N = len(Ts)
        E = Ts[:, :3, 3]
        D = E + self.params.l5 * Ts[:, :3, 2]
        pp, t1, t2 = self._roots(D, E)
        dp, d1, d2 = self._degenerate_roots(D, E)
        pp, t1, t2 = np.concatenate([pp, dp]), np.concatenate([t1, d1]), np.concatenate([t2, d2])
        results = [IKResult([], solver=self.name, info={"roots": 0}) for _ in range(N)]
        if not pp.size:
            return results
        free3 = np.zeros(len(pp)) if q_prev is None else np.asarray(q_prev, float).reshape(-1, 6)[pp, 2]
        cand, keep = self._complete(t1, t2, Ts[pp], free3)
        owner = np.concatenate([pp, pp])
        cand, owner = cand[keep], owner[keep]
        Q = self._polish(cand, Ts[owner])
        Q = wrap_into_limits(self.chain, Q)
        ep, eo = pose_error(self.chain.fk(Q), Ts[owner])
        good = (ep <= tol) & (eo <= tol)
        Q, owner, ep, eo = Q[good], owner[good], ep[good], eo[good]
        sv = self.chain.singular_values(Q) if len(Q) else np.zeros((0, 6))
        lim = self.chain.within_limits(Q)
        for i in np.argsort(owner, kind="stable"):
            res = results[owner[i]]
            if any(np.linalg.norm(wrap_angle(Q[i] - s.q)) < 1e-6 for s in res.solutions):
                continue
            res.solutions.append(
                IKSolution(
                    q=Q[i],
                    within_limits=bool(lim[i]),
                    sigma_min=float(sv[i, -1]),
                    manipulability=float(np.prod(sv[i])),
                    position_error=float(ep[i]),
                    orientation_error=float(eo[i]),
                )
            )
        for k, n_roots in zip(*np.unique(pp, return_counts=True)):
            results[k].info["roots"] = int(n_roots)
        return results

    def solve(self, T, q_prev=None) -> IKResult:
        if self._native is not None:
            return self._native.solve(T, q_prev)
        qp = None if q_prev is None else np.asarray(q_prev, dtype=float)[None]
        return self._solve_batch_numpy(np.asarray(T, dtype=float)[None], qp)[0]


_MAX_SOLUTIONS = 32  # rows per pose in the C output; a pose with more goes to numpy
_CHUNK = 4096  # poses per C call in solve_batch
_STRIDE = 6 + native.SOLUTION_EXTRA


class _NativeIIK6:
    """native/iik6.c behind IIK6Solver.solve / solve_batch (one-pose buffers allocated once)."""

    def __init__(self, solver: IIK6Solver):
        import ctypes

        lib = native.load("iik6")
        vp, i = ctypes.c_void_p, ctypes.c_int
        self._fn = native.bind(lib, "iik6_solve_batch", i, vp, vp, i, i, vp, vp, vp, i, ctypes.c_double, vp, i, vp, vp)
        self.solver = solver
        p = solver.params
        self._chain = native.kin_chain(solver.chain)
        self._params = np.array([p.l1, p.l2, p.l3, p.l4, p.l5])
        grid = np.linspace(-math.pi, math.pi, solver.scan_points + 1)  # the numpy scan's grid, bit for bit
        self._grid = np.concatenate([grid, np.cos(grid), np.sin(grid)])
        self._head = (
            ctypes.addressof(self._chain),
            native.address(self._params),
            solver.scan_points,
            solver.bisect_iters,
            native.address(self._grid),
        )
        self._T = np.zeros((4, 4))
        self._qp = np.zeros(6)
        self._out = np.zeros((_MAX_SOLUTIONS, _STRIDE))
        self._count = np.zeros(1, dtype=np.int32)
        self._roots = np.zeros(1, dtype=np.int32)
        self._one = (
            tuple(native.address(a) for a in (self._out,))
            + (_MAX_SOLUTIONS,)
            + tuple(native.address(a) for a in (self._count, self._roots))
        )
        self._lock = threading.Lock()

    def _result(self, out, count, roots, T, q_prev, tol) -> IKResult:
        if count < 0:  # more solutions than the C buffer holds (never seen): the numpy code
            qp = None if q_prev is None else np.asarray(q_prev, dtype=float)[None]
            return self.solver._solve_batch_numpy(np.asarray(T)[None], qp, tol)[0]
        return IKResult(native.solutions_from_buffer(out, count, 6), solver=self.solver.name, info={"roots": roots})

    def solve(self, T, q_prev, tol=1e-7) -> IKResult:
        with self._lock:  # the one-pose buffers are shared by the solver's callers
            self._T[...] = T
            if q_prev is not None:
                self._qp[:] = q_prev
            rc = self._fn(
                *self._head,
                native.address(self._T),
                None if q_prev is None else native.address(self._qp),
                1,
                tol,
                *self._one,
            )
            if rc:
                raise MemoryError("iik6: the compiled solver could not allocate its workspace")
            return self._result(self._out, int(self._count[0]), int(self._roots[0]), T, q_prev, tol)

    def solve_batch(self, Ts, q_prev, tol) -> list[IKResult]:
        Ts = np.ascontiguousarray(np.asarray(Ts, dtype=float).reshape(-1, 4, 4))
        n = len(Ts)
        qp = None if q_prev is None else np.ascontiguousarray(np.asarray(q_prev, dtype=float).reshape(n, 6))
        results: list[IKResult] = []
        for start in range(0, n, _CHUNK):  # bounded output buffers, whatever n is
            T = Ts[start : start + _CHUNK]
            q = None if qp is None else qp[start : start + _CHUNK]
            m = len(T)
            out = np.empty((m, _MAX_SOLUTIONS, _STRIDE))
            counts = np.empty(m, dtype=np.int32)
            roots = np.empty(m, dtype=np.int32)
            rc = self._fn(
                *self._head,
                native.address(T),
                None if q is None else native.address(q),
                m,
                tol,
                native.address(out),
                _MAX_SOLUTIONS,
                native.address(counts),
                native.address(roots),
            )
            if rc:
                raise MemoryError("iik6: the compiled solver could not allocate its workspace")
            results += [
                self._result(out[k], int(counts[k]), int(roots[k]), T[k], None if q is None else q[k], tol)
                for k in range(m)
            ]
        return results


class NewtonSolver:
    """Pseudo-inverse Newton-Raphson baseline (one solution per seed); compiled (native/chain.c's
    `kin_newton`, the same iteration as chain.newton_ik) unless backend="numpy"."""

    name = "newton-pinv"

    def __init__(self, chain: SerialChain, tol: float = 1e-5, max_iter: int = 40, backend: str = "auto"):
        self.chain = chain
        self.tol = tol
        self.max_iter = max_iter
        self.backend = native.resolve_backend(backend, "chain")
        self._native = native.ChainLib(chain) if self.backend == "native" else None

    def solve(self, T, q_seed) -> IKResult:
        if self._native is not None:
            sols, it = self._native.newton(T, q_seed, tol=self.tol, max_iter=self.max_iter)
            return IKResult(sols, solver=self.name, iterations=it)
        q, ok, it = newton_ik(self.chain, T, q_seed, tol=self.tol, max_iter=self.max_iter)
        sols = evaluate_solutions(self.chain, [q], T, tol_position=self.tol, tol_orientation=self.tol) if ok else []
        return IKResult(sols, solver=self.name, iterations=it)


def multistart_newton(
    chain: SerialChain, T, starts: int, rng: np.random.Generator, tol: float = 1e-10
) -> list[np.ndarray]:
    """Brute force: Newton from many random seeds over the full circle, distinct solutions."""
    found: list[np.ndarray] = []
    for seed in rng.uniform(-math.pi, math.pi, size=(starts, chain.n)):
        q, ok, _ = newton_ik(chain, T, seed, tol=tol, max_iter=60)
        if not ok:
            continue
        q = wrap_angle(q)
        if not any(np.linalg.norm(wrap_angle(q - f)) < 1e-6 for f in found):
            found.append(q)
    return found


def path_solutions(solver: IIK6Solver, poses, q_start):
    """Follow a path of poses choosing, at each pose, the in-limit solution nearest to the
    previous one (the paper's selection rule). Returns (n, 6) joints; raises if a pose
    has no in-limit solution."""
    q_prev = np.asarray(q_start, dtype=float)
    out = []
    for k, T in enumerate(poses):
        best = solver.solve(T, q_prev).nearest(q_prev)
        if best is None:
            raise ValueError(f"iik6 path: pose {k} has no solution inside the joint limits")
        q_prev = best.q
        out.append(best.q)
    return np.array(out)
