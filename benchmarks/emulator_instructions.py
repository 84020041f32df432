"""Machine-independent cost of `edarm-sim bench`'s timed phase: x86 instructions per control
tick (firmware core + plant + link + the in-process host's Python), counted by valgrind's
callgrind over exactly that phase (instrumentation switched on after homing and planning, off
after the telemetry is decoded). Wall-clock real-time factors depend on the machine and its
load; this count does not (to within a fraction of a percent).

    .venv/bin/python benchmarks/emulator_instructions.py [--duration 10] [--telemetry-hz 50]
    .venv/bin/python benchmarks/emulator_instructions.py --plant-only   # the plant alone

Needs valgrind (Debian: apt-get install valgrind); takes ~1-3 min (the run is ~50x slower
under valgrind). Real time at a given speed: ticks/s = (instructions per second of one core)
/ (instructions per tick); e.g. 1000x real time at 1 kHz needs 1e6 ticks/s.
"""

from __future__ import annotations

import argparse
import os
import pathlib
import re
import shutil
import subprocess
import sys
import tempfile

REPO = pathlib.Path(__file__).resolve().parents[1]
PY = REPO / ".venv" / "bin" / "python"

# Runs inside valgrind: the bench with callgrind instrumentation around the timed phase.
CHILD = r"""
import os, subprocess, sys
import hil_sim.bench as b
def toggle(state):
    subprocess.run(["callgrind_control", "-i", state, str(os.getpid())], capture_output=True, check=False)
plan, decode_c, decode_t = b._plan, b.decode_compact_telemetry, b.decode_telemetry
def _plan(*a, **k):
    r = plan(*a, **k); toggle("on"); return r
def _off(fn):
    def wrapped(*a, **k):
        r = fn(*a, **k); toggle("off"); return r
    return wrapped
b._plan, b.decode_compact_telemetry, b.decode_telemetry = _plan, _off(decode_c), _off(decode_t)
r = b.run_bench(float(sys.argv[1]), telemetry_hz=int(sys.argv[2]), telemetry_format=sys.argv[3])
print("TICKS", r["ticks"], "LINES", r["telemetry_lines"], "SKIPPED", r["telemetry_skipped"])
"""

# The plant alone (no board): every joint driven (alternating signs, reversed every second),
# instructions counted inside the native calls only (callgrind --toggle-collect=ffi_call*).
CHILD_PLANT = r"""
import sys
from edarm_config import load_config
from hil_sim.params import load_params
from hil_sim.plant import BRIDGE_DRIVE, Plant
config = load_config()
pl = Plant(config, load_params(joint_names=config.joint_names), seed=0)
n = len(pl.names)
for j in range(n):
    pl.set_manual(j, 0.3 if j % 2 else -0.2, BRIDGE_DRIVE)
ticks = int(round(float(sys.argv[1]) / pl.dt))
done = 0
while done < ticks:
    done += pl.run(min(1000, ticks - done))
    for j in range(n):
        pl.set_manual(j, -pl.manual.duty[j], BRIDGE_DRIVE)
print("TICKS", done)
"""


def callgrind(tmp: str, script: str, options: list[str], args: list[str]) -> subprocess.CompletedProcess:
    """SCRIPT run by the project's Python under valgrind's callgrind with OPTIONS."""
    child = pathlib.Path(tmp) / "child.py"
    child.write_text(script)
    return subprocess.run(
        ["valgrind", "--tool=callgrind", *options, str(PY if PY.exists() else sys.executable), str(child), *args],
        cwd=REPO,
        capture_output=True,
        text=True,
        env={**os.environ, "PYTHONPATH": str(REPO)},
    )


def plant_only(duration: float) -> int:
    with tempfile.TemporaryDirectory() as tmp:
        proc = callgrind(
            tmp, CHILD_PLANT, ["--toggle-collect=ffi_call*", "--callgrind-out-file=/dev/null"], [str(duration)]
        )
    m = re.search(r"TICKS (\d+)", proc.stdout)
    total = re.search(r"Collected\s*:\s*([\d,]+)", proc.stderr)
    if proc.returncode != 0 or not m or not total:
        print(f"emulator_instructions: the run failed:\n{proc.stdout}\n{proc.stderr[-2000:]}", file=sys.stderr)
        return 1
    ticks = int(m.group(1))
    instructions = int(total.group(1).replace(",", ""))
    print(f"plant alone, {ticks} ticks, every joint driven: {instructions / ticks:,.0f} x86 instructions per tick")
    return 0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=None, help="simulated seconds (default 10; 8 with --plant-only)")
    ap.add_argument("--telemetry-hz", type=int, default=50)
    ap.add_argument("--telemetry-format", choices=("compact", "text"), default="compact")
    ap.add_argument("--plant-only", action="store_true", help="the plant alone (no board, no host), 8 s")
    args = ap.parse_args(argv)
    if not shutil.which("valgrind") or not shutil.which("callgrind_control"):
        print("emulator_instructions: needs valgrind (Debian: apt-get install valgrind)", file=sys.stderr)
        return 2
    if args.plant_only:
        return plant_only(args.duration or 8.0)
    args.duration = args.duration or 10.0
    with tempfile.TemporaryDirectory() as tmp:
        out = pathlib.Path(tmp) / "callgrind.out"
        proc = callgrind(
            tmp,
            CHILD,
            ["--instr-atstart=no", f"--callgrind-out-file={out}"],
            [str(args.duration), str(args.telemetry_hz), args.telemetry_format],
        )
        m = re.search(r"TICKS (\d+) LINES (\d+) SKIPPED (\S+)", proc.stdout)
        total = re.search(r"I\s+refs:\s+([\d,]+)", proc.stderr)
        if proc.returncode != 0 or not m or not total:
            print(f"emulator_instructions: the run failed:\n{proc.stdout}\n{proc.stderr[-2000:]}", file=sys.stderr)
            return 1
        ticks = int(m.group(1))
        instructions = int(total.group(1).replace(",", ""))
        native = 0
        if shutil.which("callgrind_annotate"):
            ann = subprocess.run(
                ["callgrind_annotate", "--inclusive=yes", str(out)], capture_output=True, text=True
            ).stdout
            for line in ann.splitlines():
                if "plant_runner.c:" in line and "run_loop" in line or re.search(r"plant_runner\.c:0x", line):
                    native = max(native, int(line.split()[0].replace(",", "")))
    print(
        f"edarm-sim bench timed phase, {args.duration:g} s simulated, telemetry {args.telemetry_hz} Hz "
        f"{args.telemetry_format}: {ticks} ticks, {m.group(2)} lines, {m.group(3)} skipped"
    )
    print(
        f"x86 instructions per control tick: {instructions / ticks:,.0f} in all"
        + (
            f", {native / ticks:,.0f} native (firmware core + plant + link), "
            f"{(instructions - native) / ticks:,.0f} Python host and glue"
            if native
            else ""
        )
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
