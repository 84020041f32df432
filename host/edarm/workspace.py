"""What the ED-7220C must not hit: the table, its own base column, its own links.

The model is deliberately simple and conservative (docs/kinematics.md, "Workspace"): every
moving link is a capsule (a segment with a radius) on the kinematic chain, the base column
is a vertical capsule on the waist axis, and the table is the plane z = table_z_mm.  A joint
vector is *clear* when

* every link capsule stays at least `clearance_mm` above the table (the gripper capsule's
  rounded end ends exactly at the tool point, so "the tool touches the table" is z = 0 at
  pitch -90, and a horizontal gripper needs its radius of room below the tool point);
* the gripper does not come within `clearance_mm` of the upper arm or of the base column,
  and the forearm not of the base column (adjacent links share a joint and are skipped).

Numbers come from `[workspace]` in the robot TOML.  Everything is vectorised over any
batch of joint vectors, so IK can flag all solutions of a million poses at once.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

CHECKS = ("table", "gripper-upper_arm", "gripper-base", "forearm-base")
"""Order of the per-check distances returned by `WorkspaceModel.margins`."""


@dataclass(frozen=True)
class WorkspaceModel:
    """Collision geometry in mm ([workspace] of the robot TOML)."""

    table_z_mm: float = 0.0
    clearance_mm: float = 2.0
    base_radius_mm: float = 100.0
    base_height_mm: float = 300.0
    upper_arm_radius_mm: float = 40.0
    forearm_radius_mm: float = 35.0
    gripper_radius_mm: float = 30.0

    @classmethod
    def from_config(cls, cfg) -> WorkspaceModel | None:
        ws = getattr(cfg, "workspace", None)
        if ws is None:
            return None
        return cls(**{f: getattr(ws, f) for f in cls.__dataclass_fields__})

    # ------------------------------------------------------------------ geometry
    def link_points(self, geometry, q_deg):
        """Shoulder, elbow, wrist and tool points (..., 4, 3) and the approach (..., 3)."""
        q = np.radians(np.asarray(q_deg, dtype=float))
        t1, t2, t3, t4 = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
        t23 = t2 + t3
        psi = t23 + t4
        c1, s1 = np.cos(t1), np.sin(t1)
        g = geometry
        r_e, z_e = g.a2 * np.cos(t2), g.d1 + g.a2 * np.sin(t2)
        r_w, z_w = r_e + g.a3 * np.cos(t23), z_e + g.a3 * np.sin(t23)
        cp, sp = np.cos(psi), np.sin(psi)
        r_p, z_p = r_w + g.d5 * cp, z_w + g.d5 * sp
        shape = q.shape[:-1]
        pts = np.empty(shape + (4, 3))
        for k, (r, z) in enumerate(((0.0, g.d1), (r_e, z_e), (r_w, z_w), (r_p, z_p))):
            pts[..., k, 0] = r * c1
            pts[..., k, 1] = r * s1
            pts[..., k, 2] = z
        approach = np.stack([cp * c1, cp * s1, sp], axis=-1)
        return pts, approach

    def margins(self, geometry, q_deg) -> np.ndarray:
        """Signed free distance (mm) per check in CHECKS order, (..., 4); < 0 = collision
        (the clearance is already subtracted)."""
        pts, a = self.link_points(geometry, q_deg)
        S, E, W, P = (pts[..., k, :] for k in range(4))
        rg = self.gripper_radius_mm
        # The gripper capsule's end sphere ends at the tool point.
        Pg = P - min(rg, geometry.d5) * a
        c = self.clearance_mm
        tz = self.table_z_mm
        low = np.minimum(
            np.minimum(E[..., 2] - self.upper_arm_radius_mm, np.minimum(E[..., 2], W[..., 2]) - self.forearm_radius_mm),
            np.minimum(W[..., 2], Pg[..., 2]) - rg,
        )
        table = low - tz - c
        grip_upper = _segment_distance(W, Pg, S, E) - rg - self.upper_arm_radius_mm - c
        base_top = np.zeros_like(S)
        base_top[..., 2] = self.base_height_mm
        base_bot = np.zeros_like(S)
        base_bot[..., 2] = tz
        grip_base = _segment_distance(W, Pg, base_bot, base_top) - rg - self.base_radius_mm - c
        fore_base = _segment_distance(E, W, base_bot, base_top) - self.forearm_radius_mm - self.base_radius_mm - c
        return np.stack([table, grip_upper, grip_base, fore_base], axis=-1)

    def clear(self, geometry, q_deg) -> np.ndarray:
        """True where q_deg (..., 5) hits nothing."""
        return np.all(self.margins(geometry, q_deg) >= -1e-9, axis=-1)

    def explain(self, geometry, q_deg) -> str:
        """'ok' or what one q hits, e.g. 'tool 22.0 mm below the table'."""
        m = self.margins(geometry, np.asarray(q_deg, dtype=float).reshape(5))
        out = []
        for name, v in zip(CHECKS, m):
            if v >= -1e-9:
                continue
            depth = -float(v)
            if name == "table":
                out.append(f"{depth:.1f} mm into the table (clearance {self.clearance_mm:g} mm)")
            else:
                a, b = name.split("-")
                b = {"upper_arm": "the upper arm", "base": "the base column"}[b]
                out.append(f"{a} {depth:.1f} mm into {b}")
        return "; ".join(out) or "ok"


def _dot(u, v):
    return u[..., 0] * v[..., 0] + u[..., 1] * v[..., 1] + u[..., 2] * v[..., 2]


def _segment_distance(p0, p1, q0, q1):
    """Shortest distance between segments p0-p1 and q0-q1 (both of non-zero length),
    vectorised over leading axes (closest points clamped to both segments)."""
    d1, d2, r = p1 - p0, q1 - q0, p0 - q0
    a, e, f, c, b = _dot(d1, d1), _dot(d2, d2), _dot(d2, r), _dot(d1, r), _dot(d1, d2)
    denom = a * e - b * b
    parallel = denom <= 1e-12 * a * e
    s = np.where(parallel, 0.0, np.clip((b * f - c * e) / np.where(parallel, 1.0, denom), 0.0, 1.0))
    t = (b * s + f) / e
    t_c = np.clip(t, 0.0, 1.0)
    # t outside [0, 1]: clamp it and recompute s for that end.
    s = np.where(t != t_c, np.clip((t_c * b - c) / a, 0.0, 1.0), s)
    diff = r + d1 * s[..., None] - d2 * t_c[..., None]
    return np.sqrt(_dot(diff, diff))


__all__ = ["CHECKS", "WorkspaceModel"]
