"""Generic serial chain: Denavit-Hartenberg links, vectorised FK and geometric Jacobian,
and the result types every solver in `edarm.robots` returns.

Conventions
-----------
* ``convention="standard"`` (Denavit-Hartenberg 1955, as in most papers):
  ``A_i = Rz(theta_i) Tz(d_i) Tx(a_i) Rx(alpha_i)``; joint i turns about z_{i-1}.
* ``convention="modified"`` (Craig): ``A_i = Rx(alpha_{i-1}) Tx(a_{i-1}) Rz(theta_i) Tz(d_i)``;
  each link's ``a``/``alpha`` are then the *previous* link's values, joint i turns about z_i.
* A revolute joint adds q to ``theta_offset``; a prismatic joint adds q to ``d``.
* All arrays broadcast over leading batch axes: ``q`` of shape (..., n) gives ``fk`` of
  shape (..., 4, 4) and ``jacobian`` of shape (..., 6, n) with rows (v_x, v_y, v_z, w_x, w_y,
  w_z) in the base frame, the linear part taken at the tool-frame origin.
* Units: metres and radians.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterable, Sequence

import numpy as np

REVOLUTE = "revolute"
PRISMATIC = "prismatic"


@dataclasses.dataclass(frozen=True)
class DHLink:
    """One joint + link. ``qlim`` bounds the joint variable q (rad or m), not theta."""

    a: float
    alpha: float
    d: float
    theta_offset: float = 0.0
    kind: str = REVOLUTE
    qlim: tuple[float, float] = (-math.pi, math.pi)

    def __post_init__(self):
        if self.kind not in (REVOLUTE, PRISMATIC):
            raise ValueError(f"DHLink kind must be 'revolute' or 'prismatic', not {self.kind!r}")
        lo, hi = self.qlim
        if not lo <= hi:
            raise ValueError(f"DHLink qlim must be (lo, hi) with lo <= hi, got {self.qlim}")


def _rot_trans(ct, st, ca, sa, a, d, convention):
    """Stack DH transforms from broadcast arrays of cos/sin theta, cos/sin alpha, a, d."""
    shape = np.broadcast(ct, st, ca, sa, a, d).shape
    T = np.zeros(shape + (4, 4))
    if convention == "standard":
        T[..., 0, 0] = ct
        T[..., 0, 1] = -st * ca
        T[..., 0, 2] = st * sa
        T[..., 0, 3] = a * ct
        T[..., 1, 0] = st
        T[..., 1, 1] = ct * ca
        T[..., 1, 2] = -ct * sa
        T[..., 1, 3] = a * st
        T[..., 2, 1] = sa
        T[..., 2, 2] = ca
        T[..., 2, 3] = d
    else:  # modified
        T[..., 0, 0] = ct
        T[..., 0, 1] = -st
        T[..., 0, 3] = a
        T[..., 1, 0] = st * ca
        T[..., 1, 1] = ct * ca
        T[..., 1, 2] = -sa
        T[..., 1, 3] = -sa * d
        T[..., 2, 0] = st * sa
        T[..., 2, 1] = ct * sa
        T[..., 2, 2] = ca
        T[..., 2, 3] = ca * d
    T[..., 3, 3] = 1.0
    return T


class SerialChain:
    """A serial manipulator described by DH links, with optional fixed base and tool frames."""

    def __init__(
        self,
        links: Sequence[DHLink],
        convention: str = "standard",
        base: np.ndarray | None = None,
        tool: np.ndarray | None = None,
        name: str = "chain",
    ):
        if convention not in ("standard", "modified"):
            raise ValueError(f"convention must be 'standard' or 'modified', not {convention!r}")
        if not links:
            raise ValueError("a SerialChain needs at least one link")
        self.links = tuple(links)
        self.convention = convention
        self.name = name
        self.base = np.eye(4) if base is None else np.asarray(base, dtype=float)
        self.tool = np.eye(4) if tool is None else np.asarray(tool, dtype=float)
        self.n = len(self.links)
        self._a = np.array([l.a for l in self.links])
        self._alpha = np.array([l.alpha for l in self.links])
        self._d = np.array([l.d for l in self.links])
        self._offset = np.array([l.theta_offset for l in self.links])
        self._prismatic = np.array([l.kind == PRISMATIC for l in self.links])
        self.qlim = np.array([l.qlim for l in self.links], dtype=float)

    # ------------------------------------------------------------------ kinematics
    def _check_q(self, q) -> np.ndarray:
        q = np.asarray(q, dtype=float)
        if q.shape[-1:] != (self.n,):
            raise ValueError(f"{self.name}: q must have last axis {self.n}, got shape {q.shape}")
        return q

    def link_transforms(self, q) -> np.ndarray:
        """Per-link transforms A_1..A_n, shape (..., n, 4, 4)."""
        q = self._check_q(q)
        theta = self._offset + np.where(self._prismatic, 0.0, q)
        d = self._d + np.where(self._prismatic, q, 0.0)
        return _rot_trans(
            np.cos(theta), np.sin(theta), np.cos(self._alpha), np.sin(self._alpha), self._a, d, self.convention
        )

    def fk_all(self, q) -> np.ndarray:
        """Frames 0..n in the world (base applied; tool not applied), shape (..., n+1, 4, 4)."""
        A = self.link_transforms(q)
        frames = np.empty(A.shape[:-3] + (self.n + 1, 4, 4))
        frames[..., 0, :, :] = self.base
        for i in range(self.n):
            frames[..., i + 1, :, :] = frames[..., i, :, :] @ A[..., i, :, :]
        return frames

    def fk(self, q) -> np.ndarray:
        """Tool pose in the world, shape (..., 4, 4)."""
        return self.fk_all(q)[..., -1, :, :] @ self.tool

    def jacobian(self, q) -> np.ndarray:
        """Geometric Jacobian in the world frame at the tool origin, shape (..., 6, n)."""
        return self.fk_jacobian(q)[1]

    def fk_jacobian(self, q):
        """(tool pose (..., 4, 4), Jacobian (..., 6, n)) from one pass over the links."""
        frames = self.fk_all(q)
        T_tool = frames[..., -1, :, :] @ self.tool
        p_tool = T_tool[..., :3, 3]
        # Joint i's axis: z of frame i-1 (standard) or of frame i (modified).
        axis_frames = frames[..., :-1, :, :] if self.convention == "standard" else frames[..., 1:, :, :]
        z = axis_frames[..., :3, 2]  # (..., n, 3)
        o = axis_frames[..., :3, 3]  # (..., n, 3)
        lin_rev = np.cross(z, p_tool[..., None, :] - o)
        prism = self._prismatic[:, None]
        lin = np.where(prism, z, lin_rev)
        ang = np.where(prism, 0.0, z)
        J = np.concatenate([np.swapaxes(lin, -1, -2), np.swapaxes(ang, -1, -2)], axis=-2)
        return T_tool, J

    def singular_values(self, q, rows: slice | None = None) -> np.ndarray:
        """Singular values of J (or of the selected rows), descending, shape (..., min(6, n))."""
        J = self.jacobian(q)
        if rows is not None:
            J = J[..., rows, :]
        return np.linalg.svd(J, compute_uv=False)

    def manipulability(self, q, rows: slice | None = None) -> np.ndarray:
        """Yoshikawa's measure sqrt(det(J Jᵀ)) = product of the singular values."""
        return np.prod(self.singular_values(q, rows), axis=-1)

    def sigma_min(self, q, rows: slice | None = None) -> np.ndarray:
        """Smallest singular value of J (or of the selected task rows, e.g. slice(0, 3))."""
        return self.singular_values(q, rows)[..., -1]

    # ------------------------------------------------------------------ limits & sampling
    def within_limits(self, q, tol: float = 1e-9) -> np.ndarray:
        q = self._check_q(q)
        return np.all((q >= self.qlim[:, 0] - tol) & (q <= self.qlim[:, 1] + tol), axis=-1)

    def random_q(self, rng: np.random.Generator, count: int | None = None) -> np.ndarray:
        """Uniform samples inside the joint limits, shape (count, n) or (n,)."""
        size = (self.n,) if count is None else (count, self.n)
        return rng.uniform(self.qlim[:, 0], self.qlim[:, 1], size=size)


# ---------------------------------------------------------------------- pose helpers
def rot_x(t):
    c, s = math.cos(t), math.sin(t)
    return np.array([[1, 0, 0, 0], [0, c, -s, 0], [0, s, c, 0], [0, 0, 0, 1.0]])


def rot_y(t):
    c, s = math.cos(t), math.sin(t)
    return np.array([[c, 0, s, 0], [0, 1, 0, 0], [-s, 0, c, 0], [0, 0, 0, 1.0]])


def rot_z(t):
    c, s = math.cos(t), math.sin(t)
    return np.array([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]])


def transl(x, y, z):
    T = np.eye(4)
    T[:3, 3] = (x, y, z)
    return T


def rotation_angle(R) -> np.ndarray:
    """Angle of a rotation matrix (..., 3, 3), robust near 0 and pi."""
    R = np.asarray(R)
    skew = np.stack([R[..., 2, 1] - R[..., 1, 2], R[..., 0, 2] - R[..., 2, 0], R[..., 1, 0] - R[..., 0, 1]], axis=-1)
    s = 0.5 * np.linalg.norm(skew, axis=-1)
    c = 0.5 * (np.trace(R, axis1=-2, axis2=-1) - 1.0)
    return np.arctan2(s, c)


def pose_error(T_actual, T_target):
    """(position error m, orientation error rad) between poses, broadcasting."""
    T_actual = np.asarray(T_actual)
    T_target = np.asarray(T_target)
    dp = np.linalg.norm(T_actual[..., :3, 3] - T_target[..., :3, 3], axis=-1)
    dR = np.swapaxes(T_actual[..., :3, :3], -1, -2) @ T_target[..., :3, :3]
    return dp, rotation_angle(dR)


def pose_error_vector(T_actual, T_target) -> np.ndarray:
    """6-vector (dp, dphi) in the world frame so that J·dq ≈ error drives T_actual to T_target."""
    dp = T_target[..., :3, 3] - T_actual[..., :3, 3]
    Ra, Rt = T_actual[..., :3, :3], T_target[..., :3, :3]
    # 0.5 Σ n_a × n_t (Siciliano's orientation error), exact direction, fine near target.
    dphi = 0.5 * sum(np.cross(Ra[..., :, k], Rt[..., :, k]) for k in range(3))
    return np.concatenate([dp, dphi], axis=-1)


def wrap_angle(x):
    """Wrap to (-pi, pi]."""
    return np.pi - np.mod(np.pi - np.asarray(x, dtype=float), 2 * np.pi)


def wrap_into_limits(chain: SerialChain, q) -> np.ndarray:
    """Shift revolute joints by ±2π where that brings them inside their limits."""
    q = np.array(q, dtype=float)
    for i, link in enumerate(chain.links):
        if link.kind != REVOLUTE:
            continue
        lo, hi = chain.qlim[i]
        for shift in (0.0, 2 * np.pi, -2 * np.pi):
            cand = q[..., i] + shift
            ok = (cand >= lo - 1e-12) & (cand <= hi + 1e-12)
            inside = (q[..., i] >= lo - 1e-12) & (q[..., i] <= hi + 1e-12)
            q[..., i] = np.where(ok & ~inside, cand, q[..., i])
    return q


# ---------------------------------------------------------------------- solver results
@dataclasses.dataclass
class IKSolution:
    """One solution with the figures a planner needs to choose between solutions."""

    q: np.ndarray
    within_limits: bool
    sigma_min: float
    manipulability: float
    position_error: float
    orientation_error: float


@dataclasses.dataclass
class IKResult:
    """Every solution a solver found for one target (empty list: none found)."""

    solutions: list[IKSolution]
    solver: str = ""
    iterations: int = 0
    info: dict = dataclasses.field(default_factory=dict)

    @property
    def success(self) -> bool:
        return bool(self.solutions)

    def feasible(self) -> list[IKSolution]:
        return [s for s in self.solutions if s.within_limits]

    def nearest(self, q_prev, only_within_limits: bool = True) -> IKSolution | None:
        """Solution closest to q_prev (revolute differences wrapped), limits respected."""
        pool = self.feasible() if only_within_limits else self.solutions
        if not pool:
            return None
        q_prev = np.asarray(q_prev, dtype=float)
        return min(pool, key=lambda s: float(np.linalg.norm(wrap_angle(s.q - q_prev))))


def evaluate_solutions(
    chain: SerialChain,
    qs: Iterable,
    target: np.ndarray,
    tol_position: float = 1e-6,
    tol_orientation: float = 1e-6,
    dedupe_tol: float = 1e-6,
) -> list[IKSolution]:
    """Check candidate joint vectors against the target, drop duplicates and misses, and
    attach limit flags, σmin and manipulability. Shared by all serial-chain solvers."""
    qs = [np.asarray(q, dtype=float) for q in qs]
    if not qs:
        return []
    Q = wrap_into_limits(chain, np.array(qs))
    T = chain.fk(Q)
    ep, eo = pose_error(T, target)
    keep = (ep <= tol_position) & (eo <= tol_orientation) & np.all(np.isfinite(Q), axis=-1)
    Q, ep, eo = Q[keep], ep[keep], eo[keep]
    if not len(Q):
        return []
    sv = chain.singular_values(Q)
    lim = chain.within_limits(Q)
    out: list[IKSolution] = []
    for i in range(len(Q)):
        if any(np.linalg.norm(wrap_angle(Q[i] - s.q)) < dedupe_tol for s in out):
            continue
        out.append(
            IKSolution(
                q=Q[i],
                within_limits=bool(lim[i]),
                sigma_min=float(sv[i, -1]),
                manipulability=float(np.prod(sv[i])),
                position_error=float(ep[i]),
                orientation_error=float(eo[i]),
            )
        )
    return out


def dls_pinv(J: np.ndarray, epsilon: float, lambda_max: float):
    """Damped pseudo-inverse with damping from the smallest singular value.

    λ² = (1 − (σmin/ε)²)·λmax² when σmin < ε, else 0;  J# = Σ σi/(σi²+λ²) vi uiᵀ.
    Returns (J#, σmin, λ). With lambda_max = 0 it is the plain pseudo-inverse.
    """
    U, s, Vt = np.linalg.svd(J, full_matrices=False)
    smin = float(s[-1])
    lam2 = (1.0 - (smin / epsilon) ** 2) * lambda_max**2 if smin < epsilon else 0.0
    denom = s**2 + lam2
    with np.errstate(divide="ignore", invalid="ignore"):
        gain = np.where(denom > 1e-300, s / denom, 0.0)
    return (Vt.T * gain) @ U.T, smin, math.sqrt(lam2)


def newton_ik(
    chain: SerialChain,
    target: np.ndarray,
    q0,
    tol: float = 1e-5,
    max_iter: int = 100,
    damping: float = 0.0,
    step_limit: float = 0.5,
):
    """Pseudo-inverse (or fixed-damping) Newton-Raphson on the full pose.

    Returns (q, converged, iterations). Convergence: position error and orientation
    error both ≤ tol. Used as the numerical baseline and for multi-start searches.
    """
    q = np.array(q0, dtype=float)
    eye = np.eye(6)
    for it in range(max_iter):
        T, J = chain.fk_jacobian(q)
        e = pose_error_vector(T, target)
        ep, eo = pose_error(T, target)
        if ep <= tol and eo <= tol:
            return q, True, it
        if damping > 0:
            dq = J.T @ np.linalg.solve(J @ J.T + damping**2 * eye, e)
        else:
            dq = np.linalg.lstsq(J, e, rcond=None)[0]
        norm = np.linalg.norm(dq)
        if norm > step_limit:
            dq *= step_limit / norm
        q = q + dq
    T = chain.fk(q)
    ep, eo = pose_error(T, target)
    return q, bool(ep <= tol and eo <= tol), max_iter
