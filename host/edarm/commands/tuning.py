"""Controller commands: ctl (select a joint's controller), pd (set the PD baseline's gains at
run time), relay (the Astrom-Hagglund relay experiment that Ziegler-Nichols tuning needs)."""

from __future__ import annotations

import argparse
import math

from edarm_config.errors import UsageError
from .common import add_json_argument, add_port_argument, examples, joint_help, load_local_config, open_arm, print_json


def _non_negative(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"'{text}' is not a number") from None
    if not (math.isfinite(value) and value >= 0):
        raise argparse.ArgumentTypeError(f"'{text}': must be a finite number >= 0")
    return value


def register(sub) -> None:
    p = sub.add_parser(
        "ctl",
        help="select a joint's controller: adrc, pd or off (coast)",
        epilog=examples("edarm ctl elbow pd", "edarm ctl elbow adrc", "edarm ctl gripper off"),
    )
    p.add_argument("joint", metavar="JOINT", help=joint_help())
    p.add_argument(
        "controller",
        choices=("adrc", "pd", "off"),
        help="adrc (the default on boot), pd (the baseline) or off (bridge coasts)",
    )
    add_port_argument(p)
    add_json_argument(p)
    p.set_defaults(func=cmd_ctl)

    p = sub.add_parser(
        "pd",
        help="set a joint's PD gains at run time (kp drive/count, td s); not saved",
        epilog=examples("edarm pd base 0.008 0.015", "edarm pd elbow 0.01 0.02 && edarm ctl elbow pd"),
    )
    p.add_argument("joint", metavar="JOINT", help=joint_help())
    p.add_argument("kp", type=_non_negative, help="proportional gain, drive per count (>= 0)")
    p.add_argument("td", type=_non_negative, help="derivative time, seconds (>= 0)")
    add_port_argument(p)
    add_json_argument(p)
    p.set_defaults(func=cmd_pd)

    p = sub.add_parser(
        "relay",
        help="relay experiment about the joint's reference (leave with `ctl`)",
        epilog=examples("edarm relay base 0.3 4 && edarm record --duration 5 --csv relay.csv && edarm ctl base adrc"),
    )
    p.add_argument("joint", metavar="JOINT", help=joint_help())
    p.add_argument("amplitude", type=float, help="drive amplitude, 0 < A <= the joint's drive limit")
    p.add_argument("hysteresis", type=_non_negative, help="switching hysteresis in counts (>= 0)")
    add_port_argument(p)
    add_json_argument(p)
    p.set_defaults(func=cmd_relay)


def _done(args, doc: dict, text: str) -> int:
    if getattr(args, "json", False):
        print_json({"ok": True, **doc})
    else:
        print(text)
    return 0


def cmd_ctl(args) -> int:
    from ..arm import joint_config

    joint_config(load_local_config(args), args.joint)
    with open_arm(args) as arm:
        before = arm.status_raw().joint(args.joint).controller
        arm.set_controller(args.joint, args.controller)
    return _done(
        args,
        {"joint": args.joint, "controller": args.controller, "previous": before},
        f"{args.joint}: controller {before} -> {args.controller}",
    )


def cmd_pd(args) -> int:
    from ..arm import joint_config

    joint_config(load_local_config(args), args.joint)
    with open_arm(args) as arm:
        arm.set_pd_gains(args.joint, args.kp, args.td)
    return _done(
        args,
        {"joint": args.joint, "kp": args.kp, "td_s": args.td},
        f"{args.joint}: PD kp={args.kp:g} drive/count, td={args.td:g} s (until the board restarts)",
    )


def cmd_relay(args) -> int:
    from ..arm import joint_config

    j = joint_config(load_local_config(args), args.joint)
    if not (math.isfinite(args.amplitude) and 0 < args.amplitude <= j.adrc.drive_limit):
        raise UsageError(
            f"relay amplitude {args.amplitude:g} must be in (0, {j.adrc.drive_limit:g}] (the {args.joint} drive limit)"
        )
    with open_arm(args) as arm:
        arm.set_relay(args.joint, args.amplitude, args.hysteresis)
    return _done(
        args,
        {"joint": args.joint, "amplitude": args.amplitude, "hysteresis_counts": args.hysteresis},
        f"{args.joint}: relay +-{args.amplitude:g} drive, hysteresis {args.hysteresis:g} counts "
        f"(leave with `edarm ctl {args.joint} adrc`)",
    )
