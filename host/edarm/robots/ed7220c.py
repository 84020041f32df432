"""The ED-7220C behind the `edarm.robots` API (metres, radians), for `edarm kin bench`, and
as exported models: a URDF and, when roboticstoolbox-python is installed, a `DHRobot`.

The numbers come from the robot TOML through `edarm.kinematics.Kinematics` (the corrected
modified-DH table of docs/kinematics.md); nothing is copied here.
"""

from __future__ import annotations

import math

import numpy as np

from ..kinematics import ARM_JOINTS, CORRECTED_DH_TABLE, Kinematics, load_kinematics, pitch_roll
from .chain import DHLink, IKResult, SerialChain, evaluate_solutions


def make_chain(kin: Kinematics | None = None) -> SerialChain:
    """The corrected Table 2.1 as a modified-DH SerialChain in metres / radians, with the
    soft limits of the config."""
    kin = kin or load_kinematics()
    links = []
    for (alpha, a, d, off), (lo, hi) in zip(kin.geometry.dh_rows(), kin.limits_deg):
        links.append(DHLink(a / 1000.0, alpha, d / 1000.0, off, qlim=(math.radians(lo), math.radians(hi))))
    return SerialChain(links, "modified", name="ed7220c")


class ED7220CSolver:
    """Closed-form IK of the ED-7220C on SE(3) targets (metres): every solution (up to 4)."""

    name = "closed-form"

    def __init__(self, kin: Kinematics | None = None):
        self.kin = kin or load_kinematics()
        self.chain = make_chain(self.kin)

    def _targets(self, Ts):
        Ts = np.asarray(Ts, dtype=float)
        p = Ts[..., :3, 3] * 1000.0
        # Base hint on the waist axis: the target's own approach direction.
        hint = np.degrees(np.arctan2(Ts[..., 1, 2], Ts[..., 0, 2]))
        Tmm = Ts.copy()
        Tmm[..., :3, 3] = p
        pitch, roll = pitch_roll(Tmm, base_ref_deg=hint)
        return p, pitch, roll, hint

    def solve_batch(self, Ts):
        """Joint solutions (N, 4, 5) rad and reachable flags (N, 4) for poses (N, 4, 4)."""
        p, pitch, roll, hint = self._targets(Ts)
        sol = self.kin.ik(p, pitch, roll, base_hint_deg=hint, collisions=False)
        return np.radians(sol.joints_deg), sol.reachable

    def solve(self, T, q_seed=None, tol=1e-5) -> IKResult:
        q, reach = self.solve_batch(np.asarray(T)[None])
        return IKResult(evaluate_solutions(self.chain, list(q[0][reach[0]]), np.asarray(T), tol, tol), solver=self.name)

    def solve_one(self, T):
        """One pose per call, the fast scalar path (no numpy dispatch): every reachable
        solution as tuples of 5 angles (rad), limits not applied."""
        return ik_scalar(self.kin, T)


def ik_scalar(kin: Kinematics, T):
    """Closed-form IK for one 4×4 pose in metres with plain floats (what a per-pose caller
    pays for numpy's per-call overhead otherwise).  Same formulas as `Kinematics.ik`."""
    g = kin.geometry
    px, py, pz = T[0][3] * 1000.0, T[1][3] * 1000.0, T[2][3] * 1000.0
    ax, ay, az = T[0][2], T[1][2], T[2][2]
    d = math.hypot(px, py)
    u = math.atan2(py, px) if d > 1e-9 else math.atan2(ay, ax)
    cu, su = math.cos(u), math.sin(u)
    psi = math.atan2(az, ax * cu + ay * su)
    roll = math.atan2(-T[0][0] * su + T[1][0] * cu, -T[0][1] * su + T[1][1] * cu)
    r4 = d - g.d5 * math.cos(psi)
    z4 = pz - g.d1 - g.d5 * math.sin(psi)
    c = (r4 * r4 + z4 * z4 - g.a2 * g.a2 - g.a3 * g.a3) / (2.0 * g.a2 * g.a3)
    if abs(c) > 1.0 + 1e-9:
        return []
    gam = math.acos(max(-1.0, min(1.0, c)))
    beta = math.atan2(g.a3 * math.sin(gam), g.a2 + g.a3 * math.cos(gam))
    out = []
    for base, alpha, ppsi, rl in (
        (u, math.atan2(z4, r4), psi, roll),
        (u + math.pi, math.atan2(z4, -r4), math.pi - psi, roll + math.pi),
    ):
        for sign in (1.0, -1.0):
            th2 = alpha + sign * beta
            out.append((base, th2, -sign * gam, ppsi - th2 + sign * gam, rl))
    return out


# ---------------------------------------------------------------------- exported models


def urdf(kin: Kinematics | None = None, name: str = "ed7220c") -> str:
    """URDF of the arm (revolute joints with the soft limits; links as cylinders sized by the
    workspace capsules when the config has them).  Each joint origin applies the modified-DH
    Rx(α_{i−1}) Tx(a_{i−1}) and then Tz(d_i), the joint turns about its z; the θ offset of
    joint 4 (−90°) is folded into that joint's origin rotation."""
    kin = kin or load_kinematics()
    ws = kin.workspace
    radius = {
        1: getattr(ws, "base_radius_mm", 50.0),
        2: getattr(ws, "upper_arm_radius_mm", 40.0),
        3: getattr(ws, "forearm_radius_mm", 35.0),
        4: getattr(ws, "gripper_radius_mm", 30.0),
        5: getattr(ws, "gripper_radius_mm", 30.0),
    }
    vel = {}
    if kin.joints is not None:
        for j in kin.joints:
            vel[j.name] = math.radians(j.motion.max_speed_cps / abs(j.counts_per_unit))
    lines = ['<?xml version="1.0"?>', f'<robot name="{name}">', '  <link name="base_link"/>']
    parent = "base_link"
    rows = kin.geometry.dh_rows()
    for i, ((alpha, a, d, off), (lo, hi), jname) in enumerate(zip(rows, kin.limits_deg, ARM_JOINTS), 1):
        child = f"link{i}"
        lines.append(
            f'  <link name="{child}"><visual><geometry><cylinder radius="{radius[i] / 1000.0:.4f}" '
            f'length="0.02"/></geometry></visual></link>'
        )
        # origin: rpy is roll α about x, then yaw off about z (URDF rpy = Rz(y) Ry(p) Rx(r));
        # xyz = Tx(a) then Tz(d) in the rotated frame: (a, -sin α d, cos α d).
        xyz = (a / 1000.0, -math.sin(alpha) * d / 1000.0, math.cos(alpha) * d / 1000.0)
        lines.append(f'  <joint name="{jname}" type="revolute">')
        lines.append(f'    <parent link="{parent}"/><child link="{child}"/>')
        lines.append(f'    <origin xyz="{xyz[0]:.6f} {xyz[1]:.6f} {xyz[2]:.6f}" rpy="{alpha:.9f} 0 {off:.9f}"/>')
        lines.append('    <axis xyz="0 0 1"/>')
        lines.append(
            f'    <limit lower="{math.radians(lo):.6f}" upper="{math.radians(hi):.6f}" effort="10" '
            f'velocity="{vel.get(jname, 1.0):.6f}"/>'
        )
        lines.append("  </joint>")
        parent = child
    lines.append('  <link name="tool"/>')
    lines.append(
        '  <joint name="tool_fixed" type="fixed"><parent link="link5"/><child link="tool"/>'
        '<origin xyz="0 0 0" rpy="0 0 0"/></joint>'
    )
    lines.append("</robot>")
    return "\n".join(lines) + "\n"


def rtb_robot(kin: Kinematics | None = None):
    """roboticstoolbox `DHRobot` of the arm (metres, radians), or ImportError saying how to
    install it (it is not a project dependency)."""
    try:
        import roboticstoolbox as rtb
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise ImportError("roboticstoolbox-python is not installed (pip install roboticstoolbox-python)") from exc
    ch = make_chain(kin)
    links = [rtb.RevoluteMDH(a=l.a, alpha=l.alpha, d=l.d, offset=l.theta_offset, qlim=list(l.qlim)) for l in ch.links]
    return rtb.DHRobot(links, name="ED-7220C")


__all__ = ["ED7220CSolver", "make_chain", "ik_scalar", "urdf", "rtb_robot", "CORRECTED_DH_TABLE"]
