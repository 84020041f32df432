"""Benchmark (not a test): Cortex-M3 instructions the protocol spends inside the control tick.

    .venv/bin/python tests/protocol/bench_protocol_m3.py

Builds firmware/core/protocol.cpp with the firmware's Cortex-M3 flags
(arm-none-eabi-g++ -std=gnu++11 -Os -mcpu=cortex-m3 -mthumb) together with a minimal board
(tests/protocol/m3_bench/protocol_m3_bench.cpp), runs the functions under the Unicorn CPU
emulator and counts executed instructions (software float helpers included). The time
column assumes 1.5 cycles per instruction at 84 MHz (SAM3X flash wait states; the real CPI
depends on the flash accelerator and branches): measure on a Due for the real figure.

Needs arm-none-eabi-g++ (Debian gcc-arm-none-eabi, libnewlib-arm-none-eabi) and the Python
package `unicorn` (pip install unicorn); says so and exits 2 if either is missing.
"""

from __future__ import annotations

import zlib
import pathlib
import shutil
import struct
import subprocess
import sys
import tempfile

REPO = pathlib.Path(__file__).resolve().parents[2]
SOURCES = [REPO / "tests" / "protocol" / "m3_bench" / "protocol_m3_bench.cpp", REPO / "firmware" / "core" / "protocol.cpp"]
FLAGS = ["-std=gnu++11", "-Os", "-mcpu=cortex-m3", "-mthumb", "-fno-exceptions", "-fno-rtti",
         "-ffunction-sections", "-fdata-sections", "-Wall", "-Wextra", "-Werror", "-Wdouble-promotion"]
LINK = ["-nostartfiles", "--specs=nano.specs", "--specs=nosys.specs", "-Wl,--gc-sections", "-Wl,-e,bench_entry"]
MEM_BASE, MEM_SIZE = 0x0, 0x100000
STACK_TOP = 0xFF000
RETURN_ADDR = 0xFFF00          # the runner stops when a function returns here
CPI, F_CPU = 1.5, 84e6


def frame(body: str) -> bytes:
    b = body.encode()
    return b + b"*%08X\n" % zlib.crc32(b)


def build(tmp: pathlib.Path) -> pathlib.Path:
    elf = tmp / "protocol_m3_bench.elf"
    cmd = ["arm-none-eabi-g++", *FLAGS, f"-I{REPO / 'firmware' / 'core'}", *LINK, "-o", str(elf), *map(str, SOURCES)]
    subprocess.run(cmd, check=True)
    return elf


def load(uc, elf: pathlib.Path) -> dict:
    data = elf.read_bytes()
    e_phoff, = struct.unpack_from("<I", data, 28)
    e_phentsize, e_phnum = struct.unpack_from("<HH", data, 42)
    for i in range(e_phnum):
        p_type, p_offset, p_vaddr, _, p_filesz, _, _, _ = struct.unpack_from("<8I", data, e_phoff + i * e_phentsize)
        if p_type == 1 and p_filesz:   # PT_LOAD; .bss stays zero (fresh mapping)
            uc.mem_write(p_vaddr, data[p_offset:p_offset + p_filesz])
    nm = subprocess.run(["arm-none-eabi-nm", str(elf)], capture_output=True, text=True, check=True).stdout
    return {parts[2]: int(parts[0], 16) for parts in (l.split() for l in nm.splitlines()) if len(parts) == 3}


def measure() -> list[tuple[str, int]]:
    """(what, instructions) rows; raises RuntimeError naming what is missing."""
    if not shutil.which("arm-none-eabi-g++"):
        raise RuntimeError("needs arm-none-eabi-g++: apt-get install gcc-arm-none-eabi libnewlib-arm-none-eabi")
    try:
        import unicorn
        from unicorn import arm_const
    except ImportError:
        raise RuntimeError("needs the Python package unicorn: .venv/bin/pip install unicorn") from None
    return _measure(unicorn, arm_const)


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


def _measure(unicorn, arm_const) -> list[tuple[str, int]]:
    with tempfile.TemporaryDirectory() as tmp:
        elf = build(pathlib.Path(tmp))
        uc = unicorn.Uc(unicorn.UC_ARCH_ARM, unicorn.UC_MODE_THUMB | unicorn.UC_MODE_MCLASS)
        uc.ctl_set_cpu_model(arm_const.UC_CPU_ARM_CORTEX_M3)
        uc.mem_map(MEM_BASE, MEM_SIZE)
        sym = load(uc, elf)
        uc.mem_write(RETURN_ADDR, b"\x00\xbf" * 8)   # nops where the runner stops
        count = [0]
        uc.hook_add(unicorn.UC_HOOK_CODE, lambda *_: count.__setitem__(0, count[0] + 1))

        def call(name: str) -> int:
            count[0] = 0
            uc.reg_write(arm_const.UC_ARM_REG_SP, STACK_TOP)
            uc.reg_write(arm_const.UC_ARM_REG_LR, RETURN_ADDR | 1)
            uc.emu_start(sym[name] | 1, RETURN_ADDR)
            return count[0]

        def feed(line: bytes) -> int:
            uc.mem_write(sym["bench_line"], line)
            uc.mem_write(sym["bench_line_len"], struct.pack("<I", len(line)))
            return call("bench_feed")

        call("bench_setup")
        feed(frame("1 hello"))
        rows = []
        rows.append(("tick, telemetry off", call("bench_tick")))
        rows.append(("frame: 2 q 20 base=7510 shoulder=1205", feed(frame("2 q 20 base=7510 shoulder=1205"))))
        rows.append(("frame: 3 move (6 joints)", feed(frame("3 move base=7500 shoulder=1200 elbow=1700 "
                                                               "wrist_pitch=2250 wrist_roll=3115 gripper=750"))))
        rows.append(("frame: 4 status (reply ~360 bytes)", feed(frame("4 status"))))
        rows.append(("retransmission of 3 (history reply)", feed(frame("3 move base=7500 shoulder=1200 elbow=1700 "
                                                                           "wrist_pitch=2250 wrist_roll=3115 gripper=750"))))
        bad_crc = b"5 move base=" + b"0" * 137 + b"1*00000000"   # longest line the board reads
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
