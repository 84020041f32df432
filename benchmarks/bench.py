"""`make bench`: every real-time figure of the firmware and the emulator, in one command.

    .venv/bin/python benchmarks/bench.py [--quick]

1. Cortex-M3 cost of the control tick per scenario, of each host frame kind, and the longest
   interrupt-masked section each command kind takes
   (tests/firmware/bench_firmware_tick_m3.py: issued instructions on the Unicorn model,
   cycles from the stated flash wait-state model).
2. Cross-build flash / RAM and the forbidden-symbol check (`make -C firmware arm`).
3. The fixed-point controller: bit-exact replay of the golden run (Python model, native,
   Cortex-M3), its M3 cost per joint and tick, and its distance from the float64 reference
   (open loop along the golden trajectory; closed loop on the golden plant, beside float32's).
4. The emulator's real-time factor (`edarm-sim bench`), several runs: median and range
   (wall-clock: it varies with the machine's load, which is why it is a benchmark and not
   a test), at 1 kHz and with a 10 kHz build of the firmware.

Instruction counts are deterministic; the budget test (tests/firmware/test_firmware_tick_budget.py)
asserts them. Needs arm-none-eabi-g++ and unicorn for part 1-2 (says what to install).
"""

from __future__ import annotations

import argparse
import json
import pathlib
import statistics
import subprocess
import sys

REPO = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "tests"))
sys.path.insert(0, str(REPO / "tests" / "firmware"))

import bench_firmware_tick_m3 as tick_bench  # noqa: E402
import bench_overrun_m3 as overrun_bench  # noqa: E402
import control_rate  # noqa: E402
import fixed_point_replay as replay  # noqa: E402
from m3_unicorn import missing_tool  # noqa: E402

SIM = REPO / ".venv" / "bin" / "edarm-sim"


def section(title: str) -> None:
    print(f"\n== {title}")


def fixed_point(m3: bool) -> None:
    import tempfile

    from edarm_codegen import fixed_point as fp

    section("fixed-point controller (edarm_codegen.fixed_point, firmware/core/controller_q.cpp)")
    qg, ticks = replay.golden_inputs()
    expected = replay.python_run(qg, ticks)
    with tempfile.TemporaryDirectory() as tmp:
        tmp = pathlib.Path(tmp)
        native = replay.native_run(replay.build_native(tmp), qg, ticks)
        print(f"golden run, {len(ticks)} joint-ticks: native == Python model: {native == expected}")
        if m3:
            runner = replay.m3_runner(replay.build_m3(tmp), qg)
            got, _ = replay.m3_run(runner, ticks)
            print(f"golden run: Cortex-M3 == Python model: {got == expected}")
            _, cost = replay.m3_run(replay.m3_runner(replay.build_m3(tmp), qg), ticks[:4000], count=True)
            cost.sort()
            print(
                f"M3 instructions per joint-tick (select/compute/commit + the replay loop's copy-out): "
                f"median {cost[len(cost) // 2]}, max {cost[-1]}"
            )
    from edarm_codegen import golden
    from edarm_codegen.reference import ADRC

    gains = golden.load_gains(REPO / "tests" / "golden" / "controller_run_gains.txt")
    ctl = {j: fp.QController(fp.quantize(c)) for j, c in gains.items()}
    worst = [0.0, 0.0, 0.0]
    for _k, j, event, r, y, u, z1, z2, z3, r_dot, r_ddot in golden.load_run(
        REPO / "tests" / "golden" / "controller_run.csv"
    ):
        c = ctl[j]
        rq, yi = fp.to_q(r, fp.POS_Q), int(y)
        c.event(event, rq, yi)
        c.compute(rq, yi, fp.to_q(r_dot, fp.POS_Q), fp.to_q(r_ddot, fp.ACC_Q))
        if c.mode == ADRC:
            for i, (a, b) in enumerate(zip(c.estimate(), (z1, z2, z3))):
                worst[i] = max(worst[i], abs(a - b))
        c.commit(fp.to_q(u, fp.U_Q), yi)
    print(
        f"observer vs float64 along the golden run (its y and applied u): |dz1| <= {worst[0]:.2g} counts, "
        f"|dz2| <= {worst[1]:.2g} counts/s, |dz3| <= {worst[2]:.3g} counts/s^2"
    )


def emulator_10khz(duration: float) -> None:
    import os
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        tmp = pathlib.Path(tmp)
        config = control_rate.config_at(10000, None, tmp)
        lib = control_rate.build_sil(config, tmp)
        env = dict(os.environ, EDARM_SIL_LIB=str(lib))
        section("10 kHz build (sample_period_s = 1e-4, the config's omega_o) on the emulator")
        step = [
            str(REPO / ".venv" / "bin" / "edarm"),
            "--port",
            f"sim://?config={config}",
            "--config",
            str(config),
            "--json",
            "step",
            "base",
            "1000",
        ]
        proc = subprocess.run(step, capture_output=True, text=True, env=env)
        if proc.returncode == 0:
            r = json.loads(proc.stdout)
            print(
                f"edarm step base 1000 (ADRC): rise {r['rise_time_s']} s, settling {r['settling_time_s']} s, "
                f"overshoot {r['overshoot_pct']} %, steady-state error {r['steady_state_error_counts']} counts"
            )
        else:
            print(f"edarm step failed: {proc.stderr.strip()}")
        cmd = [str(SIM), "bench", "--json", "--duration", str(duration), "--config", str(config)]
        proc = subprocess.run(cmd, capture_output=True, text=True, env=env)
        if proc.returncode == 0:
            r = json.loads(proc.stdout.strip().splitlines()[-1])
            print(
                f"edarm-sim bench: ticks {r['ticks']}, faults {r['faults']}, overruns {r['overruns']}, max tracking "
                f"error {r['max_tracking_error_counts']} counts, real-time factor {r['realtime_factor']}x"
            )
        else:
            print(f"edarm-sim bench failed: {proc.stderr.strip()}")


def emulator_rtf(runs: int, duration: float) -> None:
    cmd = [str(SIM), "bench", "--json", "--duration", str(duration)]
    section(f"emulator real-time factor: {' '.join(['edarm-sim', *cmd[1:]])}, {runs} runs")
    results = []
    for _ in range(runs):
        proc = subprocess.run(cmd, capture_output=True, text=True)
        if proc.returncode != 0:
            print(f"edarm-sim bench failed: {proc.stderr.strip()}")
            return
        results.append(json.loads(proc.stdout.strip().splitlines()[-1]))
    for key in ("realtime_factor", "board_only_realtime_factor"):
        vals = [r[key] for r in results]
        print(f"{key:28s} median {statistics.median(vals):8.1f}x  range {min(vals):.1f}..{max(vals):.1f}x")
    last = results[-1]
    print(
        f"{'telemetry lines':28s} {last['telemetry_lines']}  overruns {last['overruns']}  "
        f"sample period {last['sample_period_s'] * 1e3:g} ms, {last['joints']} joints"
    )


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="one emulator run of 5 s instead of 5 of 20 s")
    args = ap.parse_args()
    missing = missing_tool()
    if missing:
        print(f"== Cortex-M3 benchmarks skipped: install {missing}")
    else:
        section("Cortex-M3 control tick and host frames (issued instructions, Unicorn model)")
        print(tick_bench.table(tick_bench.measure()))
        section("Frame patterns against the 1 and 10 kHz periods (masked sections + worst interrupt)")
        print(overrun_bench.table(overrun_bench.measure()))
        section("cross-build size: make -C firmware arm")
        out = subprocess.run(
            ["make", "--no-print-directory", "-s", "-C", str(REPO / "firmware"), "arm"],
            capture_output=True,
            text=True,
            check=True,
        ).stdout
        print(out.strip())
    fixed_point(m3=not missing)
    emulator_rtf(1 if args.quick else 5, 5.0 if args.quick else 20.0)
    emulator_10khz(1.0 if args.quick else 5.0)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
