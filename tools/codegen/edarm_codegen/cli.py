"""`edarm-design`: design, inspect and emit the controller gains for the robot config.

Exit codes follow config/errors.py (edarm_config.errors): 0 ok, 2 bad usage or bad input (nothing written),
1 a check failed (`emit --check` found a stale or missing header).
"""

from __future__ import annotations

import argparse
import json
import math
import pathlib
import sys

from edarm_config.errors import EXIT_OK, EXIT_REFUSED, EXIT_USAGE

from edarm_config import DEFAULT_CONFIG, ConfigError, load_config, ziegler_nichols_pd

from .design import check_discrete_designs

PROG = "edarm-design"


class _Usage(Exception):
    """Bad input discovered after argparse (one line, exit 2)."""


def _load(path, margins: bool = True):
    cfg = load_config(path)
    check_discrete_designs(cfg)
    if margins:
        from .design import check_margins

        check_margins(cfg)
    for w in cfg.warnings:
        print(f"{PROG}: warning: {w}", file=sys.stderr)
    return cfg


def _selected(cfg, designs, joint):
    if joint is None:
        return list(zip(cfg.joints, designs))
    if joint not in cfg.joint_names:
        raise _Usage(f"{cfg.path}: --joint: no joint named {joint!r} (joints: {', '.join(cfg.joint_names)})")
    return [(j, d) for j, d in zip(cfg.joints, designs) if j.name == joint]


def cmd_design(args) -> int:
    from .design import design_config

    cfg = _load(args.config)
    designs = design_config(cfg)
    rows = _selected(cfg, designs, args.joint)
    if args.json:
        out = {
            "Ts": cfg.board.sample_period_s,
            "config_hash": cfg.config_hash,
            "joints": [{**d.to_json(), **d.analysis()} for _, d in rows],
        }
        print(json.dumps(out, indent=2))
        return EXIT_OK
    T = cfg.board.sample_period_s
    # Three tables, each within 100 columns (an 80-100 column terminal shows them unwrapped).
    print(f"{cfg.robot}  T = {T:g} s ({cfg.board.sample_rate_hz} Hz)  config hash {cfg.config_hash}")
    hdr = (
        f"{'joint':<12} {'method':<11} {'w0':>6} {'wc':>5} {'b0':>9} {'beta1':>7} {'beta2':>9} {'beta3':>11}"
        f" {'kp':>7} {'kd':>5}"
    )
    print(hdr)
    print("-" * len(hdr))
    for j, d in rows:
        print(
            f"{j.name:<12} {d.method:<11} {d.omega_o:>6g} {d.omega_c:>5g} {d.b0:>9g} {d.beta[0]:>7g} {d.beta[1]:>9g}"
            f" {d.beta[2]:>11g} {d.kp:>7g} {d.kd:>5g}"
        )
    print()
    hdr = f"{'joint':<12} {'w0*T':>6} {'observer pole (x3)':>18} {'Ts 2%':>7} {'PD kp':>8} {'PD td':>7}"
    print(hdr)
    print("-" * len(hdr))
    for j, d in rows:
        poles = d.observer_poles
        triple = all(abs(p - poles[0]) < 1e-12 for p in poles)
        pole_txt = f"{poles[0].real:.9f}" if triple else " ".join(f"{p:.4g}" for p in poles)
        print(
            f"{j.name:<12} {d.omega_o_T:>6.3g} {pole_txt:>18} {d.predicted_settling_s:>6.3f}s"
            f" {d.pd_kp:>8.4g} {d.pd_td:>7.4g}"
        )
    print("Ts 2% = 5.83/wc (critically damped prediction); observer pole expected at")
    print("(1-w0T/2)/(1+w0T/2) for tustin, exp(-w0T) for zoh_current.")
    print()
    print(
        f"{'joint':<12} {'discrete Ts 2%':>14} {'overshoot':>9} {'phase margin':>12} {'at':>10}"
        f"   stable for b0_true/b0 in"
    )
    for j, d in rows:
        a = d.analysis()
        lo, hi = a["b0_ratio_stable"]
        print(
            f"{j.name:<12} {a['discrete_settling_s']:>13.3f}s {a['discrete_overshoot_pct']:>8.2f}%"
            f" {a['phase_margin_deg']:>8.1f} deg {a['crossover_rad_s']:>6.1f}rad/s   [{lo:.3f}, {hi:.3f}]"
        )
    print("(linear discrete loop on the double integrator: exact b0, no saturation, no dead band)")
    return EXIT_OK


def cmd_tune(args) -> int:
    """The design rule (docs/design.md, "Choosing wc and w0") applied to the config's b0."""
    from .design import (
        B0_RATIO_RANGE,
        MAX_DRIVE_PER_COUNT,
        MIN_PHASE_MARGIN_DEG,
        OMEGA_RATIO,
        TD_ACCEL_SHARE,
        choose_bandwidths,
        design_joint,
        margin_problem,
        margin_report,
    )

    cfg = _load(args.config, margins=False)
    T = cfg.board.sample_period_s
    rows = []
    for j in cfg.joints:
        if args.joint and j.name != args.joint:
            continue
        wc, wo = choose_bandwidths(j, T)
        import dataclasses

        d = design_joint(dataclasses.replace(j, adrc=dataclasses.replace(j.adrc, omega_c=wc, omega_o=wo)), T)
        rep = margin_report(d)
        now = margin_problem(design_joint(j, T))
        rows.append(
            {
                "joint": j.name,
                "b0": j.adrc.b0,
                "omega_c": wc,
                "omega_o": wo,
                "td_accel_cps2": TD_ACCEL_SHARE * j.adrc.b0,
                **rep,
                "configured": {
                    "omega_c": j.adrc.omega_c,
                    "omega_o": j.adrc.omega_o,
                    "td_accel_cps2": j.adrc.td_accel_cps2,
                    "meets_margin": now is None,
                    "problem": now,
                },
            }
        )
    if args.joint and not rows:
        raise _Usage(f"{cfg.path}: --joint: no joint named {args.joint!r} (joints: {', '.join(cfg.joint_names)})")
    if args.json:
        print(json.dumps(rows, indent=2))
        return EXIT_OK
    lo, hi = B0_RATIO_RANGE
    print(
        f"design rule at T = {T:g} s: omega_o = {OMEGA_RATIO:g} x omega_c, the largest omega_c with <= "
        f"{MAX_DRIVE_PER_COUNT:g} drive per count and >= {MIN_PHASE_MARGIN_DEG:g} deg phase margin for true b0 in "
        f"[{lo:g}, {hi:g}] x design; td_accel = {TD_ACCEL_SHARE:g} x b0"
    )
    print(
        f"{'joint':<12}{'b0':>9}{'wc':>6}{'w0':>7}{'td_accel':>10}{'drive/count':>12}{'PM@lo':>7}{'PM@1':>7}{'PM@hi':>7}"
        f"   configured"
    )
    for r in rows:
        pm = list(r["phase_margin_deg"].values())
        c = r["configured"]
        same = (c["omega_c"], c["omega_o"], c["td_accel_cps2"]) == (r["omega_c"], r["omega_o"], r["td_accel_cps2"])
        print(
            f"{r['joint']:<12}{r['b0']:>9g}{r['omega_c']:>6g}{r['omega_o']:>7g}{r['td_accel_cps2']:>10g}"
            f"{r['drive_per_count']:>12.3f}{pm[0]:>7.1f}{pm[1]:>7.1f}{pm[2]:>7.1f}   "
            + (
                "= rule"
                if same
                else f"wc {c['omega_c']:g}, w0 {c['omega_o']:g}, td {c['td_accel_cps2']:g}"
                + ("" if c["meets_margin"] else f" FAILS: {c['problem']}")
            )
        )
    return EXIT_OK


def cmd_emit(args) -> int:
    from .header import render_header, write_atomic

    cfg = _load(args.config)
    text = render_header(cfg)
    out = pathlib.Path(args.output)
    if args.check:
        try:
            current = out.read_text(encoding="ascii")
        except FileNotFoundError:
            print(f"{PROG}: {out}: missing (run: {PROG} emit {args.config} -o {out})", file=sys.stderr)
            return EXIT_REFUSED
        except (OSError, UnicodeDecodeError) as exc:
            print(f"{PROG}: {out}: cannot read: {exc}", file=sys.stderr)
            return EXIT_REFUSED
        if current != text:
            print(
                f"{PROG}: {out}: stale, differs from what {args.config} produces "
                f"(config hash {cfg.config_hash}; run: {PROG} emit {args.config} -o {out})",
                file=sys.stderr,
            )
            return EXIT_REFUSED
        print(f"{out}: up to date (config hash {cfg.config_hash})")
        return EXIT_OK
    write_atomic(out, text)
    if getattr(args, "json", False):
        print(json.dumps({"wrote": str(out), "config_hash": cfg.config_hash, "joints": len(cfg.joints)}))
    else:
        print(f"wrote {out} (config hash {cfg.config_hash}, {len(cfg.joints)} joints)")
    return EXIT_OK


def _positive(name):
    def parse(text):
        try:
            v = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name} must be a number, got {text!r}") from None
        if not math.isfinite(v) or v <= 0:
            raise argparse.ArgumentTypeError(f"{name} must be a finite number > 0, got {text!r}")
        return v

    return parse


def cmd_zn(args) -> int:
    kp, td = ziegler_nichols_pd(args.ku, args.tu)
    if args.json:
        print(json.dumps({"kp": kp, "td": td}))
    else:
        print(
            f"Ziegler-Nichols PD (Table 4.1): Ku = {args.ku:g}, Tu = {args.tu:g} s  =>  Kp = 0.8 Ku = {kp:g},"
            f" Td = Tu/8 = {td:g} s"
        )
    return EXIT_OK


def cmd_plot(args) -> int:
    from .plots import plot_config

    cfg = _load(args.config)
    names = [args.joint] if args.joint else list(cfg.joint_names)
    if args.joint and args.joint not in cfg.joint_names:
        raise _Usage(f"{cfg.path}: --joint: no joint named {args.joint!r} (joints: {', '.join(cfg.joint_names)})")
    written = []
    show = sys.stderr.isatty() and not args.json
    bar = _progress_bar(len(names), "plotting", show)
    for name in names:
        written += plot_config(cfg, pathlib.Path(args.output), joint=name)
        if bar is not None:
            bar.update(1)
    if bar is not None:
        bar.close()
    if args.json:
        print(json.dumps({"wrote": [str(p) for p in written]}))
    else:
        for p in written:
            print(f"wrote {p}")
    return EXIT_OK


def _progress_bar(total, desc, show):
    """A tqdm bar on stderr when it is a terminal (None otherwise)."""
    if not show:
        return None
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, unit="joint", file=sys.stderr, leave=False)


def cmd_paper(args) -> int:
    from .paper import report_eq427

    print(report_eq427(json_out=args.json))
    return EXIT_OK


def cmd_identify(args) -> int:
    from .identify import LogError, check_identification, identify_b0, read_log

    try:
        t, q, u = read_log(args.log, joint=args.joint)
    except LogError as exc:
        raise _Usage(str(exc)) from None
    res = identify_b0(t, q, u, friction=args.friction)
    what = f"{args.log}" + (f": joint {args.joint}" if args.joint else "")
    try:
        check_identification(res, what)
    except ValueError as exc:
        raise _Usage(str(exc)) from None
    if args.json:
        print(json.dumps(res.to_json(), indent=2))
        return EXIT_OK
    print(f"{what}: {res.samples} samples, |u| up to {res.drive_span:.3g}")
    print(f"  b0   = {res.b0:.6g} counts/s^2 per unit drive   (put this in [joint.adrc] b0)")
    print(f"  load = {res.load_cps2:.6g} counts/s^2 (constant part of f: gravity, friction bias)")
    if args.friction:
        print(
            f"  Coulomb friction = {res.friction_cps2:.6g} counts/s^2 = {res.friction_drive:.3g} drive"
            "   ([joint.adrc] hold_friction_drive)"
        )
    print(f"  fit residual {res.rms_residual_counts:.3g} counts rms of {res.motion_counts:.3g} counts rms of motion")
    return EXIT_OK


def cmd_relay(args) -> int:
    from .identify import LogError, read_log, relay_autotune

    try:
        t, q, u = read_log(args.log)
        res = relay_autotune(t, q, u)
    except LogError as exc:
        raise _Usage(str(exc)) from None
    except ValueError as exc:
        raise _Usage(f"{args.log}: drive: {exc}") from None
    kp, td = ziegler_nichols_pd(res.ku, res.tu)
    if args.json:
        print(json.dumps({**res.to_json(), "kp": kp, "td": td}, indent=2))
        return EXIT_OK
    print(
        f"{args.log}: relay +-{res.relay_amplitude:.3g}, oscillation +-{res.amplitude_counts:.4g} counts over "
        f"{res.cycles} cycles"
    )
    print(f"  Ku = 4d/(pi a) = {res.ku:.6g} drive/count, Tu = {res.tu:.6g} s   ([joint.pd] ku, tu)")
    print(f"  Ziegler-Nichols PD: Kp = {kp:.6g}, Td = {td:.6g} s")
    return EXIT_OK


def cmd_sweep(args) -> int:
    import dataclasses

    import numpy as np

    from .design import design_joint, spectral_radius, step_metrics
    from .simulate import simulate_step

    cfg = _load(args.config)
    if args.joint not in cfg.joint_names:
        raise _Usage(f"{cfg.path}: --joint: no joint named {args.joint!r} (joints: {', '.join(cfg.joint_names)})")
    j = cfg.joint(args.joint)
    if args.method:
        j = dataclasses.replace(j, adrc=dataclasses.replace(j.adrc, method=args.method))
    d = design_joint(j, cfg.board.sample_period_s)
    step = args.step if args.step is not None else 0.2 * (j.soft_limits[1] - j.soft_limits[0])
    say = (lambda *a, **k: None) if args.json else print
    say(
        f"{j.name}: {d.method}, design b0 = {d.b0:g}; step of {step:g} counts with saturation, dead band and"
        " whole-count feedback; 4 s"
    )
    say(f"{'b0_true/b0':>10} {'stable':>7} {'settling 2%':>12} {'overshoot':>10} {'final error':>12}")
    rows = []
    for ratio in args.ratios:
        from .design import nominal_closed_loop

        stable = bool(spectral_radius(nominal_closed_loop(d, d.b0 * ratio).A) < 1.0)
        sim = simulate_step(d, step, 4.0, b0_plant=d.b0 * ratio, quantize=True)
        if not np.all(np.isfinite(sim.y)) or np.max(np.abs(sim.y)) > 100 * abs(step):
            say(f"{ratio:>10g} {str(stable):>7} {'diverges':>12}")
            rows.append({"b0_ratio": ratio, "stable": stable, "diverges": True})
            continue
        m = step_metrics(sim.t, sim.y, 0.0, step)
        say(
            f"{ratio:>10g} {str(stable):>7} {m['settling_s']:>11.3f}s {m['overshoot_pct']:>9.1f}%"
            f" {sim.y[-1] - step:>11.1f}"
        )
        rows.append(
            {
                "b0_ratio": ratio,
                "stable": stable,
                "diverges": False,
                "settling_s": round(float(m["settling_s"]), 6),
                "overshoot_pct": round(float(m["overshoot_pct"]), 4),
                "final_error_counts": round(float(sim.y[-1] - step), 4),
            }
        )
    if args.json:
        print(
            json.dumps({"joint": j.name, "method": d.method, "b0": d.b0, "step_counts": step, "rows": rows}, indent=2)
        )
    return EXIT_OK


def cmd_protocol(args) -> int:
    from . import protocol_tables

    try:
        return protocol_tables.run(check=args.check)
    except protocol_tables.SchemaError as exc:
        raise _Usage(str(exc)) from None


def build_parser() -> argparse.ArgumentParser:
    from edarm_config.version import __version__

    p = argparse.ArgumentParser(
        prog=PROG,
        description="ESO/ADRC and PD gain design and C-header generation for the ED-7220C controller (docs/design.md).",
    )
    p.add_argument("--version", action="version", version=f"{PROG} {__version__}")
    sub = p.add_subparsers(dest="command", metavar="COMMAND")

    d = sub.add_parser("design", help="per-joint gains, discrete observer poles, predicted settling time")
    d.add_argument("config", nargs="?", default=str(DEFAULT_CONFIG), help="robot TOML (default: %(default)s)")
    d.add_argument("--joint", help="only this joint")
    d.add_argument("--json", action="store_true", help="machine-readable output")
    d.set_defaults(func=cmd_design)

    e = sub.add_parser("emit", help="write the firmware gains header (atomically)")
    e.add_argument("config", help="robot TOML")
    e.add_argument("-o", "--output", required=True, help="header path, e.g. firmware/core/generated/edarm_gains.h")
    e.add_argument("--check", action="store_true", help="do not write; exit 1 if the header is missing or stale")
    e.add_argument("--json", action="store_true", help="machine-readable summary of what was written")
    e.set_defaults(func=cmd_emit)

    tu = sub.add_parser(
        "tune",
        help="the design rule: omega_c, omega_o, td_accel from b0, the sample rate and "
        "the robustness margin (docs/design.md)",
    )
    tu.add_argument("config", nargs="?", default=str(DEFAULT_CONFIG), help="robot TOML (default: %(default)s)")
    tu.add_argument("--joint", help="only this joint")
    tu.add_argument("--json", action="store_true")
    tu.set_defaults(func=cmd_tune)

    z = sub.add_parser("zn", help="Ziegler-Nichols PD gains from the ultimate gain and period (Table 4.1)")
    z.add_argument("--ku", required=True, type=_positive("--ku"), help="ultimate gain Ku")
    z.add_argument("--tu", required=True, type=_positive("--tu"), help="ultimate period Tu (s)")
    z.add_argument("--json", action="store_true")
    z.set_defaults(func=cmd_zn)

    pl = sub.add_parser("plot", help="step and Bode plots (PNG) of each joint's designed loop")
    pl.add_argument("config", help="robot TOML")
    pl.add_argument("-o", "--output", required=True, help="output folder")
    pl.add_argument("--joint", help="only this joint")
    pl.add_argument("--json", action="store_true", help="list the files written as JSON")
    pl.set_defaults(func=cmd_plot)

    i = sub.add_parser(
        "identify",
        help="estimate b0 (and a constant load, Coulomb friction) from a telemetry CSV; "
        "refuses b0 <= 0 or a poor fit (exit 2)",
    )
    i.add_argument("log", help="CSV as `edarm record` / `edarm identify JOINT` write: t, <joint>.pos, <joint>.drive")
    i.add_argument("--joint", help="the joint to identify when the log holds several")
    i.add_argument("--friction", action="store_true", help="also fit Coulomb friction (needs reversals: a relay log)")
    i.add_argument("--json", action="store_true")
    i.set_defaults(func=cmd_identify)

    rl = sub.add_parser("relay", help="Ku, Tu (and ZN PD gains) from a logged relay-feedback experiment")
    rl.add_argument("log", help="CSV with columns time (s), position (counts), drive (-1..1)")
    rl.add_argument("--json", action="store_true")
    rl.set_defaults(func=cmd_relay)

    sw = sub.add_parser("sweep", help="robustness: step response when the real b0 differs from the design's")
    sw.add_argument("config", help="robot TOML")
    sw.add_argument("--joint", required=True)
    sw.add_argument("--method", choices=("tustin", "zoh_current"), help="override the joint's method")
    sw.add_argument("--step", type=float, help="step size in counts (default: 20 %% of the soft range)")
    sw.add_argument(
        "--ratios",
        type=_positive("--ratios"),
        nargs="+",
        default=[0.25, 0.5, 0.75, 1.0, 1.5, 2.0, 3.0, 4.0, 5.0],
        help="b0_true/b0 values",
    )
    sw.add_argument("--json", action="store_true")
    sw.set_defaults(func=cmd_sweep)

    pr = sub.add_parser("protocol", help="write the protocol tables (C++, Python, docs) from protocol/protocol.toml")
    pr.add_argument("--check", action="store_true", help="do not write; exit 1 if a generated file is stale")
    pr.set_defaults(func=cmd_protocol)

    pe = sub.add_parser("paper-eq427", help="show that the paper's printed eq. 4.27 coefficients are no Tustin ESO")
    pe.add_argument("--json", action="store_true")
    pe.set_defaults(func=cmd_paper)
    return p


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help(sys.stderr)
        return EXIT_USAGE
    try:
        return int(args.func(args) or 0)
    except ConfigError as exc:  # already "<file>: <field>: <reason>"
        print(str(exc), file=sys.stderr)
        return EXIT_USAGE
    except _Usage as exc:
        print(f"{PROG}: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except BrokenPipeError:  # `edarm-design design | head`: not an error
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return EXIT_OK
    except OSError as exc:
        print(f"{PROG}: {getattr(exc, 'filename', '') or ''}: {exc.strerror or exc}", file=sys.stderr)
        return EXIT_USAGE


if __name__ == "__main__":
    sys.exit(main())
