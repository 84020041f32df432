"""Benchmark (not a test): Cortex-M3 instructions the protocol spends inside the control tick.

    .venv/bin/python tests/protocol/bench_protocol_m3.py

Builds firmware/core/protocol_*.cpp with the firmware's Cortex-M3 flags
(arm-none-eabi-g++ -std=gnu++11 -Os -mcpu=cortex-m3 -mthumb) together with a minimal board
(tests/protocol/m3_bench/protocol_m3_bench.cpp), runs the functions under the Unicorn CPU
emulator and counts executed instructions (software float helpers included). The time
column assumes 1.5 cycles per instruction at 84 MHz (SAM3X flash wait states; the real CPI
depends on the flash accelerator and branches): measure on a Due for the real figure.

Needs arm-none-eabi-g++ (Debian gcc-arm-none-eabi, libnewlib-arm-none-eabi) and the Python
package `unicorn` (pip install unicorn); says so and exits 2 if either is missing.
"""

from __future__ import annotations

import pathlib
import subprocess
import sys
import tempfile

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))  # tests/: the shared harness
from m3_unicorn import CPI, F_CPU, M3Runner, firmware_arm_cflags, frame, missing_tool  # noqa: E402

REPO = pathlib.Path(__file__).resolve().parents[2]
SOURCES = [
    REPO / "tests" / "protocol" / "m3_bench" / "protocol_m3_bench.cpp",
    *sorted((REPO / "firmware" / "core").glob("protocol_*.cpp")),
]
FLAGS = list(firmware_arm_cflags())  # the firmware's own Cortex-M3 flags (firmware/Makefile)
LINK = ["-nostartfiles", "--specs=nano.specs", "--specs=nosys.specs", "-Wl,--gc-sections", "-Wl,-e,bench_entry"]
MEM_SIZE = 0x100000


def build(tmp: pathlib.Path) -> pathlib.Path:
    elf = tmp / "protocol_m3_bench.elf"
    cmd = ["arm-none-eabi-g++", *FLAGS, f"-I{REPO / 'firmware' / 'core'}", *LINK, "-o", str(elf), *map(str, SOURCES)]
    subprocess.run(cmd, check=True)
    return elf


def measure() -> list[tuple[str, int]]:
    """(what, instructions) rows; raises RuntimeError naming what is missing."""
    missing = missing_tool()
    if missing:
        raise RuntimeError(f"needs {missing}")
    return _measure()


def main() -> int:
    try:
        rows = measure()
    except RuntimeError as exc:
        print(exc, file=sys.stderr)
        return 2
    print(f"{'Cortex-M3 (-Os), per call':45s} {'instructions':>12s} {'~us @84MHz':>11s}")
    for name, n in rows:
        print(f"{name:45s} {n:12d} {n * CPI / F_CPU * 1e6:11.1f}")
    print(f"(time = instructions x {CPI} cycles / 84 MHz; a 1 kHz tick has 1000 us)")
    return 0


def _measure() -> list[tuple[str, int]]:
    with tempfile.TemporaryDirectory() as tmp:
        m3 = M3Runner(build(pathlib.Path(tmp)), MEM_SIZE)
        call, feed = m3.call, m3.feed

        call("bench_setup")
        feed(frame("1 hello"))
        rows = []
        rows.append(("tick, telemetry off", call("bench_tick")))
        rows.append(("frame: 2 q 20 base=7510 shoulder=1205", feed(frame("2 q 20 base=7510 shoulder=1205"))))
        rows.append(
            (
                "frame: 3 move (6 joints)",
                feed(frame("3 move base=7500 shoulder=1200 elbow=1700 wrist_pitch=2250 wrist_roll=3115 gripper=750")),
            )
        )
        rows.append(("frame: 4 status (reply ~360 bytes)", feed(frame("4 status"))))
        rows.append(
            (
                "retransmission of 3 (history reply)",
                feed(frame("3 move base=7500 shoulder=1200 elbow=1700 wrist_pitch=2250 wrist_roll=3115 gripper=750")),
            )
        )
        bad_crc = b"5 move base=" + b"0" * 137 + b"1*00000000"  # longest line the board reads
        assert len(bad_crc) == 159
        rows.append(("159-byte line, bad CRC", feed(bad_crc + b"\n")))
        rows.append(("200-byte over-long line", feed(b"A" * 200 + b"\n")))
        feed(frame("5 telem 200"))
        ticks = [call("bench_tick") for _ in range(10)]
        rows.append(("tick emitting a telemetry line", max(ticks)))
        rows.append(("tick between telemetry lines", min(ticks)))
    return rows


if __name__ == "__main__":
    raise SystemExit(main())
