"""4-RUU parallel manipulator (docs/references.md#ruu4): Schönflies motion (x, y, z and rotation φ about z).

Model (paper eqs. 1-3, 14; the workspace construction of its §4.1):
  A_i = a·(cos β_i, sin β_i, 0), β_i = (i − 1)·90°    actuated revolute, axis z
  B_i = A_i + l·(cos θ_i, sin θ_i, 0)                  crank AB moves in the base plane
  C_i = P + b·Rz(φ)(cos β_i, sin β_i, 0)               platform joint, P = platform centre
  |C_i − B_i| = r                                      coupler BC (U-U, the leg's one constraint)
  E = P + c·z                                          tool point, c the end-effector length
The U-U coupler with its inner axes parallel and the outer ones along z keeps the platform
parallel to the base, so the pose is X = (x, y, z, φ) of the tool point. Lengths in metres.

Inverse kinematics: per leg, the sphere |C_i − B| = r cut by the base plane is a circle of
radius ρ = sqrt(r² − z_C²); crossing it with the crank circle gives θ_i = ψ_i ± acos(k_i),
two working modes per leg (16 in all).

Forward kinematics: subtracting leg equations removes |P|²: three equations linear in
(x, y) with coefficients affine in (cos φ, sin φ). They are consistent only where a 3×3
determinant vanishes; with t = tan(φ/2) that determinant times (1 + t²)³ is a polynomial of
degree ≤ 6, so all φ are the real roots of a sextic (φ = π is checked directly). Each root
gives one (x, y) (rank-2 linear system) and z = ±sqrt(...), hence at most 12 assembly modes,
and none can be missed: every solution of the original system satisfies the sextic.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from .chain import IKResult, IKSolution

BETA = np.arange(4) * (math.pi / 2)
E_DIR = np.stack([np.cos(BETA), np.sin(BETA)], axis=-1)  # e_i
E_PERP = np.stack([-np.sin(BETA), np.cos(BETA)], axis=-1)  # z × e_i


@dataclasses.dataclass(frozen=True)
class RUUParams:
    """Design parameters (m). Defaults are assumptions sized like the paper's figures
    (cross-sections at z = 70..170 mm)."""

    a: float = 0.12  # base radius O→A_i
    b: float = 0.04  # platform radius P→C_i
    l: float = 0.10  # crank A_i B_i
    r: float = 0.18  # coupler B_i C_i
    c: float = 0.0  # tool offset along the platform z axis

    def __post_init__(self):
        for name in ("a", "b", "l", "r"):
            if not getattr(self, name) > 0:
                raise ValueError(f"4-RUU design parameter {name} must be > 0, got {getattr(self, name)}")


class RUU4:
    """Kinematics of one 4-RUU design; all methods broadcast over leading batch axes."""

    name = "ruu4"

    def __init__(self, params: RUUParams = RUUParams(), qlim=((-math.pi, math.pi),) * 4):
        self.params = params
        self.qlim = np.array(qlim, dtype=float)  # actuated-joint limits (none in the paper)

    # ------------------------------------------------------------------ geometry
    def base_points(self):
        return np.concatenate([self.params.a * E_DIR, np.zeros((4, 1))], axis=-1)

    def crank_points(self, theta):
        """B_i for joint angles θ (..., 4) -> (..., 4, 3)."""
        theta = np.asarray(theta, dtype=float)
        A = self.base_points()
        B = np.zeros(theta.shape + (3,))
        B[..., 0] = A[:, 0] + self.params.l * np.cos(theta)
        B[..., 1] = A[:, 1] + self.params.l * np.sin(theta)
        return B

    def platform_points(self, X):
        """C_i for tool poses X = (x, y, z, φ) (..., 4) -> (..., 4, 3)."""
        X = np.asarray(X, dtype=float)
        p = self.params
        c, s = np.cos(X[..., 3])[..., None], np.sin(X[..., 3])[..., None]
        u = c[..., None] * E_DIR + s[..., None] * E_PERP  # (..., 4, 2)
        C = np.zeros(X.shape[:-1] + (4, 3))
        C[..., :2] = X[..., None, :2] + p.b * u
        C[..., 2] = (X[..., 2] - p.c)[..., None]
        return C

    def closure_error(self, X, theta):
        """|C_i − B_i| − r for each leg, (..., 4)."""
        d = self.platform_points(X) - self.crank_points(theta)
        return np.linalg.norm(d, axis=-1) - self.params.r

    # ------------------------------------------------------------------ inverse kinematics
    def inverse(self, X):
        """Both working modes per leg: θ (..., 4, 2) [mode +, mode −] and a reachability mask
        (..., 4). Unreachable legs hold NaN."""
        p = self.params
        C = self.platform_points(X)
        A = self.base_points()
        d = C[..., :2] - A[:, :2]
        dist = np.linalg.norm(d, axis=-1)
        rho2 = p.r**2 - C[..., 2] ** 2
        with np.errstate(invalid="ignore", divide="ignore"):
            k = (dist**2 + p.l**2 - rho2) / (2 * p.l * dist)
            ok = (rho2 >= 0) & (np.abs(k) <= 1 + 1e-12) & (dist > 0)
            delta = np.arccos(np.clip(k, -1, 1))
        psi = np.arctan2(d[..., 1], d[..., 0])
        theta = np.stack([psi + delta, psi - delta], axis=-1)
        theta = np.where(ok[..., None], np.angle(np.exp(1j * theta)), np.nan)
        return theta, ok

    def inverse_mode(self, X, mode):
        """θ (..., 4) for one working mode: mode[i] = +1 or −1 per leg."""
        theta, ok = self.inverse(X)
        mode = np.asarray(mode)
        pick = np.where(mode > 0, theta[..., 0], theta[..., 1])
        return pick, np.all(ok, axis=-1)

    def solve(self, X) -> IKResult:
        """The common solver API: all 16 working modes for tool pose X (x, y, z, φ) that
        assemble, each flagged for the joint limits. For this parallel robot sigma_min is
        min(direct, inverse) singularity measure (unitless, 0 = singular) and
        manipulability is |det(A⁻¹B)| (NaN at a direct singularity)."""
        X = np.asarray(X, dtype=float)
        theta, ok = self.inverse(X)
        if not ok.all():
            return IKResult(
                [], solver="ruu4-closed-form", info={"unreachable_legs": [i + 1 for i in range(4) if not ok[i]]}
            )
        sols = []
        for code in range(16):
            pick = np.array([(code >> i) & 1 for i in range(4)])
            th = theta[np.arange(4), pick]
            if any(np.allclose(th, s.q, atol=1e-12) for s in sols):
                continue  # a leg on its inverse singularity: modes merge
            direct, inverse = self.singularity_measures(X, th)
            A, B = self.jacobians(X, th)
            with np.errstate(all="ignore"):
                detA = np.linalg.det(A)
                manip = abs(np.prod(np.diagonal(B)) / detA) if abs(detA) > 1e-300 else float("nan")
            inside = bool(np.all((th >= self.qlim[:, 0]) & (th <= self.qlim[:, 1])))
            sols.append(
                IKSolution(
                    q=th,
                    within_limits=inside,
                    sigma_min=float(min(direct, inverse)),
                    manipulability=manip,
                    position_error=float(np.abs(self.closure_error(X, th)).max()),
                    orientation_error=0.0,
                )
            )
        return IKResult(sols, solver="ruu4-closed-form")

    def working_mode(self, X, theta):
        """Which branch (+1/−1) each leg of a configuration is on."""
        d = self.platform_points(X)[..., :2] - self.base_points()[:, :2]
        psi = np.arctan2(d[..., 1], d[..., 0])
        return np.where(np.sin(np.asarray(theta) - psi) >= 0, 1, -1)

    # ------------------------------------------------------------------ forward kinematics
    def _linear_rows(self, B):
        """Coefficient tensors of the difference equations, affine in (1, cos φ, sin φ):
        alpha (3 rows, 2 cols, 3 terms) and beta (3 rows, 3 terms), so that
        alpha(φ)·(x, y) = beta(φ)."""
        b = self.params.b
        Bxy = B[:, :2]
        alpha = np.zeros((3, 2, 3))
        beta3 = np.zeros((3, 3))
        for row, j in enumerate((1, 2, 3)):
            i = 0
            # 2(x,y)·(b(u_i − u_j) − (B_i − B_j)) + |B_i|² − |B_j|² − 2b(u_i·B_i − u_j·B_j) = 0
            alpha[row, :, 0] = -2 * (Bxy[i] - Bxy[j])
            alpha[row, :, 1] = 2 * b * (E_DIR[i] - E_DIR[j])
            alpha[row, :, 2] = 2 * b * (E_PERP[i] - E_PERP[j])
            beta3[row, 0] = -(Bxy[i] @ Bxy[i] - Bxy[j] @ Bxy[j])
            beta3[row, 1] = 2 * b * (E_DIR[i] @ Bxy[i] - E_DIR[j] @ Bxy[j])
            beta3[row, 2] = 2 * b * (E_PERP[i] @ Bxy[i] - E_PERP[j] @ Bxy[j])
        return alpha, beta3

    def forward(self, theta, tol=1e-9):
        """Every assembly mode for joint angles θ (4,): array (m, 4) of tool poses, m ≤ 12,
        sorted by z descending. Raises ValueError for a degenerate (architecture-singular)
        case where the determinant vanishes identically."""
        p = self.params
        theta = np.asarray(theta, dtype=float)
        B = self.crank_points(theta)
        alpha, beta3 = self._linear_rows(B)

        # Entries e0 + e1 cos φ + e2 sin φ, times (1 + t²): e0(1 + t²) + e1(1 − t²) + e2·2t.
        def poly(e):
            return np.array([e[0] - e[1], 2 * e[2], e[0] + e[1]])  # t², t, 1

        M = [[poly(alpha[r, 0]), poly(alpha[r, 1]), poly(beta3[r])] for r in range(3)]
        det = np.zeros(1)
        for perm, sign in (
            ((0, 1, 2), 1),
            ((1, 2, 0), 1),
            ((2, 0, 1), 1),
            ((0, 2, 1), -1),
            ((2, 1, 0), -1),
            ((1, 0, 2), -1),
        ):
            term = np.polymul(np.polymul(M[0][perm[0]], M[1][perm[1]]), M[2][perm[2]])
            det = np.polyadd(det, sign * term)
        scale = np.max(np.abs(det)) if det.size else 0.0
        if scale < 1e-300:
            raise ValueError(
                "4-RUU forward kinematics is degenerate for these joints (determinant vanishes identically)"
            )
        det = np.trim_zeros(det / scale, "f")
        phis = []
        if det.size > 1:
            for t in np.roots(det):
                if abs(t.imag) < 1e-7 * (1 + abs(t)):
                    phis.append(2 * math.atan(t.real))
        phis.append(math.pi)  # t = ∞, checked like any other candidate
        out = []
        for phi in phis:
            c, s = math.cos(phi), math.sin(phi)
            basis = np.array([1.0, c, s])
            Aphi = alpha @ basis  # (3, 2)
            bphi = beta3 @ basis
            if np.linalg.matrix_rank(Aphi, tol=1e-10 * max(1.0, np.abs(Aphi).max())) < 2:
                continue  # (x, y) not unique: direct singular, skipped
            xy, *_ = np.linalg.lstsq(Aphi, bphi, rcond=None)
            u0 = c * E_DIR[0] + s * E_PERP[0]
            dxy = xy + p.b * u0 - B[0, :2]
            z2 = p.r**2 - dxy @ dxy
            if z2 < -1e-12:
                continue
            for zc in {math.sqrt(max(z2, 0.0)), -math.sqrt(max(z2, 0.0))}:
                X = self._polish(np.array([xy[0], xy[1], zc + p.c, phi]), theta)
                if X is None:
                    continue
                if not any(
                    np.linalg.norm(X[:3] - Y[:3]) < 1e-7 and abs(math.remainder(X[3] - Y[3], 2 * math.pi)) < 1e-7
                    for Y in out
                ):
                    out.append(X)
        out.sort(key=lambda X: -X[2])
        return np.array(out).reshape(-1, 4)

    def _polish(self, X, theta, iters=3, tol=1e-10):
        """Newton on the four closure equations; None if the candidate is not a solution."""
        for _ in range(iters):
            g = 0.5 * (np.sum((self.platform_points(X) - self.crank_points(theta)) ** 2, -1) - self.params.r**2)
            A, _ = self.jacobians(X, theta)
            try:
                X = X - np.linalg.solve(A, g)
            except np.linalg.LinAlgError:
                break
        X[3] = math.remainder(X[3], 2 * math.pi)
        return X if np.max(np.abs(self.closure_error(X, theta))) < tol else None

    # ------------------------------------------------------------------ Jacobians
    def jacobians(self, X, theta):
        """A (..., 4, 4), B (..., 4, 4) with A·Ẋ = B·θ̇ (Ẋ = (ẋ, ẏ, ż, φ̇) of the tool)."""
        X = np.asarray(X, dtype=float)
        C = self.platform_points(X)
        Bp = self.crank_points(theta)
        d = C - Bp  # (..., 4, 3)
        rel = C[..., :2] - X[..., None, :2]  # b·u_i
        A = np.zeros(X.shape[:-1] + (4, 4))
        A[..., :3] = d
        A[..., 3] = d[..., 0] * (-rel[..., 1]) + d[..., 1] * rel[..., 0]  # d·(z × b u_i)
        th = np.asarray(theta, dtype=float)
        dB = self.params.l * np.stack([-np.sin(th), np.cos(th)], axis=-1)
        Bm = np.zeros(X.shape[:-1] + (4, 4))
        idx = np.arange(4)
        Bm[..., idx, idx] = np.sum(d[..., :2] * dB, axis=-1)
        return A, Bm

    def velocity_jacobian(self, X, theta):
        """J with Ẋ = J·θ̇ (= A⁻¹B); raises LinAlgError at a direct singularity."""
        A, B = self.jacobians(X, theta)
        return np.linalg.solve(A, B)

    def singularity_measures(self, X, theta):
        """(direct, inverse) in [0, 1]: 0 means singular.

        direct: σmin/σmax of A with rows divided by r and the φ column by b (unitless);
        inverse: min over legs of |B_ii|/(l·r) = |sin| of the angle between crank and the
        coupler's projection (0 when a leg is stretched or folded in the base plane)."""
        p = self.params
        A, B = self.jacobians(X, theta)
        As = A / p.r
        As[..., 3] = As[..., 3] / p.b
        bad = ~np.all(np.isfinite(As), axis=(-2, -1))
        As = np.where(bad[..., None, None], 0.0, As)  # unreachable: reported as NaN
        sv = np.linalg.svd(As, compute_uv=False)
        with np.errstate(invalid="ignore", divide="ignore"):
            direct = np.where(bad, np.nan, sv[..., -1] / sv[..., 0])
        inverse = np.min(np.abs(np.diagonal(B, axis1=-2, axis2=-1)), axis=-1) / (p.l * p.r)
        return direct, inverse

    def classify(self, X, theta, near=0.1, singular=1e-6):
        """Per configuration: 'regular', 'near-direct', 'near-inverse', 'direct', 'inverse'."""
        direct, inverse = self.singularity_measures(X, theta)
        out = np.full(np.shape(direct), "regular", dtype=object)
        out[np.asarray(inverse < near)] = "near-inverse"
        out[np.asarray(direct < near)] = "near-direct"
        out[np.asarray(inverse < singular)] = "inverse"
        out[np.asarray(direct < singular)] = "direct"
        return out

    # ------------------------------------------------------------------ workspace
    def workspace_map(self, xs, ys, z, phi=0.0, mode=(1, -1, 1, -1), near=0.1, singular=1e-3):
        """Grid over (x, y) at height z: codes 0 unreachable, 1 regular, 2 near-singular,
        3 singular (either kind), plus the two measures (NaN where unreachable)."""
        Xg, Yg = np.meshgrid(xs, ys, indexing="xy")
        X = np.stack([Xg, Yg, np.full_like(Xg, z), np.full_like(Xg, phi)], axis=-1)
        theta, ok = self.inverse_mode(X, mode)
        th = np.where(np.isfinite(theta), theta, 0.0)
        direct, inverse = self.singularity_measures(X, th)
        m = np.minimum(direct, inverse)
        code = np.where(ok, np.where(m < singular, 3, np.where(m < near, 2, 1)), 0)
        return code, np.where(ok, direct, np.nan), np.where(ok, inverse, np.nan)
