"""`edarm kin bench` and `edarm kin demo ROBOT`: the other manipulators of the cited papers (docs/robots.md)."""

from __future__ import annotations

import argparse
import sys

from edarm_config.errors import UsageError
from .common import examples, add_json_argument, print_json


def register(sub) -> None:
    p = sub.add_parser(
        "kin",
        help="kinematics of the other manipulators (docs/robots.md): bench, demo",
        description="Solvers for the SCHUNK LWA (7-DoF algebraic IK), a 6-DOF arm "
        "(iterative IK), a COMAU SMART-3 S on a track (two-stage CLIK) "
        "and a 4-RUU parallel robot. See docs/robots.md.",
    )
    kin = p.add_subparsers(dest="kin_command", metavar="ACTION")

    b = kin.add_parser(
        "bench",
        help="TRAC-IK style benchmark of every solver (and the ED-7220C's)",
        description="Random joint samples -> FK -> poses; every solver solves them "
        "(tolerance 1e-5). roboticstoolbox-python solves the same poses "
        "when EDARM_RTB_PYTHON (default /tmp/rtb/bin/python) has it.",
        epilog=examples("edarm kin bench", "edarm kin bench --robot ed7220c --poses 1000 --json"),
    )
    b.add_argument("--poses", type=int, default=10000, metavar="N", help="poses per robot (default 10000)")
    b.add_argument("--seed", type=int, default=1, help="random seed (default 1)")
    b.add_argument(
        "--robot",
        action="append",
        choices=("ed7220c", "schunk_lwa", "iik6", "comau_track", "ruu4"),
        help="only this robot (repeatable; default all)",
    )
    b.add_argument(
        "--extra-poses",
        type=int,
        default=None,
        metavar="N",
        help="poses for the out-of-reach, outside-limits and completeness rows "
        "(default min(--poses, 500); 0 skips them)",
    )
    b.add_argument("--no-rtb", action="store_true", help="skip the roboticstoolbox comparison")
    add_json_argument(b)
    b.set_defaults(func=cmd_bench)

    d = kin.add_parser(
        "demo",
        help="reproduce a cited paper's experiment (docs/references.md), with plots",
        description="Write PNG plots and a JSON summary of the paper's experiment for ROBOT into DIR.",
        epilog=examples("edarm kin demo comau_track --out demo_comau"),
    )
    d.add_argument(
        "robot",
        metavar="ROBOT",
        choices=("schunk_lwa", "iik6", "comau_track", "ruu4"),
        help="schunk_lwa | iik6 | comau_track | ruu4",
    )
    d.add_argument("--out", required=True, metavar="DIR", help="output directory (created)")
    add_json_argument(d)
    d.set_defaults(func=cmd_demo)

    u = kin.add_parser(
        "urdf",
        help="write the ED-7220C as a URDF (from the robot TOML)",
        description="URDF of the configured ED-7220C: revolute joints with the soft and "
        "speed limits, link cylinders sized by [workspace]. See docs/robots.md.",
        epilog=examples("edarm kin urdf", "edarm kin urdf --out ed7220c.urdf"),
    )
    u.add_argument("--out", metavar="FILE", default=None, help="output file (default: stdout)")
    u.set_defaults(func=cmd_urdf)

    p.set_defaults(func=lambda args: _no_action(p))


def _no_action(parser: argparse.ArgumentParser) -> int:
    parser.print_help(sys.stderr)
    return 2


def cmd_bench(args) -> int:
    from ..robots import bench

    if args.poses < 1:
        raise UsageError(f"--poses must be at least 1, got {args.poses}")
    robots = tuple(args.robot) if args.robot else bench.ROBOTS
    quiet = getattr(args, "json", False)
    from .common import progress, want_progress

    # A progress bar on a terminal (one step per solver run), else one line per run on stderr.
    bar = progress(len(robots) + (0 if args.no_rtb else 1), "kin bench", want_progress(args), unit=" runs")
    started = []

    def say(msg):
        if bar.enabled:
            bar.set(len(started))
            started.append(msg)
        elif not quiet:
            print(f"kin bench: {msg}", file=sys.stderr, flush=True)

    with bar:
        result = bench.run(
            args.poses, args.seed, robots, compare_rtb=not args.no_rtb, progress=say, extra_poses=args.extra_poses
        )
        bar.set(len(started))
    if quiet:
        print_json(result)
    else:
        print(bench.format_table(result))
    return 0


def cmd_demo(args) -> int:
    from ..robots import demos

    try:
        result = demos.run(args.robot, args.out)
    except OSError as exc:
        raise UsageError(f"cannot write to {args.out}: {exc}") from exc
    if getattr(args, "json", False):
        print_json(result)
    else:
        for name in result["files"]:
            print(f"{args.out}/{name}")
    return 0


def cmd_urdf(args) -> int:
    import pathlib

    from ..kinematics import Kinematics
    from ..robots.ed7220c import urdf
    from .common import load_local_config

    text = urdf(Kinematics.from_config(load_local_config(args)))
    if args.out is None:
        sys.stdout.write(text)
        return 0
    out = pathlib.Path(args.out)
    tmp = out.with_name(out.name + ".tmp")
    try:
        tmp.write_text(text, encoding="utf-8")
        tmp.replace(out)  # nothing half written
    except OSError as exc:
        raise UsageError(f"cannot write {out}: {exc.strerror or exc}") from exc
    print(out)
    return 0
