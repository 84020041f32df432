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

import zlib
import pathlib
import shutil
import struct
import subprocess
import sys

REPO = pathlib.Path(__file__).resolve().parents[2]
ELF = REPO / "firmware" / "build" / "arm" / "edarm_bench.elf"
MEM_BASE, MEM_SIZE = 0x0, 0x200000
STACK_TOP = 0x1FF000
RETURN_ADDR = 0x1FFF00        # the runner stops when a called function returns here
CPI, F_CPU, PERIOD_US = 1.5, 84e6, 1000.0


def frame(body: str) -> bytes:
    b = body.encode()
    return b + b"*%08X\n" % zlib.crc32(b)


def load(uc, elf: pathlib.Path) -> dict:
    data = elf.read_bytes()
    e_phoff, = struct.unpack_from("<I", data, 28)
    e_phentsize, e_phnum = struct.unpack_from("<HH", data, 42)
    for i in range(e_phnum):
        p_type, p_offset, p_vaddr, _, p_filesz, _, _, _ = struct.unpack_from("<8I", data, e_phoff + i * e_phentsize)
        if p_type == 1 and p_filesz:   # PT_LOAD; .bss stays zero (fresh mapping)
            uc.mem_write(p_vaddr, data[p_offset:p_offset + p_filesz])
    nm = subprocess.run(["arm-none-eabi-nm", str(elf)], capture_output=True, text=True, check=True).stdout
    return {parts[2]: int(parts[0], 16) for parts in (line.split() for line in nm.splitlines()) if len(parts) == 3}


def missing_tool() -> str | None:
    """What to install for this benchmark, or None when everything is there."""
    if not shutil.which("arm-none-eabi-g++"):
        return "arm-none-eabi-g++: apt-get install gcc-arm-none-eabi libnewlib-arm-none-eabi"
    try:
        import unicorn  # noqa: F401
    except ImportError:
        return "the Python package unicorn: .venv/bin/pip install unicorn"
    return None


def measure() -> list[tuple[str, int]]:
    """(scenario, instructions) for each measured call; builds the image first."""
    import unicorn
    from unicorn import arm_const
    subprocess.run(["make", "--no-print-directory", "-s", "-C", str(REPO / "firmware"), "arm-bench"], check=True)

    uc = unicorn.Uc(unicorn.UC_ARCH_ARM, unicorn.UC_MODE_THUMB | unicorn.UC_MODE_MCLASS)
    uc.ctl_set_cpu_model(arm_const.UC_CPU_ARM_CORTEX_M3)
    uc.mem_map(MEM_BASE, MEM_SIZE)
    sym = load(uc, ELF)
    uc.mem_write(RETURN_ADDR, b"\x00\xbf" * 8)   # nops where the runner stops
    count = [0]
    uc.hook_add(unicorn.UC_HOOK_CODE, lambda *_: count.__setitem__(0, count[0] + 1))

    def call(name: str) -> int:
        count[0] = 0
        uc.reg_write(arm_const.UC_ARM_REG_SP, STACK_TOP)
        uc.reg_write(arm_const.UC_ARM_REG_LR, RETURN_ADDR | 1)
        uc.emu_start(sym[name] | 1, RETURN_ADDR)
        return count[0]

    def feed(line: bytes) -> None:
        uc.mem_write(sym["bench_line"], line)
        uc.mem_write(sym["bench_line_len"], struct.pack("<I", len(line)))
        call("bench_feed")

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


def micros(instructions: int) -> float:
    return instructions * CPI / F_CPU * 1e6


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
    print(f"worst tick: {worst} instructions ~ {worst * CPI / F_CPU * 1e6:.0f} us of the {PERIOD_US:.0f} us period "
          f"(time = instructions x {CPI} cycles / 84 MHz; HAL not included)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
