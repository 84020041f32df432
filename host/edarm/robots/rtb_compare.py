"""Run roboticstoolbox-python's numerical IK on poses given by `edarm kin bench`.

Standalone on purpose: it runs under a *separate* interpreter that has
roboticstoolbox-python installed (never the project venv). Input on stdin, JSON:
  {"tol": 1e-5, "robots": [{"robot", "convention", "links": [{"a", "alpha", "d", "offset",
   "kind", "qlim"}], "poses": [[16 floats], ...], "seeds": [[n floats], ...]}]}
Output on stdout, JSON: {"rtb_version", "robots": [rows like kin bench's]}.
"""

import json
import sys
import time

import numpy as np


def build(robot):
    import roboticstoolbox as rtb

    links = []
    for L in robot["links"]:
        kw = dict(a=L["a"], alpha=L["alpha"], offset=L["offset"], qlim=L["qlim"])
        if robot["convention"] == "modified":
            cls = rtb.PrismaticMDH if L["kind"] == "prismatic" else rtb.RevoluteMDH
        else:
            cls = rtb.PrismaticDH if L["kind"] == "prismatic" else rtb.RevoluteDH
        if L["kind"] == "prismatic":
            kw["theta"] = L["offset"]
            kw["offset"] = L["d"]  # rtb adds a prismatic link's offset to q
        else:
            kw["d"] = L["d"]
        links.append(cls(**kw))
    return rtb.DHRobot(links, name=robot["robot"])


def pose_errors(T, Tt):
    dp = float(np.linalg.norm(T[:3, 3] - Tt[:3, 3]))
    R = T[:3, :3].T @ Tt[:3, :3]
    c = max(-1.0, min(1.0, (np.trace(R) - 1) / 2))
    s = 0.5 * np.linalg.norm([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    return dp, float(np.arctan2(s, c))


def main():
    import roboticstoolbox as rtb

    req = json.load(sys.stdin)
    tol = req["tol"]
    rows = []
    for robot in req["robots"]:
        dh = build(robot)
        ets = dh.ets()
        # The same chain in both libraries, or the comparison means nothing.
        fk_gap = float(np.abs(ets.eval(np.array(robot["check_q"])) - np.array(robot["check_T"]).reshape(4, 4)).max())
        if fk_gap > 1e-9:
            raise SystemExit(f"rtb_compare: {robot['robot']} FK differs from edarm by {fk_gap:g}")
        poses = [np.array(p).reshape(4, 4) for p in robot["poses"]]
        qlim = np.array([L["qlim"] for L in robot["links"]])
        seeds = [np.array(s) for s in robot["seeds"]]
        for method in ("ik_LM", "ik_NR"):
            solve = getattr(ets, method)
            ok = 0
            worst_p = worst_o = 0.0
            t0 = time.perf_counter()
            sols = [solve(T, q0=q0, tol=1e-12, joint_limits=True) for T, q0 in zip(poses, seeds)]
            elapsed = time.perf_counter() - t0
            for T, sol in zip(poses, sols):
                q = np.asarray(sol.q)
                ep, eo = pose_errors(ets.eval(q), T)
                inside = bool(np.all((q >= qlim[:, 0] - 1e-9) & (q <= qlim[:, 1] + 1e-9)))
                if sol.success and inside and ep <= tol and eo <= tol:
                    ok += 1
                    worst_p, worst_o = max(worst_p, ep), max(worst_o, eo)
            rows.append(
                {
                    "robot": robot["robot"],
                    "solver": f"rtb-{method}",
                    "poses": len(poses),
                    "success_rate": ok / max(1, len(poses)),
                    "max_position_error_m": worst_p,
                    "max_orientation_error_rad": worst_o,
                    "mean_solve_us": elapsed / max(1, len(poses)) * 1e6,
                }
            )
    json.dump({"rtb_version": rtb.__version__, "robots": rows}, sys.stdout)


if __name__ == "__main__":
    main()
