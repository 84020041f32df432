"""`edarm demo`: the paper's PD-versus-ADRC experiment, on the emulator by default."""

from __future__ import annotations

import json
import sys


def register(sub) -> None:
    p = sub.add_parser(
        "demo",
        help="reproduce the paper's PD-versus-ADRC step experiment (emulator by default)",
        description="Design the gains, home the arm, run Ziegler-Nichols on it, then step "
        "base, shoulder, elbow and wrist alone and together under PD and ADRC; "
        "print a table and write metrics.json, plots and CSVs.",
    )
    p.add_argument(
        "--port",
        default=None,
        help="serial URL of the board (default: the in-process emulator sim://demo?seed=1; "
        "EDARM_PORT is not used here so that a plain `edarm demo` never moves a real arm)",
    )
    p.add_argument("--out", default="demo_out", help="output folder (default: demo_out)")
    p.add_argument("--json", action="store_true", help="print metrics.json to stdout instead of the table")
    p.add_argument(
        "--pd-gains",
        choices=("zn", "config"),
        default="zn",
        help="PD gains from a relay / Ziegler-Nichols experiment on the arm (default) or from the config's [joint.pd]",
    )
    p.add_argument(
        "--signs",
        default="++++",
        metavar="SSSS",
        help="step directions of base, shoulder, elbow, wrist_pitch, e.g. +-++ (default ++++)",
    )
    p.add_argument(
        "--robustness",
        action="store_true",
        help="also run ADRC against PD off the happy path (edarm.control_bench): up/down and small "
        "steps, disturbances, LSPB tracking, profiled moves, over plant variants (emulator only; "
        "~4 min); adds robustness.json and prints the must-show figures",
    )
    p.add_argument("--full", action="store_true", help="with --robustness: every variant and controller (longer)")
    p.set_defaults(func=_run)


def _run(args) -> int:
    from ..demo import ADRC_MAX_OVERSHOOT_PCT, ADRC_MAX_SSE_COUNTS, run_demo, table

    from .common import check_output_dir, load_local_config

    check_output_dir(args.out)  # before anything moves
    config = load_local_config(args)  # --config: the host's checks and the emulator's board
    log = (lambda s: print(s, file=sys.stderr)) if args.json else print
    result = run_demo(args.port, args.out, log=log, config=config, pd_source=args.pd_gains, signs=args.signs)
    if args.json:
        json.dump(result, sys.stdout, indent=2)
        print()
    else:
        print()
        print(table(result["runs"]))
        print()
        for name, line in result["conclusions"].items():
            print(f"{name}: {line}")
        print()
        print(f"outputs in {args.out}/ (metrics.json, <joint>.png, <joint>_<controller>_<mode>.csv)")
        print(f"demo wall time: {result['wall_s']:.1f} s")
    if args.robustness:
        from ..control_bench import write_robustness

        figs_ok = write_robustness(args.out, full=args.full, log=log)
        if not figs_ok:
            print("edarm demo: some robustness figures miss their goal (see above; docs/design.md)", file=sys.stderr)
    bad = [
        r
        for r in result["runs"]
        if r["controller"] == "adrc"
        and (
            abs(r["steady_state_error_counts"]) > ADRC_MAX_SSE_COUNTS
            or (r["overshoot_pct"] or 0) > ADRC_MAX_OVERSHOOT_PCT
        )
    ]
    if bad:
        print(
            "edarm demo: ADRC missed its targets on " + ", ".join(f"{r['joint']} ({r['mode']})" for r in bad),
            file=sys.stderr,
        )
        return 1
    return 0
