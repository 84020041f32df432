"""Lab commands: shell (an interactive Python session with a connected `arm`) and scope (live
telemetry plot)."""

from __future__ import annotations

import sys

from .common import (
    add_port_argument,
    check_output_file,
    examples,
    hertz,
    joint_help,
    load_local_config,
    open_arm,
    seconds,
)

REPLS = ("auto", "ipython", "ptpython", "plain")


def register(sub) -> None:
    p = sub.add_parser(
        "shell",
        help="interactive Python with a connected `arm` (IPython/ptpython if installed)",
        epilog=examples(
            "edarm --port sim:// shell",
            "edarm shell --repl plain < script.py",
            ">>> arm.status()['joints']['base']",
            ">>> arm.move({'base': 1000}, wait=True)",
            ">>> arm.step_test('elbow', 300, controller='pd').metrics",
        ),
    )
    p.add_argument(
        "--repl",
        choices=REPLS,
        default="auto",
        help="auto (default): IPython, else ptpython, else the plain Python REPL",
    )
    add_port_argument(p)
    p.set_defaults(func=cmd_shell)

    p = sub.add_parser(
        "scope",
        help="live plot of telemetry (position, reference, drive) in a window",
        epilog=examples(
            "edarm scope",
            "edarm scope --joints base,elbow --window 10 --csv seen.csv",
            "MPLBACKEND=TkAgg edarm --port socket://127.0.0.1:5555 scope",
        ),
    )
    p.add_argument("--joints", metavar="J1,J2", default=None, help=joint_help("joints to show (default all)"))
    p.add_argument("--rate", type=hertz, default=None, help="telemetry rate in Hz (default: the board's maximum)")
    p.add_argument("--window", type=seconds, default=5.0, help="seconds of history shown (default 5)")
    p.add_argument("--csv", metavar="CSV", help="on close, write everything shown (t,tick,<joint>.pos,...)")
    add_port_argument(p)
    p.set_defaults(func=cmd_scope)


def banner(arm, kind: str) -> str:
    from .. import __version__

    h = arm.hello
    lines = [
        f"edarm {__version__} shell ({kind}): `arm` is connected to {arm.link.url} "
        f"(firmware {h.firmware}, joints {', '.join(h.joints)}).",
        "  arm.status()  arm.home()  arm.move({'base': 1000}, wait=True)  arm.jog({'elbow': -200}, speed=0.3)",
        "  arm.step_test('elbow', 300, controller='pd')  arm.record(2.0)  arm.stop()   help(arm) for all",
        "  Scope(arm).show()  opens a live plot.  Leaving (Ctrl-D) stops the arm if it was moved.",
    ]
    if arm.link.url.startswith("sim://"):
        lines.append("  sim://: the emulated board's time passes only while a call waits (arm.link.wait(s)).")
    else:
        lines.append(
            f"  The board's host watchdog holds a motion {arm.config.board.host_timeout_ms} ms after the last "
            "frame: use wait=True, or keep calling arm.status()."
        )
    return "\n".join(lines)


def _namespace(arm) -> dict:
    import numpy as np

    from .. import arm as arm_module
    from ..scope import Scope

    return {"arm": arm, "np": np, "Scope": Scope, "connect": arm_module.connect}


def pick_repl(wanted: str) -> str:
    from edarm_config.errors import UsageError

    def available(name):
        try:
            __import__({"ipython": "IPython", "ptpython": "ptpython.repl"}[name])
            return True
        except ImportError:
            return False

    if wanted == "auto":
        for name in ("ipython", "ptpython"):
            if available(name):
                return name
        return "plain"
    if wanted != "plain" and not available(wanted):
        raise UsageError(f"--repl {wanted}: not installed (pip install {wanted}), or use --repl plain")
    return wanted


def cmd_shell(args) -> int:
    kind = pick_repl(args.repl)
    if kind != "plain" and not sys.stdin.isatty():
        kind = "plain"  # a script on stdin: the plain REPL reads it line by line
    with open_arm(args) as arm:
        ns = _namespace(arm)
        text = banner(arm, kind)
        try:
            if kind == "ipython":
                from IPython.terminal.embed import InteractiveShellEmbed

                InteractiveShellEmbed(banner1=text, user_ns=ns)()
            elif kind == "ptpython":
                from ptpython.repl import embed

                print(text)
                embed(globals=ns, locals=ns)
            else:
                import code

                code.interact(banner=text, local=ns, exitmsg="")
        finally:
            if arm._motion_sent:
                arm.stop_quietly("leaving the shell")
    return 0


def cmd_scope(args) -> int:
    from ..arm import joint_config
    from ..plotting import telemetry_columns, write_csv
    from ..scope import Scope

    cfg = load_local_config(args)
    joints = None
    if args.joints:
        joints = [j.strip() for j in args.joints.split(",")]
        for j in joints:
            joint_config(cfg, j)
    check_output_file(args.csv, "CSV file")
    with open_arm(args) as arm:
        scope = Scope(arm, joints, rate_hz=args.rate, window_s=args.window)
        try:
            scope.show(block=True)
        except KeyboardInterrupt:
            scope.stop()
        data = scope.arrays()
    if args.csv and data["t"].size:
        write_csv(args.csv, telemetry_columns(data, cfg.joint_names))
        print(f"{data['t'].size} samples -> {args.csv}")
    return 0
