"""`edarm identify JOINT`: a bounded relay experiment on the board, logged, and the joint's
b0, Coulomb friction and load identified from it (edarm_codegen.identify)."""

from __future__ import annotations

import math

from edarm_config.errors import BoardRefused, UsageError

from .common import add_json_argument, add_port_argument, open_arm, print_json

DEFAULT_AMPLITUDE = 0.5  # drive: breaks away the gravity-loaded joints (edarm.demo relay)
DEFAULT_HYSTERESIS = 30.0  # counts: a swing of tens of counts, long against the telemetry period
DEFAULT_DURATION_S = 1.5
EXCURSION_LIMIT_COUNTS = 300  # the relay oscillates a few counts; more means something is wrong


def register(sub) -> None:
    p = sub.add_parser(
        "identify",
        help="identify a joint's b0 (and friction, load) with a bounded relay experiment",
        description="Relay the joint +-AMPLITUDE drive about where it holds for DURATION "
        "seconds (it oscillates a few counts), log the telemetry as CSV "
        "(t, <joint>.pos, <joint>.ref, <joint>.drive) and fit q'' = b0*u + f - "
        "fc*sign(q'). Refuses (exit 2) a start too close to a soft limit, b0 <= 0 "
        "or a poor fit; the joint ends holding under its configured controller.",
    )
    p.add_argument("joint", metavar="JOINT")
    p.add_argument("--csv", metavar="CSV", help="also keep the log here (the one telemetry CSV schema)")
    p.add_argument("--amplitude", type=float, default=DEFAULT_AMPLITUDE, help="relay drive (default %(default)s)")
    p.add_argument("--duration", type=float, default=DEFAULT_DURATION_S, help="seconds (default %(default)s)")
    add_port_argument(p)
    add_json_argument(p)
    p.set_defaults(func=cmd_identify)


def run_identification(
    arm,
    joint: str,
    amplitude: float = DEFAULT_AMPLITUDE,
    duration: float = DEFAULT_DURATION_S,
    csv_path: str | None = None,
):
    """The experiment and the fit; returns (Identification, recording arrays). Raises
    UsageError (exit 2) for bad arguments, an unsafe start or an unusable fit, BoardRefused (exit
    1) when the board faults."""
    from edarm_codegen.identify import check_identification, identify_b0

    j = arm._joint(joint)
    if not (math.isfinite(amplitude) and 0.05 <= amplitude <= j.adrc.drive_limit):
        raise UsageError(f"{joint}: --amplitude must be in [0.05, {j.adrc.drive_limit:g}] (got {amplitude:g})")
    if not (math.isfinite(duration) and 0.3 <= duration <= 10.0):
        raise UsageError(f"{joint}: --duration must be 0.3..10 s (got {duration:g})")
    st = arm.status()["joints"][joint]
    if not st["homed"]:
        raise BoardRefused(f"{joint} is not homed: run `edarm home {joint}` first", code="E_NOT_HOMED")
    pos = st["position"]
    lo, hi = j.soft_limits
    if pos - EXCURSION_LIMIT_COUNTS < lo or pos + EXCURSION_LIMIT_COUNTS > hi:
        raise UsageError(
            f"{joint}: at {pos} counts the experiment could pass a soft limit [{lo}, {hi}] "
            f"(it needs {EXCURSION_LIMIT_COUNTS} counts of room each way): move the joint inward first"
        )
    kind = j.controller if j.controller != "off" else "adrc"
    arm.set_relay(joint, amplitude, DEFAULT_HYSTERESIS)
    try:
        data = arm.record(duration)
    finally:
        arm.set_controller(joint, kind)
    faults = arm.status()["joints"][joint]["faults"]
    if faults:
        raise BoardRefused(f"{joint}: the identification experiment faulted ({', '.join(faults)})")
    t, q, u = data["t"], data[joint]["pos"], data[joint]["drive"]
    if t.size < 10:
        raise BoardRefused(f"{joint}: too little telemetry ({t.size} samples) to identify")
    if abs(q - pos).max() > EXCURSION_LIMIT_COUNTS:
        raise UsageError(
            f"{joint}: the joint moved {abs(q - pos).max():.0f} counts during the experiment "
            f"(more than {EXCURSION_LIMIT_COUNTS}): no usable relay oscillation"
        )
    if csv_path:
        from ..plotting import write_csv

        write_csv(
            csv_path,
            {"t": t, "tick": data["tick"], f"{joint}.pos": q, f"{joint}.ref": data[joint]["ref"], f"{joint}.drive": u},
        )
    res = identify_b0(t, q, u, friction=True)
    try:
        check_identification(res, f"joint {joint}")
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    return res, data


def cmd_identify(args) -> int:
    with open_arm(args) as arm:
        arm._joint(args.joint)
        res, _ = run_identification(arm, args.joint, args.amplitude, args.duration, args.csv)
    from edarm_codegen.identify import feasible_motion

    limits = feasible_motion(res, arm.config.board.supply_voltage_v)
    out = {"joint": args.joint, **res.to_json(), "csv": args.csv, "feasible_motion": limits}
    if getattr(args, "json", False):
        print_json(out)
        return 0
    print(
        f"{args.joint}: relay +-{args.amplitude:g} drive for {args.duration:g} s, {res.samples} samples"
        + (f" -> {args.csv}" if args.csv else "")
    )
    print(f"  b0 = {res.b0:.5g} counts/s^2 per unit drive      ([joint.adrc] b0)")
    print(f"  Coulomb friction = {res.friction_drive:.3g} drive     ([joint.adrc] hold_friction_drive)")
    print(f"  load = {res.load_cps2:.4g} counts/s^2 = {res.load_cps2 / res.b0:.3g} drive (gravity at this pose)")
    if res.damping_per_s > 0:
        print(
            f"  speed damping = {res.damping_per_s:.3g} 1/s: full drive reaches ~{res.b0 / res.damping_per_s:.0f} counts/s"
        )
    print(f"  fit residual {res.rms_residual_counts:.2g} counts rms of {res.motion_counts:.2g} counts rms of motion")
    print(
        f"  profile limits if this is the rated payload, at {limits['supply_fraction']:.0%} supply: "
        f"max_speed_cps <= {limits['max_speed_cps']:.0f}, max_accel_cps2 <= {limits['max_accel_cps2']:.0f}"
        "   ([joint.motion]; identify with the rated payload held)"
    )
    return 0
