"""`edarm-sim`: the ED-7220C board emulator (firmware core SIL + physical plant).

    edarm-sim --pty                      # prints the pty path alone on the first stdout line
    edarm-sim --tcp 127.0.0.1:5555       # prints socket://HOST:PORT on the first line
    edarm-sim bench --duration 30 --json
    edarm-sim info                       # plant calibration per joint (b, gravity, speeds)
    edarm-sim faults                     # the fault grammar

Exit codes: 0 ok, 2 bad usage or input (nothing left running).
"""

from __future__ import annotations

import os

# Before numpy is imported (via the config loader): idle OpenBLAS threads spin on the
# second core and slow the lockstep loop; the emulator does no linear algebra in numpy.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import json  # noqa: E402
import sys  # noqa: E402

from edarm_config.errors import EXIT_OK, EXIT_USAGE  # noqa: E402  (the exit codes every tool shares)

SUBCOMMANDS = ("serve", "bench", "steps", "info", "faults")


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit 2
        self.exit(EXIT_USAGE, f"{self.prog}: {message}\n")


def _common(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--seed",
        type=int,
        default=None,
        help="seed for every random choice, boot ids included (default: plant noise seed 0, a fresh boot id per start)",
    )
    p.add_argument("--params", metavar="FILE", help="plant parameters (default hil_sim/params/ed7220c.toml)")
    p.add_argument("--config", metavar="FILE", help="robot config (default config/ed7220c.toml)")
    p.add_argument(
        "--fault",
        metavar="SPEC",
        action="append",
        default=[],
        help="inject a fault, e.g. encoder_stuck:elbow@2.0 (repeatable; see `edarm-sim faults`)",
    )
    p.add_argument("--log", metavar="FILE.csv", help="full-rate plant and firmware signals (CSV)")
    p.add_argument(
        "--fidelity",
        metavar="SPEC",
        action="append",
        default=[],
        help="plant fidelity options: a preset (ideal, realistic) and/or KEY=VALUE[,KEY.JOINT=VALUE] "
        "(repeatable; keys: backlash_counts, encoder_edge_error_counts, encoder_noise_counts, "
        "current_noise_a, current_lsb_a, stribeck_speed_cps, tick_jitter_us; default: the "
        "parameter file's [fidelity], all off)",
    )


def build_parser() -> argparse.ArgumentParser:
    from edarm_config.version import __version__

    parser = _Parser(
        prog="edarm-sim",
        description="ED-7220C board emulator: the firmware core (SIL) against a physical plant, on a virtual clock.",
    )
    parser.add_argument("--version", action="version", version=f"edarm-sim {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    serve = sub.add_parser("serve", help="serve the emulated board on a pty or TCP port (the default command)")
    where = serve.add_mutually_exclusive_group(required=True)
    where.add_argument(
        "--pty", action="store_true", help="create a pseudo-terminal; its path is printed alone on the first line"
    )
    where.add_argument(
        "--tcp",
        metavar="HOST:PORT",
        help="listen on TCP (loopback only unless --allow-remote); prints socket://HOST:PORT on the first line",
    )
    serve.add_argument("--allow-remote", action="store_true", help="permit a non-loopback --tcp address")
    pace = serve.add_mutually_exclusive_group()
    pace.add_argument("--realtime", action="store_true", help="run at wall-clock speed (the default)")
    pace.add_argument("--speed", metavar="X", help="virtual seconds per wall second (e.g. 10), or 'max'")
    serve.add_argument("--duration", type=float, metavar="S", help="stop after S virtual seconds")
    serve.add_argument("--quiet", action="store_true", help="no event lines on stderr")
    serve.add_argument(
        "--homed",
        action="store_true",
        help="home every joint before serving (a lab board that several edarm commands share)",
    )
    _common(serve)
    serve.set_defaults(func=cmd_serve)

    bench = sub.add_parser("bench", help="real-time factor of the whole arm under ADRC on a demanding trajectory")
    bench.add_argument("--duration", type=float, default=30.0, metavar="S", help="simulated seconds (default 30)")
    bench.add_argument("--json", action="store_true", help="print one JSON object")
    bench.add_argument(
        "--telemetry-hz",
        type=int,
        default=None,
        metavar="HZ",
        help="telemetry rate during the streaming phase (default 50; the board allows up to 200)",
    )
    bench.add_argument(
        "--telemetry-format",
        choices=("compact", "text"),
        default="compact",
        help="T lines (default) or the readable t lines",
    )
    bench.add_argument(
        "--link",
        action="store_true",
        help="also measure the link at the telemetry rate: q acknowledgement latency with "
        "telemetry off / compact / text, lines, skipped lines (virtual time, deterministic)",
    )
    _common(bench)
    bench.set_defaults(func=cmd_bench)

    steps = sub.add_parser("steps", help="steady-state step error per joint: ADRC vs PD, alone and all together")
    steps.add_argument("--delta", type=int, default=400, metavar="COUNTS", help="step size (default 400)")
    steps.add_argument("--json", action="store_true")
    _common(steps)
    steps.set_defaults(func=cmd_steps)

    info = sub.add_parser("info", help="plant calibration per joint at the start pose")
    info.add_argument("--json", action="store_true")
    _common(info)
    info.set_defaults(func=cmd_info)

    faults = sub.add_parser("faults", help="print the --fault grammar")
    faults.set_defaults(func=cmd_faults)
    return parser


def _speed(args):
    if args.speed is None:
        return 1.0
    if args.speed == "max":
        return None
    try:
        value = float(args.speed)
    except ValueError:
        raise _usage(f"--speed {args.speed!r}: expected a number or 'max'") from None
    if not value > 0 or value != value or value == float("inf"):
        raise _usage(f"--speed {args.speed!r}: must be > 0")
    return value


class _UsageError(Exception):
    pass


def _usage(msg):
    return _UsageError(msg)


def _fidelity(args) -> dict:
    from .params import parse_fidelity_spec

    out: dict = {}
    for spec in args.fidelity:
        try:
            out.update(parse_fidelity_spec(spec))
        except ValueError as exc:
            raise _usage(f"--fidelity: {exc}") from None
    return out


def _emulator(args, on_event=None):
    from .emulator import Emulator

    return Emulator(
        args.config,
        args.params,
        seed=args.seed,
        faults=args.fault,
        log_path=args.log,
        on_event=on_event,
        fidelity=_fidelity(args),
    )


def cmd_serve(args) -> int:
    from .endpoints import PtyEndpoint, TcpEndpoint, parse_host_port, serve

    speed = _speed(args)
    if args.duration is not None and not args.duration > 0:
        raise _usage("--duration must be > 0")
    if args.tcp:
        host, port = parse_host_port(args.tcp, args.allow_remote)
    on_event = None if args.quiet else (lambda text: print(f"edarm-sim: {text}", file=sys.stderr, flush=True))
    emu = _emulator(args, on_event)
    endpoint = None
    try:
        if args.homed:
            emu.home_at_start()
        for w in emu.warnings:
            print(f"edarm-sim: warning: {w}", file=sys.stderr)
        endpoint = PtyEndpoint() if args.pty else TcpEndpoint(host, port)
        print(endpoint.url, flush=True)
        return serve(emu, endpoint, speed=speed, duration_s=args.duration)
    finally:
        if endpoint is not None:
            endpoint.close()
        emu.close()


def cmd_bench(args) -> int:
    from .bench import TELEMETRY_HZ, run_bench

    result = run_bench(
        args.duration,
        seed=args.seed,
        params=args.params,
        config=args.config,
        log_path=args.log,
        faults=args.fault,
        fidelity=_fidelity(args),
        telemetry_hz=args.telemetry_hz or TELEMETRY_HZ,
        telemetry_format=args.telemetry_format,
    )
    if args.link:
        from .bench import link_figures

        # the link at the rate asked for, else at the board's maximum (where it matters)
        result["link"] = link_figures(args.telemetry_hz, seed=args.seed, config=args.config, params=args.params)
    if args.json:
        print(json.dumps(result, sort_keys=False))
    else:
        print(
            f"simulated {result['simulated_s']:.3f} s in {result['wall_s']:.3f} s wall: "
            f"real-time factor {result['realtime_factor']:.1f} "
            f"(firmware core + plant alone: {result['board_only_realtime_factor']:.1f}) "
            f"for {result['joints']} joints at {1 / result['sample_period_s']:.0f} Hz"
        )
        host_share = 1.0 - result["native_wall_s"] / result["wall_s"] if result["wall_s"] else 0.0
        print(
            f"limited by: Python (the in-process host's frame encoding and line parsing, and the emulator's byte glue) {host_share:.0%} "
            f"of the wall time, the native runner (SIL tick + plant) {1 - host_share:.0%}"
        )
        print(
            f"by CPU time: real-time factor {result['realtime_factor_cpu']:.1f} (this process's CPU "
            f"{result['cpu_s']:.3f} s: less sensitive to other load on the machine)"
        )
        print(
            f"telemetry {result['telemetry_hz']} Hz {result['telemetry_format']}: {result['telemetry_lines']} lines, "
            f"{result['telemetry_skipped']} skipped, {result['telemetry_tick_gaps']} tick gaps"
        )
        print(
            f"max tracking error {result['max_tracking_error_counts']} counts, faults: "
            f"{', '.join(result['faults']) or 'none'}, overruns {result['overruns']}"
        )
        if "link" in result:
            lk = result["link"]
            print(
                f"link at {lk['telemetry_hz']} Hz telemetry (64 B/ms emulated USB, virtual time): "
                f"q acknowledgement latency p50 / max"
            )
            print(
                f"  telemetry off      {lk['off']['latency']['p50_ms']:5.1f} / {lk['off']['latency']['max_ms']:5.1f} ms"
            )
            for fmt in ("compact", "text"):
                f = lk[fmt]
                print(
                    f"  {fmt:8s} {f['line_bytes']:4d} B  {f['latency']['p50_ms']:5.1f} / {f['latency']['max_ms']:5.1f} ms, "
                    f"{f['lines']} lines in 2 s, {f['skipped']} skipped, {f['tick_gaps']} tick gaps"
                )
    return EXIT_OK


def cmd_steps(args) -> int:
    from .steptest import run_steps

    if args.delta == 0:
        raise _usage("--delta must not be 0")
    result = run_steps(
        args.delta,
        seed=args.seed,
        params=args.params,
        config=args.config,
        faults=args.fault,
        log_path=args.log,
        fidelity=_fidelity(args),
    )
    if args.json:
        print(json.dumps(result))
        return EXIT_OK
    print(f"steady-state error (counts) {result['settle_s']:g} s after a {result['delta_counts']}-count step")
    cols = ("adrc_up", "adrc_down", "pd_up", "pd_down")
    print(
        f"{'joint':12} "
        + " ".join(f"{c:>9}" for c in cols)
        + "   | all joints together: "
        + " ".join(f"{c:>9}" for c in cols)
    )
    for j, alone in result["alone"].items():
        tog = result["together"][j]
        print(
            f"{j:12} "
            + " ".join(f"{alone[c]:9d}" for c in cols)
            + "   |                      "
            + " ".join(f"{tog[c]:9d}" for c in cols)
        )
    return EXIT_OK


def cmd_info(args) -> int:
    from .optimal import joint_facts

    emu = _emulator(args)  # validates the config, parameters and the SIL
    try:
        rows = []
        for jc in emu.config.joints:
            f = joint_facts(emu.config, jc.name, params=emu.params)
            rows.append(
                {
                    "joint": jc.name,
                    "gear_ratio": round(f["gear_ratio"], 1),
                    "input_gain_cps2": round(f["input_gain_cps2"]),
                    "config_b0": jc.adrc.b0,
                    "no_load_cps": round(f["no_load_cps"]),
                    "gravity_nm": round(f["gravity_nm"], 2),
                    "hold_drive": round(f["hold_drive"], 3),
                    "stall_current_a": round(f["stall_current_a"], 2),
                    "start_counts": f["position_counts"],
                    "hard_stops": f["hard_stops"],
                }
            )
    finally:
        emu.close()
    if args.json:
        print(json.dumps(rows))
        return EXIT_OK
    print(f"{'joint':12} {'N':>7} {'b c/s^2':>8} {'b0':>8} {'v0 c/s':>7} {'g N*m':>6} {'hold u':>6}  stops")
    for r in rows:
        print(
            f"{r['joint']:12} {r['gear_ratio']:7.1f} {r['input_gain_cps2']:8d} {r['config_b0']:8.0f} "
            f"{r['no_load_cps']:7d} {r['gravity_nm']:6.2f} {r['hold_drive']:6.3f}  {r['hard_stops'][0]:.0f}..{r['hard_stops'][1]:.0f}"
        )
    print("b: input gain at the start pose; v0: no-load speed at full drive; hold u: drive whose torque equals gravity")
    return EXIT_OK


def cmd_faults(args) -> int:
    from . import faults

    doc = faults.__doc__
    print(doc[doc.index("Grammar") :].strip())
    return EXIT_OK


def main(argv=None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv and argv[0] not in SUBCOMMANDS and argv[0] not in ("-h", "--help", "--version"):
        argv.insert(0, "serve")
    if not argv:
        argv = ["serve"]
    parser = build_parser()
    args = parser.parse_args(argv)
    from .emulator import SimError

    try:
        return int(args.func(args) or 0)
    except (SimError, _UsageError) as exc:
        print(f"edarm-sim: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        return 130
    except BrokenPipeError:
        return 0


if __name__ == "__main__":
    sys.exit(main())
