"""FK∘IK round trip and batch IK throughput of edarm.kinematics on the configured ED-7220C.

    .venv/bin/python benchmarks/kinematics_bench.py [--poses 10000] [--batch 1000000] [--seed 1] [--json]

Method (as TRAC-IK's benchmark): random joint vectors uniformly inside the soft limits,
FK gives a reachable pose (position, pitch, roll), IK solves it.  A pose succeeds when
every solution IK calls reachable reproduces the pose (position within `--tol` mm,
rotation within 1e-9) and one of them is the joint vector we started from.  "Both elbow
branches" counts the poses where the other elbow solution of the same base side exists
geometrically and IK returned it (it may still be outside the joint limits: flagged).
Throughput: one vectorised `ik` call on `--batch` poses, best of 3 wall-clock runs, without
and with the collision flags of the workspace model.
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np

from edarm.kinematics import Kinematics, load_kinematics, wrap_deg


def roundtrip(kin: Kinematics, poses: int = 10000, seed: int = 1, tol_mm: float = 1e-6) -> dict:
    """Round-trip statistics over `poses` random reachable poses (seeded, deterministic)."""
    rng = np.random.default_rng(seed)
    lo, hi = kin.limits_deg[:, 0], kin.limits_deg[:, 1]
    q = rng.uniform(lo, hi, size=(poses, 5))
    pose = kin.fk_pose(q)
    sol = kin.ik(pose.position, pose.pitch_deg, pose.roll_deg, base_hint_deg=q[:, 0])
    T = kin.fk(sol.joints_deg)  # (N, 4, 4, 4)
    pos_err = np.linalg.norm(T[..., :3, 3] - pose.position[:, None, :], axis=-1)
    rot_err = np.abs(T[..., :3, :3] - pose.rotation[:, None]).max(axis=(-1, -2))
    pos_err = np.where(sol.reachable, pos_err, 0.0)
    rot_err = np.where(sol.reachable, rot_err, 0.0)
    dq = np.abs(wrap_deg(sol.joints_deg - q[:, None, :])).max(axis=-1)  # (N, 4)
    found = dq.min(axis=-1) < 1e-6
    which = dq.argmin(axis=-1)
    partner = which ^ 1  # same base side, other elbow
    rows = np.arange(poses)
    both = sol.reachable[rows, which] & sol.reachable[rows, partner]
    exact = (pos_err.max(axis=-1) <= tol_mm) & (rot_err.max(axis=-1) <= 1e-9)
    ok = found & exact & both
    return {
        "poses": poses,
        "seed": seed,
        "success_rate": float(ok.mean()),
        "original_found_rate": float(found.mean()),
        "both_elbow_branches_rate": float(both.mean()),
        "partner_within_limits_rate": float(sol.within_limits[rows, partner].mean()),
        "max_position_error_mm": float(pos_err.max()),
        "max_rotation_error": float(rot_err.max()),
        "max_joint_error_deg": float(dq.min(axis=-1).max()),
    }


def throughput(kin: Kinematics, batch: int = 1_000_000, seed: int = 2, repeats: int = 3) -> dict:
    """Poses per second of one vectorised IK call (all four solutions plus limit flags)."""
    rng = np.random.default_rng(seed)
    q = rng.uniform(kin.limits_deg[:, 0], kin.limits_deg[:, 1], size=(batch, 5))
    pose = kin.fk_pose(q)
    pos, pitch, roll = pose.position.copy(), pose.pitch_deg.copy(), pose.roll_deg.copy()
    out = {"batch": batch}
    for key, collisions in (("", False), ("with_collisions_", True)):
        if collisions and kin.workspace is None:
            continue
        best = float("inf")
        for _ in range(repeats):
            t0 = time.perf_counter()
            kin.ik(pos, pitch, roll, collisions=collisions)
            best = min(best, time.perf_counter() - t0)
        out[key + "seconds"] = best
        out[key + "poses_per_s"] = batch / best
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="benchmarks/kinematics_bench.py", description=__doc__.split("\n\n")[0])
    ap.add_argument("--poses", type=int, default=10000, help="round-trip poses (default 10000)")
    ap.add_argument("--batch", type=int, default=1_000_000, help="poses per IK call for throughput (default 1e6)")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--tol", type=float, default=1e-6, help="position tolerance, mm (default 1e-6)")
    ap.add_argument("--config", default=None, help="robot TOML (default config/ed7220c.toml)")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    if args.poses < 1 or args.batch < 1:
        print("kinematics_bench: --poses and --batch must be >= 1", file=sys.stderr)
        return 2
    kin = load_kinematics(args.config)
    rt = roundtrip(kin, args.poses, args.seed, args.tol)
    tp = throughput(kin, args.batch)
    if args.json:
        json.dump({"roundtrip": rt, "throughput": tp}, sys.stdout, indent=2)
        print()
    else:
        print(f"FK->IK round trip, {rt['poses']} random reachable poses (seed {rt['seed']}):")
        print(f"  success rate            {100 * rt['success_rate']:.2f} %  (tolerance {args.tol:g} mm)")
        print(f"  max position error      {rt['max_position_error_mm']:.3e} mm")
        print(f"  max rotation error      {rt['max_rotation_error']:.3e}")
        print(f"  original joints found   {100 * rt['original_found_rate']:.2f} %")
        print(
            f"  both elbow branches     {100 * rt['both_elbow_branches_rate']:.2f} % "
            f"(other branch inside limits: {100 * rt['partner_within_limits_rate']:.2f} %)"
        )
        print(
            f"batch IK throughput       {tp['poses_per_s']:.3e} poses/s "
            f"({tp['batch']} poses in {tp['seconds'] * 1e3:.1f} ms, 4 solutions each)"
        )
        if "with_collisions_poses_per_s" in tp:
            print(
                f"  with collision flags    {tp['with_collisions_poses_per_s']:.3e} poses/s "
                f"(table, base column, link capsules for all 4 solutions)"
            )
    return 0 if rt["success_rate"] == 1.0 else 1


if __name__ == "__main__":
    sys.exit(main())
