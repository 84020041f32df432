"""ED-7220C forward and inverse kinematics, vectorised over any number of poses (numpy).

Conventions (docs/kinematics.md has the figure and the reasoning):

* Base frame: origin on the table under the waist axis, z up, x forward at base angle 0.
* Angles in degrees at this module's interface, millimetres for lengths.
* q = (base, shoulder, elbow, wrist_pitch, wrist_roll) = (θ1 … θ5).  At q = 0 the arm is
  stretched horizontally along +x and the gripper points along +x.  Positive base turns
  counter-clockwise seen from above; positive shoulder, elbow and wrist pitch lift (each
  relative to the previous link); positive roll turns right-handed about the gripper axis.
* Pitch ψ = angle of the gripper axis above the horizontal, measured in the vertical plane
  through the waist axis and the tool point, from the direction pointing away from the
  waist axis (paper eq. 2.23: ψ = θ2+θ3+θ4 when the tool is in front of the waist axis).
  Roll = θ5 in that case.  Both are properties of the pose, so `ik(fk(q))` contains q.
* Tool frame: z = gripper axis (approach), at q = 0 x points down and y to the left.

The paper's model (ch. 2) does not agree with itself; what we use instead:

* Table 2.1 is in Craig's modified DH form (α_{i-1}, a_{i-1}).  With α1 = -90° the shoulder
  would turn positive *downwards*, against the +130°/-35° range of Table A.3, and with
  θ4 = 0 the gripper would stand at right angles to the forearm.  Corrected table
  (`CORRECTED_DH_TABLE`): α1 = +90°, and joint 4 carries a -90° offset.
* The paper builds its A-matrices with the standard-DH formula (eq. 2.9–2.10) from this
  modified-DH table, and the printed ones (eq. 2.11–2.15) are not rigid transforms at all:
  A1, A3, A4 carry a stray -cθ in row 2, column 3, A2 a stray cθ and -cθ in row 2, A5 a
  -cθ where a 0 belongs; none has an orthonormal rotation block (tests/kinematics check
  this).  `Kinematics.a_matrices` gives the corrected A_1…A_5; their product is `fk`.
* Eq. 2.20 has pz = -s234·d5 + …, i.e. the gripper tilting down while the links tilt up for
  the same angle; no chain with parallel pitch axes does that.  Eq. 2.24 (r4 = r - d5 cψ,
  z4 = z - d5 sψ) is right, so pz = d1 + a2 s2 + a3 s23 + d5 s234 here.
* Eq. 2.27's θ3 = atan2(s² - a2² - a3², 2 a2 a3) is not the cosine law; θ3 = ∓acos(…).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from collections.abc import Mapping, Sequence

import numpy as np

from edarm_config.errors import UsageError

ARM_JOINTS = ("base", "shoulder", "elbow", "wrist_pitch", "wrist_roll")
"""Config joint names of θ1…θ5, in chain order (the gripper is not part of the chain)."""

BRANCHES = ("front-up", "front-down", "back-up", "back-down")
"""IK solution order.  front: the base points at the target (θ1 = atan2(y, x)); back: the
base points away and the arm reaches over its own top.  up: θ3 ≤ 0 (elbow above the
shoulder-wrist line when reaching forward); down: θ3 ≥ 0."""

ELBOWS = ("up", "down", "up", "down")

# Corrected Table 2.1 (modified DH, Craig): A_i = Rx(α_{i-1}) Tx(a_{i-1}) Rz(θ_i + offset) Tz(d_i).
# Rows: (α_{i-1} deg, a_{i-1} name, d_i name, θ offset deg); names refer to Geometry fields.
CORRECTED_DH_TABLE = (
    (0.0, None, "d1", 0.0),
    (90.0, None, None, 0.0),  # paper: -90 (shoulder would be positive downwards)
    (0.0, "a2", None, 0.0),
    (0.0, "a3", None, -90.0),  # paper: no offset (gripper would be at 90° to the forearm)
    (-90.0, None, "d5", 0.0),
)

_REACH_TOL = 1e-9  # relative slack on the cosine law at full stretch (rounding only)
_AXIS_TOL_MM = 1e-9  # tool point this close to the waist axis: base angle is free
_IK_BLOCK = 8192  # poses per vectorised block inside ik()


class ReachError(UsageError):
    """A pose the arm cannot take (out of reach, or every solution breaks a joint limit)."""


@dataclass(frozen=True)
class Geometry:
    """Link lengths in mm (paper Table 2.2; loaded from [geometry] in the robot TOML)."""

    d1: float
    a2: float
    a3: float
    d5: float

    @classmethod
    def from_config(cls, cfg) -> Geometry:
        g = cfg.geometry
        return cls(d1=g.d1_mm, a2=g.a2_mm, a3=g.a3_mm, d5=g.d5_mm)

    def dh_rows(self):
        """The corrected Table 2.1 with numbers: (alpha_prev_rad, a_prev, d, theta_offset_rad)."""
        val = lambda name: 0.0 if name is None else float(getattr(self, name))  # noqa: E731
        return [(math.radians(al), val(a), val(d), math.radians(off)) for al, a, d, off in CORRECTED_DH_TABLE]


@dataclass
class Pose:
    """FK result for a batch (leading axes as the input q)."""

    matrix: np.ndarray  # (..., 4, 4)
    pitch_deg: np.ndarray  # (...)
    roll_deg: np.ndarray  # (...)

    @property
    def position(self) -> np.ndarray:
        return self.matrix[..., :3, 3]

    @property
    def rotation(self) -> np.ndarray:
        return self.matrix[..., :3, :3]


@dataclass
class IKSolutions:
    """All four IK solutions per pose, in BRANCHES order.

    joints_deg (..., 4, 5); reachable (..., 4): the arm's links can reach the pose in that
    branch (ignoring limits); within_limits (..., 4): reachable and inside the soft limits;
    collision_free (..., 4): the links hit neither the table, the base column nor each other
    (`edarm.workspace`; all True without a workspace model).  `usable` = both.
    """

    joints_deg: np.ndarray
    reachable: np.ndarray
    within_limits: np.ndarray
    branches: tuple = BRANCHES
    collision_free: np.ndarray | None = None

    def __post_init__(self):
        if self.collision_free is None:
            self.collision_free = np.ones_like(self.within_limits, dtype=bool)

    @property
    def usable(self) -> np.ndarray:
        return self.within_limits & self.collision_free


def wrap_deg(angle, centre=0.0):
    """Angle(s) in degrees wrapped into [centre - 180, centre + 180)."""
    a = np.asarray(angle, dtype=float)
    return a - 360.0 * np.floor((a - centre + 180.0) / 360.0)


class Kinematics:
    """FK/IK of the ED-7220C for one geometry and one set of joint limits.

    `limits_deg` (5, 2): allowed [low, high] of θ1…θ5 in degrees.  `joints`: the five
    JointConfig objects (edarm_config) when counts conversion is wanted.
    """

    def __init__(self, geometry: Geometry, limits_deg=None, joints: Sequence | None = None, workspace=None):
        self.geometry = geometry
        self.workspace = workspace  # edarm.workspace.WorkspaceModel or None (no collision checks)
        if limits_deg is None:
            limits_deg = [[-180.0, 180.0]] * 5
        lim = np.sort(np.asarray(limits_deg, dtype=float), axis=-1)
        if lim.shape != (5, 2):
            raise ValueError(f"limits_deg must have shape (5, 2), got {lim.shape}")
        self.limits_deg = lim
        # Each angle is reported in the 360° window centred on its joint's range, so a
        # solution inside the limits is always written inside them.
        self.centre_deg = lim.mean(axis=1)
        self.joints = tuple(joints) if joints is not None else None

    @classmethod
    def from_config(cls, cfg) -> Kinematics:
        """Geometry and soft limits (encoder counts -> degrees) from a loaded robot config."""
        joints = []
        for name in ARM_JOINTS:
            try:
                j = cfg.joint(name)
            except KeyError:
                raise UsageError(
                    f"{cfg.path}: no joint {name!r}; kinematics needs joints {', '.join(ARM_JOINTS)}"
                ) from None
            if j.unit != "deg":
                raise UsageError(f"{cfg.path}: joint {name!r} has unit {j.unit!r}; kinematics needs 'deg'")
            joints.append(j)
        limits = [sorted((j.to_units(j.soft_limits[0]), j.to_units(j.soft_limits[1]))) for j in joints]
        from .workspace import WorkspaceModel

        return cls(Geometry.from_config(cfg), limits, joints, WorkspaceModel.from_config(cfg))

    # ------------------------------------------------------------------ forward
    def fk(self, q_deg) -> np.ndarray:
        """Tool pose (..., 4, 4) for joint angles q_deg (..., 5)."""
        q = np.radians(np.asarray(q_deg, dtype=float))
        if q.shape[-1:] != (5,):
            raise ValueError(f"q must have 5 joint angles on its last axis, got shape {q.shape}")
        g = self.geometry
        t1, t2, t3, t4, t5 = np.moveaxis(q, -1, 0)
        t23 = t2 + t3
        psi = t23 + t4
        c1, s1 = np.cos(t1), np.sin(t1)
        cp, sp = np.cos(psi), np.sin(psi)
        c5, s5 = np.cos(t5), np.sin(t5)
        r = g.a2 * np.cos(t2) + g.a3 * np.cos(t23) + g.d5 * cp
        z = g.d1 + g.a2 * np.sin(t2) + g.a3 * np.sin(t23) + g.d5 * sp
        T = np.zeros(q.shape[:-1] + (4, 4))
        # Tool axes in the base frame with u = (c1, s1, 0), w = (-s1, c1, 0):
        # x0 = sψ u - cψ z (roll 0), x = c5 x0 + s5 w, y = -s5 x0 + c5 w, z_tool = cψ u + sψ z.
        T[..., 0, 0] = c5 * sp * c1 - s5 * s1
        T[..., 1, 0] = c5 * sp * s1 + s5 * c1
        T[..., 2, 0] = -c5 * cp
        T[..., 0, 1] = -s5 * sp * c1 - c5 * s1
        T[..., 1, 1] = -s5 * sp * s1 + c5 * c1
        T[..., 2, 1] = s5 * cp
        T[..., 0, 2] = cp * c1
        T[..., 1, 2] = cp * s1
        T[..., 2, 2] = sp
        T[..., 0, 3] = r * c1
        T[..., 1, 3] = r * s1
        T[..., 2, 3] = z
        T[..., 3, 3] = 1.0
        return T

    def a_matrices(self, q_deg) -> np.ndarray:
        """The corrected A_1…A_5 of paper eq. 2.11–2.15 (from `CORRECTED_DH_TABLE`), shape
        (..., 5, 4, 4); their product is `fk(q)`.  Kept for checking and teaching: `fk` uses
        the closed form."""
        q = np.radians(np.asarray(q_deg, dtype=float))
        out = np.zeros(q.shape[:-1] + (5, 4, 4))
        for i, (alpha, a, d, off) in enumerate(self.geometry.dh_rows()):
            th = q[..., i] + off
            ct, st, ca, sa = np.cos(th), np.sin(th), math.cos(alpha), math.sin(alpha)
            A = out[..., i, :, :]
            A[..., 0, 0], A[..., 0, 1], A[..., 0, 3] = ct, -st, a
            A[..., 1, 0], A[..., 1, 1], A[..., 1, 2], A[..., 1, 3] = st * ca, ct * ca, -sa, -sa * d
            A[..., 2, 0], A[..., 2, 1], A[..., 2, 2], A[..., 2, 3] = st * sa, ct * sa, ca, ca * d
            A[..., 3, 3] = 1.0
        return out

    def fk_pose(self, q_deg) -> Pose:
        """FK plus the pitch and roll that `ik` takes for the same pose."""
        q = np.asarray(q_deg, dtype=float)
        T = self.fk(q)
        pitch, roll = pitch_roll(T, base_ref_deg=q[..., 0])
        return Pose(T, pitch, roll)

    # ------------------------------------------------------------------ inverse
    def ik(self, position, pitch_deg=0.0, roll_deg=0.0, base_hint_deg=None, collisions: bool = True) -> IKSolutions:
        """All IK solutions for tool positions (..., 3) [mm] with pitch and roll [deg].

        Pitch/roll broadcast against position[..., 0].  `base_hint_deg` picks the base angle
        when the tool point lies on the waist axis (any base angle then works); default 0.
        A joint whose range spans a full turn (the roll) is written as the requested angle
        when that is inside its range, so roll +180 comes back as +180 and -180 as -180.
        `collisions`: flag every solution against the workspace model (if there is one).
        """
        p = np.asarray(position, dtype=float)
        if p.shape[-1:] != (3,):
            raise ValueError(f"position must have x, y, z on its last axis, got shape {p.shape}")
        psi = np.radians(np.asarray(pitch_deg, dtype=float))
        roll = np.asarray(roll_deg, dtype=float)
        hint = np.radians(np.asarray(0.0 if base_hint_deg is None else base_hint_deg, dtype=float))
        x, y, z, psi, roll, hint = np.broadcast_arrays(p[..., 0], p[..., 1], p[..., 2], psi, roll, hint)
        shape = x.shape
        flat = [a.reshape(-1) for a in (x, y, z, psi, roll, hint)]
        n = flat[0].size
        out = np.empty((n, 4, 5))
        reachable = np.empty((n, 4), dtype=bool)
        within = np.empty((n, 4), dtype=bool)
        ws = self.workspace if collisions else None
        clear = np.ones((n, 4), dtype=bool)
        # Blocks that fit in cache: ~2x faster than one pass over a million poses.
        for a in range(0, n, _IK_BLOCK):
            b = min(a + _IK_BLOCK, n)
            reach = self._ik_block(*(f[a:b] for f in flat), out[a:b])
            reachable[a:b] = reach[:, None]
            within[a:b] = reach[:, None] & self.within_limits(out[a:b])
            if ws is not None:
                clear[a:b] = ws.clear(self.geometry, out[a:b])
        return IKSolutions(
            out.reshape(shape + (4, 5)),
            reachable.reshape(shape + (4,)),
            within.reshape(shape + (4,)),
            collision_free=clear.reshape(shape + (4,)),
        )

    def _ik_block(self, x, y, z, psi, roll, hint, out):
        """IK of 1-D arrays into out (n, 4, 5) [deg]; returns the reachable flags (n,)."""
        g = self.geometry
        d = np.hypot(x, y)
        u = np.arctan2(y, x)
        on_axis = d < _AXIS_TOL_MM
        if on_axis.any():
            u = np.where(on_axis, hint, u)
        # Wrist centre in the front plane (the back branch sees it at -r4, same height).
        r4 = d - g.d5 * np.cos(psi)
        z4 = z - g.d1 - g.d5 * np.sin(psi)
        cos_el = (r4 * r4 + z4 * z4 - (g.a2 * g.a2 + g.a3 * g.a3)) / (2.0 * g.a2 * g.a3)
        reach = np.abs(cos_el) <= 1.0 + _REACH_TOL
        gamma = np.arccos(np.clip(cos_el, -1.0, 1.0))  # |θ3|
        # Shoulder offset from the shoulder→wrist line (robust form of eq. 2.26, no 1/s).
        beta = np.arctan2(g.a3 * np.sin(gamma), g.a2 + g.a3 * np.cos(gamma))
        deg = 180.0 / math.pi
        alpha_f = np.arctan2(z4, r4) * deg
        alpha_b = np.arctan2(z4, -r4) * deg
        beta *= deg
        gamma *= deg
        u *= deg
        psi_d = psi * deg
        c = self.centre_deg

        def wrap(v, k):  # into the 360° window centred on joint k's range
            return v - 360.0 * np.floor((v - (c[k] - 180.0)) * (1.0 / 360.0))

        out[:, 0, 0] = out[:, 1, 0] = wrap(u, 0)
        out[:, 2, 0] = out[:, 3, 0] = wrap(u + 180.0, 0)
        out[:, 0, 2] = out[:, 2, 2] = wrap(-gamma, 2)
        out[:, 1, 2] = out[:, 3, 2] = wrap(gamma, 2)
        # θ4 = ψ_plane - θ2 - θ3 (eq. 2.23); the back side's plane sees pitch 180° - ψ.
        for k, (alpha, sign, plane_psi) in enumerate(
            (
                (alpha_f, 1.0, psi_d),
                (alpha_f, -1.0, psi_d),
                (alpha_b, 1.0, 180.0 - psi_d),
                (alpha_b, -1.0, 180.0 - psi_d),
            )
        ):
            th2 = alpha + sign * beta
            out[:, k, 1] = wrap(th2, 1)
            out[:, k, 3] = wrap(plane_psi - th2 + sign * gamma, 3)
        lo4, hi4 = self.limits_deg[4]
        back = np.where(roll < 0.0, roll + 180.0, roll - 180.0)
        for rows, r in (((0, 1), roll), ((2, 3), back)):
            # The requested representative when the joint can take it (roll +180 stays +180).
            w = wrap(r, 4)
            w = np.where((r >= lo4 - 1e-9) & (r <= hi4 + 1e-9), r, w)
            out[:, rows[0], 4] = out[:, rows[1], 4] = w
        return reach

    def within_limits(self, q_deg) -> np.ndarray:
        """True where every joint of q_deg (..., 5) is inside its soft limits."""
        q = np.asarray(q_deg, dtype=float)
        lo, hi = self.limits_deg[:, 0] - 1e-9, self.limits_deg[:, 1] + 1e-9
        return np.all((q >= lo) & (q <= hi), axis=-1)

    def nearest_equivalent(self, q_deg, ref_deg) -> np.ndarray:
        """q_deg (..., 5) with each joint moved by whole turns to the value nearest ref_deg
        that is inside its limits (a joint with a full-turn range, like the roll, has two
        in-limit representatives of ±180; the one the arm is nearer to is the right one)."""
        q = np.asarray(q_deg, dtype=float)
        ref = np.broadcast_to(np.asarray(ref_deg, dtype=float), q.shape)
        lo, hi = self.limits_deg[:, 0] - 1e-9, self.limits_deg[:, 1] + 1e-9
        best = q.copy()
        best_d = np.where((q >= lo) & (q <= hi), np.abs(q - ref), np.inf)
        for k in (-1.0, 1.0):
            alt = q + 360.0 * k
            d = np.where((alt >= lo) & (alt <= hi), np.abs(alt - ref), np.inf)
            take = d < best_d
            best = np.where(take, alt, best)
            best_d = np.where(take, d, best_d)
        return best

    def collision_report(self, q_deg) -> str:
        """'ok' or what one joint vector hits (table, base column, own links)."""
        if self.workspace is None:
            return "ok"
        return self.workspace.explain(self.geometry, q_deg)

    def clear(self, q_deg) -> np.ndarray:
        """True where the joint vectors (..., 5) hit nothing (always, without a model)."""
        q = np.asarray(q_deg, dtype=float)
        if self.workspace is None:
            return np.ones(q.shape[:-1], dtype=bool)
        return self.workspace.clear(self.geometry, q)

    def limit_violations(self, q_deg) -> list[str]:
        """Human-readable list of the joints of one q outside their limits."""
        out = []
        for name, v, (lo, hi) in zip(ARM_JOINTS, np.asarray(q_deg, dtype=float), self.limits_deg):
            if v < lo - 1e-9 or v > hi + 1e-9:
                out.append(f"{name} {v:.2f} deg outside [{lo:g}, {hi:g}]")
        return out

    # ------------------------------------------------------------------ differential kinematics
    def link_points(self, q_deg) -> np.ndarray:
        """Shoulder, elbow, wrist and tool points (..., 4, 3) in mm."""
        from .workspace import WorkspaceModel

        return WorkspaceModel().link_points(self.geometry, q_deg)[0]

    def jacobian(self, q_deg) -> np.ndarray:
        """Geometric Jacobian (..., 6, 5) at the tool point, closed form.

        Rows (vx, vy, vz) in mm per radian and (wx, wy, wz) in rad per radian, base frame;
        columns θ1…θ5 (per radian of each joint).  The base turns about z; shoulder, elbow and
        wrist pitch about −w with w = (−sin θ1, cos θ1, 0) (positive lifts), through the
        shoulder, elbow and wrist points; the roll about the gripper axis through the wrist
        (it does not move the tool point)."""
        q = np.asarray(q_deg, dtype=float)
        pts = self.link_points(q)
        S, E, W, P = (pts[..., k, :] for k in range(4))
        t1 = np.radians(q[..., 0])
        psi = np.radians(q[..., 1] + q[..., 2] + q[..., 3])
        c1, s1 = np.cos(t1), np.sin(t1)
        zero = np.zeros_like(c1)
        z = np.stack([zero, zero, zero + 1.0], axis=-1)
        axis_pitch = np.stack([s1, -c1, zero], axis=-1)  # −w
        a = np.stack([np.cos(psi) * c1, np.cos(psi) * s1, np.sin(psi)], axis=-1)
        J = np.zeros(q.shape[:-1] + (6, 5))
        J[..., :3, 0] = np.cross(z, P)
        J[..., 3:, 0] = z
        for k, o in ((1, S), (2, E), (3, W)):
            J[..., :3, k] = np.cross(axis_pitch, P - o)
            J[..., 3:, k] = axis_pitch
        J[..., 3:, 4] = a
        return J

    def manipulability(self, q_deg, position_only: bool = False) -> np.ndarray:
        """Yoshikawa's measure sqrt(det(J Jᵀ)) over the arm's five task directions (product
        of the five singular values of the 6×5 Jacobian; lengths in mm), or of the 3×5
        position rows.  Zero on the waist axis and at full stretch."""
        J = self.jacobian(q_deg)
        if position_only:
            J = J[..., :3, :]
        return np.prod(np.linalg.svd(J, compute_uv=False), axis=-1)

    def joint_rates(self, q_deg, twist, damping: float = 1e-3):
        """Resolved-rate IK: joint speeds (deg/s) for a tool twist (vx, vy, vz mm/s, wx, wy,
        wz rad/s) at q, by damped least squares q̇ = Jᵀ(J Jᵀ + λ²I)⁻¹ v (λ = `damping` × the
        largest singular value).  A 5-axis arm cannot produce every twist: returns (q̇, the
        residual twist it cannot produce) so the caller sees what was dropped."""
        q = np.asarray(q_deg, dtype=float).reshape(5)
        v = np.asarray(twist, dtype=float).reshape(6)
        J = self.jacobian(q)
        # Scale the angular rows to mm so both halves weigh alike (characteristic length a2).
        L = self.geometry.a2
        Ws = np.diag([1.0, 1.0, 1.0, L, L, L])
        Jw, vw = Ws @ J, Ws @ v
        U, sv, Vt = np.linalg.svd(Jw, full_matrices=False)
        lam = damping * sv[0]
        qdot = Vt.T @ ((sv / (sv * sv + lam * lam)) * (U.T @ vw))
        return np.degrees(qdot), v - J @ qdot

    def project_pose(self, T):
        """The pose the 5-axis arm can take nearest a full 6-D pose T (4×4, mm).

        The position is kept.  The gripper axis of this arm always lies in the vertical plane
        through the waist axis and the tool point, so the requested frame is turned by the
        smallest rotation that brings its approach (z) axis into that plane.  Returns
        (position, pitch_deg, roll_deg, dropped_deg): the angle of that rotation is the part
        of the orientation the arm cannot give."""
        T = np.asarray(T, dtype=float).reshape(4, 4)
        p, R = T[:3, 3], T[:3, :3]
        u_ang = math.atan2(p[1], p[0]) if math.hypot(p[0], p[1]) > _AXIS_TOL_MM else 0.0
        w = np.array([-math.sin(u_ang), math.cos(u_ang), 0.0])
        a = R[:, 2]
        a_in = a - (a @ w) * w
        n = np.linalg.norm(a_in)
        if n < 1e-12:  # approach along ±w: any in-plane direction is as near
            a_in = np.array([math.cos(u_ang), math.sin(u_ang), 0.0])
        else:
            a_in = a_in / n
        axis = np.cross(a, a_in)
        sang = np.linalg.norm(axis)
        ang = math.atan2(sang, float(a @ a_in))
        if sang > 1e-15:
            k = axis / sang
            K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
            Rot = np.eye(3) + math.sin(ang) * K + (1 - math.cos(ang)) * (K @ K)
        else:
            Rot = np.eye(3)
        Tp = np.eye(4)
        Tp[:3, :3] = Rot @ R
        Tp[:3, 3] = p
        pitch, roll = pitch_roll(Tp, base_ref_deg=math.degrees(u_ang))
        return p.copy(), float(pitch), float(roll), math.degrees(ang)

    def ik_pose(self, T) -> tuple[IKSolutions, float]:
        """IK of a full 6-D pose (4×4, mm): solutions for `project_pose(T)` and the angle (deg)
        of orientation the projection dropped (0 for any pose FK produced)."""
        p, pitch, roll, dropped = self.project_pose(T)
        return self.ik(p, pitch, roll), dropped

    # ------------------------------------------------------------------ one pose, with reasons
    def solve(
        self, position, pitch_deg=0.0, roll_deg=0.0, elbow: str | None = None, current_deg=None
    ) -> tuple[str, np.ndarray]:
        """One solution inside the limits, or ReachError saying why there is none.

        `elbow` ("up"/"down") restricts the branch; among the rest the one nearest to
        `current_deg` (largest joint move smallest) wins, else the first in BRANCHES order.
        """
        if elbow not in (None, "up", "down"):
            raise UsageError(f"elbow must be 'up' or 'down', got {elbow!r}")
        p = np.asarray(position, dtype=float).reshape(3)
        hint = None if current_deg is None else float(np.asarray(current_deg)[0])
        sol = self.ik(p, pitch_deg, roll_deg, base_hint_deg=hint)
        candidates = [k for k in range(4) if sol.usable[k] and (elbow is None or ELBOWS[k] == elbow)]
        if not candidates:
            raise ReachError(self.explain(p, pitch_deg, roll_deg, sol, elbow))
        q = sol.joints_deg
        if current_deg is not None:
            cur = np.asarray(current_deg, dtype=float)
            q = self.nearest_equivalent(q, cur)
            candidates.sort(key=lambda k: float(np.max(np.abs(q[k] - cur))))
        k = candidates[0]
        return BRANCHES[k], q[k].copy()

    def explain(self, position, pitch_deg, roll_deg, sol: IKSolutions | None = None, elbow: str | None = None) -> str:
        """One line: why (position, pitch, roll) has no usable solution."""
        g = self.geometry
        p = np.asarray(position, dtype=float).reshape(3)
        sol = sol or self.ik(p, pitch_deg, roll_deg)
        where = f"({p[0]:g}, {p[1]:g}, {p[2]:g}) mm pitch {float(pitch_deg):g} deg"
        if not sol.reachable[0]:
            psi = math.radians(float(pitch_deg))
            r4 = math.hypot(p[0], p[1]) - g.d5 * math.cos(psi)
            z4 = p[2] - g.d1 - g.d5 * math.sin(psi)
            s = math.hypot(r4, z4)
            # Unrounded (repr): "440.0 mm ... reaches 440 mm" would contradict itself.
            if s > g.a2 + g.a3:
                return (
                    f"{where} is out of reach: the wrist axis would be {s!r} mm from the "
                    f"shoulder axis ({s - (g.a2 + g.a3):.3g} mm too far), the arm reaches "
                    f"{g.a2 + g.a3:g} mm"
                )
            return (
                f"{where} is out of reach: the wrist axis would be {s!r} mm from the "
                f"shoulder axis, the arm folds to no less than {abs(g.a2 - g.a3):g} mm"
            )
        parts = []
        any_limits = False
        for k, name in enumerate(BRANCHES):
            if elbow is not None and ELBOWS[k] != elbow:
                continue
            viol = self.limit_violations(sol.joints_deg[k])
            if not viol and not sol.collision_free[k]:
                viol = [self.collision_report(sol.joints_deg[k])]
            else:
                any_limits = any_limits or bool(viol)
            parts.append(f"{name}: {', '.join(viol) or 'ok'}")
        which = f"elbow-{elbow} solution" if elbow else "solution"
        inside = (
            "inside the joint limits"
            if not (~sol.collision_free).any()
            else "inside the joint limits and clear of the table, base and links"
        )
        return f"{where}: no {which} {inside} ({'; '.join(parts)})"

    # ------------------------------------------------------------------ encoder counts
    def _need_joints(self):
        if self.joints is None:
            raise UsageError("this Kinematics has no joint config: build it with Kinematics.from_config(cfg)")
        return self.joints

    def to_counts(self, q_deg) -> np.ndarray:
        """Joint angles (..., 5) -> encoder counts (..., 5), float (JointConfig.to_counts)."""
        q = np.asarray(q_deg, dtype=float)
        return np.stack([j.to_counts(q[..., i]) for i, j in enumerate(self._need_joints())], axis=-1)

    def from_counts(self, counts) -> np.ndarray:
        """Encoder counts (..., 5) -> joint angles (..., 5) in degrees."""
        c = np.asarray(counts, dtype=float)
        return np.stack([j.to_units(c[..., i]) for i, j in enumerate(self._need_joints())], axis=-1)

    def counts_dict(self, q_deg) -> dict[str, int]:
        """One q -> {joint name: integer counts}, as the board takes them."""
        c = self.to_counts(np.asarray(q_deg, dtype=float).reshape(5))
        return {j.name: int(round(float(v))) for j, v in zip(self._need_joints(), c)}

    def angles_from_positions(self, positions: Mapping[str, int]) -> np.ndarray:
        """{joint name: counts} (e.g. Arm.positions()) -> q in degrees."""
        try:
            counts = [positions[name] for name in ARM_JOINTS]
        except KeyError as exc:
            raise UsageError(f"board reported no position for joint {exc.args[0]!r}") from None
        return self.from_counts(np.asarray(counts, dtype=float))

    def cartesian_resolution_mm(self, q_deg, counts: float = 1.0) -> float:
        """Largest tool displacement at q from `counts` encoder counts on every joint at once
        (sum over joints of |dp/dq_j| times the joint's count size): what "within encoder
        resolution" means in millimetres at this pose."""
        q = np.asarray(q_deg, dtype=float).reshape(5)
        h = 1e-4
        steps = np.eye(5) * h
        dp = (self.fk(q + steps)[:, :3, 3] - self.fk(q - steps)[:, :3, 3]) / (2 * h)  # mm/deg, (5, 3)
        return float(np.sum(np.linalg.norm(dp, axis=1) * self.resolution_deg() * counts))

    def resolution_deg(self) -> np.ndarray:
        """Degrees per encoder count, per joint (5,)."""
        return np.array([1.0 / abs(j.counts_per_unit) for j in self._need_joints()])


def pitch_roll(T, base_ref_deg=None):
    """Pitch and roll (deg) of poses T (..., 4, 4), as `Kinematics.ik` takes them.

    The reference direction is from the waist axis to the tool point; when the tool point
    is on the axis, `base_ref_deg` (the base angle) gives it (default 0).
    """
    T = np.asarray(T, dtype=float)
    px, py = T[..., 0, 3], T[..., 1, 3]
    u = np.arctan2(py, px)
    on_axis = np.hypot(px, py) < _AXIS_TOL_MM
    if np.any(on_axis):
        ref = 0.0 if base_ref_deg is None else np.radians(np.asarray(base_ref_deg, dtype=float))
        u = np.where(on_axis, ref, u)
    cu, su = np.cos(u), np.sin(u)
    a_h = T[..., 0, 2] * cu + T[..., 1, 2] * su
    pitch = np.degrees(np.arctan2(T[..., 2, 2], a_h))
    n_w = -T[..., 0, 0] * su + T[..., 1, 0] * cu
    o_w = -T[..., 0, 1] * su + T[..., 1, 1] * cu
    roll = np.degrees(np.arctan2(n_w, o_w))
    return pitch, roll


def load_kinematics(config_path=None) -> Kinematics:
    """Kinematics of the robot TOML (default config/ed7220c.toml); config errors -> UsageError."""
    from edarm_config import DEFAULT_CONFIG, ConfigError, load_config

    try:
        cfg = load_config(config_path or DEFAULT_CONFIG)
    except ConfigError as exc:
        raise UsageError(str(exc)) from exc
    return Kinematics.from_config(cfg)
