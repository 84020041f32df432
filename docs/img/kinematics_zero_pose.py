"""Draw docs/img/kinematics_zero_pose.png: the ED-7220C zero pose and each joint's positive
direction, in the convention of edarm.kinematics (docs/kinematics.md).

    .venv/bin/python docs/img/kinematics_zero_pose.py

Link lengths come from config/ed7220c.toml and the poses from edarm.kinematics itself, so the
figure shows what the code computes.
"""

import pathlib
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from edarm.kinematics import load_kinematics  # noqa: E402

OUT = pathlib.Path(__file__).with_suffix(".png")


def joint_points(kin, q):
    """Waist foot, shoulder, elbow, wrist, tool points of q in the arm plane (r, z)."""
    g = kin.geometry
    t2, t23, t234 = np.radians([q[1], q[1] + q[2], q[1] + q[2] + q[3]])
    pts = [(0.0, 0.0), (0.0, g.d1)]
    pts.append((pts[-1][0] + g.a2 * np.cos(t2), pts[-1][1] + g.a2 * np.sin(t2)))
    pts.append((pts[-1][0] + g.a3 * np.cos(t23), pts[-1][1] + g.a3 * np.sin(t23)))
    pts.append((pts[-1][0] + g.d5 * np.cos(t234), pts[-1][1] + g.d5 * np.sin(t234)))
    tool = kin.fk(q)[:3, 3]  # the drawing must agree with FK
    assert (
        abs(
            np.hypot(tool[0], tool[1])
            * np.sign(np.cos(np.radians(q[0])) * tool[0] + np.sin(np.radians(q[0])) * tool[1])
            - pts[-1][0]
        )
        < 1e-6
    )
    assert abs(tool[2] - pts[-1][1]) < 1e-6
    return np.array(pts)


def arc(ax, centre, radius, a0, a1, colour="tab:red", lw=1.5):
    """Arc from angle a0 to a1 (deg, counter-clockwise if a1 > a0) with an arrow head at a1."""
    t = np.radians(np.linspace(a0, a1, 50))
    x, y = centre[0] + radius * np.cos(t), centre[1] + radius * np.sin(t)
    ax.plot(x[:-2], y[:-2], color=colour, lw=lw)
    ax.annotate(
        "", (x[-1], y[-1]), (x[-4], y[-4]), arrowprops=dict(arrowstyle="-|>", color=colour, lw=lw, mutation_scale=12)
    )


def arrow(ax, start, end, colour):
    ax.annotate("", end, start, arrowprops=dict(arrowstyle="-|>", color=colour, lw=1.5, mutation_scale=12))


def draw_arm(ax, pts, colour, label, lw=4):
    ax.plot(pts[:, 0], pts[:, 1], "-", color=colour, lw=lw, solid_capstyle="round", label=label)
    ax.plot(pts[1:4, 0], pts[1:4, 1], "o", color="k", ms=5)


def main() -> int:
    kin = load_kinematics()
    g = kin.geometry
    fig, (side, top, ex) = plt.subplots(1, 3, figsize=(17, 6), gridspec_kw={"width_ratios": [1.35, 1, 1.1]})
    red, green = "tab:red", "tab:green"

    # ---- (a) side view of the zero pose, positive directions
    zero = joint_points(kin, [0, 0, 0, 0, 0])
    draw_arm(side, zero, "tab:blue", "zero pose q = (0, 0, 0, 0, 0)")
    side.plot([-70, 70], [0, 0], "k-", lw=6)
    shoulder, elbow, wrist, tool = zero[1], zero[2], zero[3], zero[4]
    for centre, r, text, dy in (
        (shoulder, 70, "+θ2 shoulder", 95),
        (elbow, 60, "+θ3 elbow", 95),
        (wrist, 55, "+θ4 wrist pitch", 95),
    ):
        arc(side, centre, r, 8, 70)
        side.text(centre[0] + 10, centre[1] + dy, text, color=red, fontsize=9, ha="center")
    side.text(
        tool[0] - 110,
        tool[1] - 190,
        "+θ5 wrist roll:\nright-handed about\nthe gripper axis (z tool)",
        color=red,
        fontsize=9,
        ha="center",
    )
    # tool frame at zero: z forward, x down, y into the page (view from -y)
    arrow(side, tool, tool + [70, 0], green)
    arrow(side, tool, tool + [0, -70], green)
    side.plot(*tool, marker="o", ms=11, mfc="white", mec=green)
    side.plot(*tool, marker="x", ms=7, color=green)
    side.text(tool[0] + 72, tool[1] - 5, "z", color=green, fontsize=10, va="center")
    side.text(tool[0] + 6, tool[1] - 82, "x", color=green, fontsize=10)
    side.text(tool[0] - 8, tool[1] + 25, "y (into page)", color=green, fontsize=8, ha="center")
    side.text((-110), g.d1 / 2, f"d1 = {g.d1:g}", fontsize=9, rotation=90, va="center")
    for (a, b), name in zip(
        ((shoulder, elbow), (elbow, wrist), (wrist, tool)), (f"a2 = {g.a2:g}", f"a3 = {g.a3:g}", f"d5 = {g.d5:g}")
    ):
        side.text((a[0] + b[0]) / 2, a[1] - 35, name, ha="center", fontsize=9)
    side.set_title(
        "(a) side view from -y: x forward, z up, y into the page.\n"
        "Arm stretched along +x; shoulder, elbow, wrist pitch lift when positive",
        fontsize=9,
    )
    side.set_xlabel("x [mm]")
    side.set_ylabel("z [mm]")
    side.set_aspect("equal")
    side.grid(True, alpha=0.3)
    side.legend(loc="upper right", fontsize=8)
    side.set_xlim(-140, 720)
    side.set_ylim(-40, 620)

    # ---- (b) top view: base
    reach = g.a2 + g.a3 + g.d5
    top.plot([0, reach], [0, 0], "-", color="tab:blue", lw=4, solid_capstyle="round")
    lo, hi = kin.limits_deg[0]
    a = np.radians(np.linspace(lo, hi, 200))
    rr = 0.4 * reach
    top.plot(rr * np.cos(a), rr * np.sin(a), "-", color="0.6", lw=1)
    for ang in (lo, hi):
        top.plot([0, rr * np.cos(np.radians(ang))], [0, rr * np.sin(np.radians(ang))], ":", color="0.6")
        top.text(
            1.2 * rr * np.cos(np.radians(ang)),
            1.2 * rr * np.sin(np.radians(ang)),
            f"{ang:+g}°",
            fontsize=8,
            color="0.35",
            ha="center",
            va="center",
        )
    top.text(-1.55 * rr, 0, "base limits\n(config)", fontsize=8, color="0.35", va="center", ha="center")
    arc(top, (0, 0), 130, 8, 75)
    top.text(150, 150, "+θ1 base\n(counter-clockwise\nseen from above)", color=red, fontsize=9)
    arrow(top, (0, 0), (reach + 70, 0), "k")
    top.text(reach + 75, -12, "x", fontsize=10)
    arrow(top, (0, 0), (0, 230), "k")
    top.text(10, 235, "y", fontsize=10)
    top.plot(0, 0, "ko", ms=8)
    top.set_title("(b) top view: base angle from +x", fontsize=9)
    top.set_aspect("equal")
    top.set_xlim(-480, 720)
    top.set_ylim(-460, 460)
    top.grid(True, alpha=0.3)
    top.set_xlabel("x [mm]")
    top.set_ylabel("y [mm]")

    # ---- (c) a bent pose: the angles, the pitch, and both elbow solutions of the same pose
    q = np.array([0.0, 30.0, -75.0, -45.0, 0.0])
    pose = kin.fk_pose(q)
    sol = kin.ik(pose.position, pose.pitch_deg, pose.roll_deg)
    up, down = sol.joints_deg[0], sol.joints_deg[1]
    p_up, p_dn = joint_points(kin, up), joint_points(kin, down)
    draw_arm(ex, p_up, "tab:blue", f"front-up   q = ({', '.join(f'{v:.0f}' for v in up)})", lw=3)
    draw_arm(ex, p_dn, "tab:orange", f"front-down q = ({', '.join(f'{v:.0f}' for v in down)})", lw=3)
    ex.plot([-70, 70], [0, 0], "k-", lw=6)
    s, e, w, t = p_up[1], p_up[2], p_up[3], p_up[4]
    t2, t3, t4 = up[1], up[2], up[3]
    ex.plot([s[0], s[0] + 110], [s[1], s[1]], ":", color="0.5")
    arc(ex, s, 80, 0, t2, colour="0.25", lw=1)
    ex.text(s[0] + 90, s[1] + 18, f"θ2 = {t2:.0f}°", fontsize=8)
    d = (e - s) / np.linalg.norm(e - s)
    ex.plot([e[0], e[0] + 90 * d[0]], [e[1], e[1] + 90 * d[1]], ":", color="0.5")
    arc(ex, e, 60, t2, t2 + t3, colour="0.25", lw=1)
    ex.text(e[0] + 45, e[1] + 30, f"θ3 = {t3:.0f}°", fontsize=8)
    d = (w - e) / np.linalg.norm(w - e)
    ex.plot([w[0], w[0] + 80 * d[0]], [w[1], w[1] + 80 * d[1]], ":", color="0.5")
    arc(ex, w, 50, t2 + t3, t2 + t3 + t4, colour="0.25", lw=1)
    ex.text(w[0] + 40, w[1] - 10, f"θ4 = {t4:.0f}°", fontsize=8)
    ex.plot([w[0], w[0] + 120], [w[1], w[1]], ":", color=red)
    arc(ex, w, 95, 0, float(pose.pitch_deg), colour=red, lw=1)
    ex.text(w[0] + 100, w[1] - 75, f"pitch ψ = θ2+θ3+θ4\n= {float(pose.pitch_deg):.0f}°", color=red, fontsize=8)
    ex.plot(*t, "k*", ms=10)
    ex.set_title(
        "(c) one pose, both elbow solutions (ik returns both;\nup: θ3 ≤ 0).  Pitch is measured from the horizontal",
        fontsize=9,
    )
    ex.set_aspect("equal")
    ex.grid(True, alpha=0.3)
    ex.legend(loc="upper right", fontsize=7)
    ex.set_xlim(-120, 620)
    ex.set_ylim(-40, 720)
    ex.set_xlabel("x [mm]")
    ex.set_ylabel("z [mm]")

    fig.suptitle("ED-7220C kinematic convention of edarm (docs/kinematics.md)", fontsize=11)
    fig.tight_layout()
    tmp = OUT.with_name("." + OUT.name + ".tmp")
    fig.savefig(tmp, dpi=100, format="png")
    tmp.replace(OUT)  # whole file or nothing
    print(OUT)
    return 0


if __name__ == "__main__":
    sys.exit(main())
