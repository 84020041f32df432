"""Board commands: ports, info, status, home, move, jog, step, record, stop, estop, clear, flash.

Every argument is checked before the port is opened (exit 2, the user's own words in the
message): numbers, joint names, soft limits, output paths. Every way a command that moves can
end leaves the arm stopped (edarm.arm.Arm.__exit__).
"""

from __future__ import annotations

import sys

from edarm_config.errors import UsageError
from .common import (
    add_json_argument,
    add_port_argument,
    check_output_file,
    check_plot_file,
    examples,
    fraction,
    hertz,
    joint_help,
    load_local_config,
    open_arm,
    print_json,
    progress,
    seconds,
    want_progress,
)


def register(sub) -> None:
    p = sub.add_parser(
        "ports", help="list serial ports (Arduino Dues first)", epilog=examples("edarm ports", "edarm ports --json")
    )
    add_json_argument(p)
    p.set_defaults(func=cmd_ports)

    p = sub.add_parser(
        "info",
        help="the board's hello: firmware, boot id, config hash, joints",
        epilog=examples("edarm --port sim:// info", "edarm --port /dev/ttyACM0 info --json"),
    )
    add_port_argument(p)
    add_json_argument(p)
    p.set_defaults(func=cmd_info)

    p = sub.add_parser(
        "status",
        help="positions, controllers, homing, faults, queue, link counters",
        epilog=examples("edarm status", "edarm status --json | jq .joints.base"),
    )
    add_port_argument(p)
    add_json_argument(p)
    p.set_defaults(func=cmd_status)

    p = sub.add_parser(
        "home",
        help="home joints on their limit switches (all by default)",
        epilog=examples("edarm home", "edarm home base elbow --timeout 60"),
    )
    p.add_argument("joints", nargs="*", metavar="JOINT", help=joint_help("joints to home (default all)"))
    p.add_argument("--timeout", type=seconds, default=None, help="seconds (default from the config)")
    add_port_argument(p)
    add_json_argument(p)
    p.set_defaults(func=cmd_home)

    p = sub.add_parser(
        "move",
        help="profiled move to absolute targets, e.g. move base=1000 elbow=1700",
        epilog=examples(
            "edarm move base=1000 --wait", "edarm move base=-45 elbow=30 --deg --wait", "edarm move gripper=20 --deg"
        ),
    )
    p.add_argument(
        "targets",
        nargs="+",
        metavar="JOINT=VALUE",
        help=joint_help("targets in counts (or the unit with --deg), joints"),
    )
    p.add_argument(
        "--deg", action="store_true", help="values in the joint's unit (deg; mm for the gripper) instead of counts"
    )
    p.add_argument("--wait", action="store_true", help="wait until the joints got there")
    p.add_argument(
        "--timeout",
        type=seconds,
        default=None,
        help="seconds to wait (default from the profile); on expiry the arm is stopped (exit 3)",
    )
    add_port_argument(p)
    add_json_argument(p)
    p.set_defaults(func=cmd_move)

    p = sub.add_parser(
        "jog",
        help="relative move from the current targets, optionally slower",
        epilog=examples("edarm jog base=+500 --wait", "edarm jog elbow=-10 --deg --speed 0.25 --wait"),
    )
    p.add_argument(
        "deltas",
        nargs="+",
        metavar="JOINT=DELTA",
        help=joint_help("signed offsets in counts (or the unit with --deg), joints"),
    )
    p.add_argument("--deg", action="store_true", help="offsets in the joint's unit (deg; mm for the gripper)")
    p.add_argument(
        "--speed",
        type=fraction,
        default=1.0,
        metavar="F",
        help="fraction of each joint's speed limit, 0 < F <= 1 (default 1: the board's own "
        "profile; below 1 the host plans the profile and streams it)",
    )
    p.add_argument("--wait", action="store_true", help="wait until the joints got there")
    p.add_argument("--timeout", type=seconds, default=None, help="seconds to wait; on expiry the arm is stopped")
    add_port_argument(p)
    add_json_argument(p)
    p.set_defaults(func=cmd_jog)

    p = sub.add_parser(
        "step",
        help="step test: raw reference jump, recorded, with metrics",
        epilog=examples(
            "edarm step elbow 300",
            "edarm step elbow -300 --controller pd --plot pd.svg",
            "edarm step base 500 --duration 3 --csv base.csv --json",
        ),
    )
    p.add_argument("joint", metavar="JOINT", help=joint_help())
    p.add_argument("delta", metavar="DELTA", help="step size in counts (relative, may be negative)")
    p.add_argument(
        "--controller",
        choices=("adrc", "pd"),
        default="adrc",
        help="controller during the step (default adrc); the previous one is selected again after",
    )
    p.add_argument("--duration", type=seconds, default=2.0, help="seconds recorded after the step (default 2)")
    p.add_argument("--rate", type=hertz, default=None, help="telemetry rate in Hz (default: the board's maximum)")
    p.add_argument("--plot", metavar="FILE", help="write a plot of the response (.png, .svg, .pdf, ...)")
    p.add_argument("--csv", metavar="CSV", help="write t,position,reference,drive")
    add_port_argument(p)
    add_json_argument(p)
    p.set_defaults(func=cmd_step)

    p = sub.add_parser(
        "record",
        help="record telemetry to CSV (and a plot); Ctrl-C keeps what was recorded",
        epilog=examples(
            "edarm record --duration 5 --csv rec.csv --plot rec.png",
            "edarm record --duration 60 --csv long.csv --rate 50 --joints base,elbow",
        ),
    )
    p.add_argument("--duration", type=seconds, required=True, help="seconds")
    p.add_argument("--csv", metavar="CSV", required=True)
    p.add_argument("--plot", metavar="FILE", help="also write a plot (.png, .svg, .pdf, ...)")
    p.add_argument("--rate", type=hertz, default=None, help="Hz (default: the board's maximum)")
    p.add_argument("--joints", metavar="J1,J2", default=None, help=joint_help("joints to plot (default all)"))
    add_port_argument(p)
    add_json_argument(p)
    p.set_defaults(func=cmd_record)

    for name, text in (
        ("stop", "decelerate every joint and hold"),
        ("estop", "emergency stop: brake all bridges, latched until clear"),
        ("clear", "clear latched faults and e-stop"),
    ):
        p = sub.add_parser(name, help=text, epilog=examples(f"edarm {name}"))
        add_port_argument(p)
        add_json_argument(p)
        p.set_defaults(func=cmd_simple, action=name)

    p = sub.add_parser(
        "flash",
        help="flash FILE.bin: image check, 1200-baud touch, bossac, check the new hello",
        epilog=examples(
            "edarm flash firmware/build/edarm_due.bin",
            "edarm flash edarm_due.bin --port /dev/ttyACM1 --bossac ~/bin/bossac",
            "edarm flash edarm_due.bin --uploader bossac   # even if arduino-cli is installed",
        ),
    )
    p.add_argument("image", metavar="FILE.bin")
    p.add_argument("--bossac", metavar="PATH", default=None, help="bossac program (default: bossac on PATH)")
    p.add_argument(
        "--uploader",
        choices=("auto", "arduino-cli", "bossac"),
        default="auto",
        help="auto (default): arduino-cli upload when installed with the arduino:sam core, else bossac",
    )
    add_port_argument(p)
    add_json_argument(p)
    p.set_defaults(func=cmd_flash)


# --------------------------------------------------------------------------- handlers


def _json(args) -> bool:
    return bool(getattr(args, "json", False))


def cmd_ports(args) -> int:
    from ..ports import list_ports

    ports = list_ports()
    if _json(args):
        print_json([p.as_dict() for p in ports])
        return 0
    if not ports:
        print("no serial ports found")
        return 0
    mark = {
        "due-native": "Arduino Due (native USB)",
        "due-programming": "Arduino Due (programming port)",
        "sam-ba": "SAM-BA boot loader (a Due after the 1200-baud touch)",
    }
    for p in ports:
        d = p.as_dict()
        print(f"{p.device:20s} {d['usb_id'] or '-':10s} {mark.get(p.kind, p.description)}")
    return 0


def cmd_info(args) -> int:
    with open_arm(args) as arm:
        info = arm.info()
    if _json(args):
        print_json(info)
        return 0
    for key in (
        "port",
        "firmware",
        "protocol",
        "boot_id",
        "reset_cause",
        "config_hash",
        "config_matches",
        "sample_period_s",
        "telemetry_max_hz",
        "queue_capacity",
    ):
        print(f"{key:17s} {info[key]}")
    print(f"{'joints':17s} {', '.join(info['joints'])}")
    return 0


def cmd_status(args) -> int:
    from ..status import format_status

    with open_arm(args) as arm:
        st = arm.status()
    if _json(args):
        print_json(st)
        return 0
    print(format_status(st))
    return 0


def cmd_home(args) -> int:
    cfg = load_local_config(args)
    from ..arm import joint_config

    for j in args.joints:
        joint_config(cfg, j)
    if len(set(args.joints)) != len(args.joints):
        raise UsageError("a joint is named twice: " + " ".join(args.joints))
    with open_arm(args) as arm:
        joints = args.joints or None
        with progress(len(joints or arm.config.joint_names), "homing", want_progress(args), unit=" joints") as bar:
            pos = arm.home(joints, progress=bar, timeout=args.timeout)
    if _json(args):
        print_json({"homed": pos})
    else:
        print("homed: " + ", ".join(f"{n}={c}" for n, c in pos.items()))
    return 0


def parse_assignments(items, what: str = "JOINT=VALUE") -> dict[str, float]:
    """['base=1000', 'elbow=-20'] -> {'base': 1000.0, 'elbow': -20.0}; a joint given twice,
    a missing '=' or a non-number is a UsageError quoting the user's words."""
    out: dict[str, float] = {}
    seen: dict[str, str] = {}
    for item in items:
        name, eq, value = item.partition("=")
        name, value = name.strip(), value.strip()
        if not eq or not name or not value:
            raise UsageError(f"expected {what}, got '{item}'")
        if name in seen:
            raise UsageError(f"joint {name} given twice ('{seen[name]}' and '{item}')")
        try:
            out[name] = float(value)
        except ValueError:
            raise UsageError(f"{name}: '{value}' is not a number (in '{item}')") from None
        seen[name] = item
    return out


def _motion_result(counts, positions, waited):
    result = {"targets": counts, "waited": bool(waited)}
    if positions is not None:
        result["positions"] = {n: positions[n] for n in counts}
        result["errors_counts"] = {n: counts[n] - positions[n] for n in counts}
    return result


def _print_motion(args, result) -> None:
    if _json(args):
        print_json(result)
    elif "positions" in result:
        print("at " + ", ".join(f"{n}={result['positions'][n]} (target {c})" for n, c in result["targets"].items()))
    else:
        print("moving to " + ", ".join(f"{n}={c}" for n, c in result["targets"].items()))


def cmd_move(args) -> int:
    from ..arm import check_targets

    targets = parse_assignments(args.targets)
    unit = "units" if args.deg else "counts"
    counts = check_targets(load_local_config(args), targets, unit)  # refuse before opening the port
    with open_arm(args) as arm:
        with progress(1, "moving", want_progress(args) and args.wait, unit=" counts") as bar:
            final = arm.move(targets, unit=unit, wait=args.wait, timeout=args.timeout, progress=bar)
    _print_motion(args, _motion_result(counts, final, args.wait))
    return 0


def cmd_jog(args) -> int:
    from ..arm import offset_counts

    deltas = parse_assignments(args.deltas, "JOINT=DELTA")
    cfg = load_local_config(args)
    unit = "units" if args.deg else "counts"
    for name, value in deltas.items():
        offset_counts(cfg, name, value, unit)  # unknown joint, not a number, fractional counts
    with open_arm(args) as arm:
        with progress(1, "jogging", want_progress(args) and args.wait, unit=" counts") as bar:
            counts, final = arm.jog(
                deltas, unit=unit, speed=args.speed, wait=args.wait, timeout=args.timeout, progress=bar
            )
    result = _motion_result(counts, final, args.wait)
    result["speed"] = args.speed
    _print_motion(args, result)
    return 0


def cmd_step(args) -> int:
    try:
        delta = float(args.delta)
    except ValueError:
        raise UsageError(f"DELTA must be a number of counts, got '{args.delta}'") from None
    from ..arm import joint_config, to_counts
    from ..plotting import plot_step, write_csv

    cfg = load_local_config(args)
    joint_config(cfg, args.joint)
    if to_counts(cfg, args.joint, delta, "counts") == 0:
        raise UsageError(f"{args.joint}: step size must not be 0")
    check_output_file(args.csv, "CSV file")
    check_plot_file(args.plot)
    with open_arm(args) as arm:
        with progress(args.duration, f"step {args.joint}", want_progress(args), unit=" s") as bar:
            res = arm.step_test(
                args.joint,
                delta,
                controller=args.controller,
                duration=args.duration,
                rate_hz=args.rate,
                progress=bar,
                restore_controller=True,
            )
    if args.csv:
        write_csv(args.csv, {"t": res.t, "position": res.y, "reference": res.r, "drive": res.u})
    if args.plot:
        plot_step(args.plot, res)
    out = res.as_dict()
    if _json(args):
        print_json(out)
        return 0

    def fmt(v, unit):
        return "-" if v is None else f"{v:.3f}{unit}" if unit == " s" else f"{v:.2f}{unit}"

    print(f"{res.joint} step {res.delta:+d} counts under {res.controller}:")
    print(f"  rise time (10-90 %)  {fmt(out['rise_time_s'], ' s')}")
    print(f"  settling time (2 %)  {fmt(out['settling_time_s'], ' s')}")
    print(f"  overshoot            {fmt(out['overshoot_pct'], ' %')}")
    print(
        f"  steady-state error   {out['steady_state_error_counts']:+.1f} counts ({out['steady_state_error_pct']:.2f} %)"
    )
    return 0


def cmd_record(args) -> int:
    from ..arm import joint_config
    from ..plotting import plot_record, telemetry_columns, write_csv
    from ..signals import Terminated

    cfg = load_local_config(args)
    joints = cfg.joint_names
    if args.joints:
        joints = tuple(j.strip() for j in args.joints.split(","))
        for j in joints:
            joint_config(cfg, j)
    check_output_file(args.csv, "CSV file")
    check_plot_file(args.plot)
    with open_arm(args) as arm:
        with progress(args.duration, "recording", want_progress(args), unit=" s") as bar:
            data = arm.record(args.duration, rate_hz=args.rate, progress=bar, keep_on_interrupt=True)
    interrupted = data.pop("interrupted", None)
    if data["t"].size == 0:
        if interrupted is not None:
            raise interrupted
        raise _no_telemetry()
    write_csv(args.csv, telemetry_columns(data, cfg.joint_names))
    if args.plot:
        plot_record(args.plot, data, [j for j in joints if j in data], title=f"recording {args.duration:g} s")
    summary = {
        "samples": int(data["t"].size),
        "duration_s": float(data["t"][-1]) if data["t"].size else 0.0,
        "csv": args.csv,
        "plot": args.plot,
        "interrupted": interrupted is not None,
    }
    if _json(args):
        print_json(summary)
    else:
        print(
            f"{summary['samples']} samples over {summary['duration_s']:.3f} s -> {args.csv}"
            + (f", {args.plot}" if args.plot else "")
            + (" (interrupted: kept what was recorded)" if interrupted is not None else "")
        )
    if interrupted is not None:
        code = interrupted.exit_code if isinstance(interrupted, Terminated) else 130
        print("edarm: recording interrupted", file=sys.stderr)
        return code
    return 0


def _no_telemetry():
    from edarm_config.errors import LinkError

    return LinkError("no telemetry arrived during the recording")


def cmd_simple(args) -> int:
    with open_arm(args) as arm:
        getattr(arm, args.action)()
    if _json(args):
        print_json({"ok": True, "command": args.action})
    else:
        print(f"{args.action}: ok")
    return 0


def cmd_flash(args) -> int:
    from ..flash import flash
    from ..ports import resolve_port

    cfg = load_local_config(args)
    port = resolve_port(getattr(args, "port", None))
    out = sys.stderr if _json(args) else sys.stdout  # the uploader's output never pollutes --json
    result = flash(
        port,
        args.image,
        bossac=args.bossac,
        uploader=args.uploader,
        config=cfg,
        force=getattr(args, "force", False),
        out=out,
    )
    if _json(args):
        print_json(result)
    else:
        after = result["after"]
        if after is None:
            print(f"flashed {args.image} through the programming port; {result['note']}")
        else:
            print(
                f"flashed {args.image}: firmware {after['firmware']}, boot id {after['boot_id']}, "
                f"config {after['config_hash']}"
            )
    return 0
