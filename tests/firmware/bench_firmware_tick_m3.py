"""Benchmark (not a test): Cortex-M3 instructions of one firmware control tick.

    .venv/bin/python tests/firmware/bench_firmware_tick_m3.py

Builds the core with the firmware's Cortex-M3 flags (`make -C firmware arm-bench`:
arm-none-eabi-g++ -std=gnu++11 -Os -mcpu=cortex-m3 -mthumb, newlib-nano, soft float) around
firmware/tests/arm_bench_main.cpp, runs Board::tick() under the Unicorn CPU emulator and counts
executed instructions, software float helpers included (the SAM3X has no FPU). The time column
assumes 1.5 cycles per instruction at 84 MHz (flash wait states, branches); the HAL's pin and
register accesses are not included. Measure on a Due (DWT cycle counter) for the real figure.

Needs arm-none-eabi-g++ (Debian gcc-arm-none-eabi, libnewlib-arm-none-eabi) and the Python
package `unicorn`; says so and exits 2 if either is missing.
"""

from __future__ import annotations

import pathlib
import subprocess
import sys

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))   # tests/: the shared harness
from m3_unicorn import CPI, M3Runner, frame, micros, missing_tool  # noqa: E402

REPO = pathlib.Path(__file__).resolve().parents[2]
ELF = REPO / "firmware" / "build" / "arm" / "edarm_bench.elf"
MEM_SIZE = 0x200000
PERIOD_US = 1000.0


def measure() -> list[tuple[str, int]]:
    """(scenario, instructions) for each measured call; builds the image first."""
    subprocess.run(["make", "--no-print-directory", "-s", "-C", str(REPO / "firmware"), "arm-bench"], check=True)
    m3 = M3Runner(ELF, MEM_SIZE)
    call, feed = m3.call, m3.feed

    def ticks(n: int) -> list[int]:
        return [call("bench_tick") for _ in range(n)]

    rows = []
    call("bench_setup")
    ticks(3)   # power-up tick, hello
    feed(frame("1 hello"))
    ticks(2)
    rows.append(("hold, 6 joints ADRC, no telemetry", max(ticks(20))))
    feed(frame("2 move base=7500"))
    rows.append(("tick parsing a frame (move, refused: not homed)", ticks(1)[0]))
    rows.append(("six LSPB samples (profiled motion adds this)", call("bench_lspb_six")))
    call("bench_pd_all")
    rows.append(("hold, 6 joints PD", max(ticks(20))))
    call("bench_adrc_all")
    call("bench_home_all")
    rows.append(("homing, 6 joints seeking", max(ticks(20))))
    feed(frame("3 stop"))
    ticks(100)
    feed(frame("4 telem 200"))
    ticks(2)
    tel = ticks(25)
    rows.append(("tick emitting a 6-joint telemetry line (200 Hz)", max(tel)))
    return rows


def main() -> int:
    missing = missing_tool()
    if missing:
        print(f"needs {missing}", file=sys.stderr)
        return 2
    rows = measure()
    worst = max(n for _, n in rows)

    print(f"{'Cortex-M3 (-Os, soft float), per call':52s} {'instructions':>12s} {'~us @84MHz':>11s} {'% of tick':>9s}")
    for name, n in rows:
        us = micros(n)
        print(f"{name:52s} {n:12d} {us:11.1f} {100 * us / PERIOD_US:8.1f}%")
    print(f"worst tick: {worst} instructions ~ {micros(worst):.0f} us of the {PERIOD_US:.0f} us period "
          f"(time = instructions x {CPI} cycles / 84 MHz; HAL not included)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
