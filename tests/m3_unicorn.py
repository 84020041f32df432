"""Shared harness of the Cortex-M3 cost benchmarks (tests/firmware/bench_firmware_tick_m3.py,
tests/protocol/bench_protocol_m3.py): load a bare-metal ELF into the Unicorn CPU emulator and
count the instructions each exported function executes, soft-float helpers included.

Time = instructions x CPI / 84 MHz: an assumption (flash wait states, branches), not a
measurement; measure on a Due (DWT cycle counter) for the real figure."""

from __future__ import annotations

import pathlib
import shutil
import struct
import subprocess
import zlib

CPI, F_CPU = 1.5, 84e6
RETURN_OFFSET = 0x100          # below the top of memory: the runner stops when a call returns here
STACK_OFFSET = 0x1000          # stack top, below the return pad


def frame(body: str) -> bytes:
    """A host frame with its CRC-32 suffix (docs/protocol.md)."""
    b = body.encode()
    return b + b"*%08X\n" % zlib.crc32(b)


def micros(instructions: int) -> float:
    return instructions * CPI / F_CPU * 1e6


def missing_tool() -> str | None:
    """What to install for these benchmarks, or None when everything is there."""
    if not shutil.which("arm-none-eabi-g++"):
        return "arm-none-eabi-g++: apt-get install gcc-arm-none-eabi libnewlib-arm-none-eabi"
    try:
        import unicorn  # noqa: F401
    except ImportError:
        return "the Python package unicorn: .venv/bin/pip install unicorn"
    return None


def _load(uc, elf: pathlib.Path) -> dict:
    data = elf.read_bytes()
    e_phoff, = struct.unpack_from("<I", data, 28)
    e_phentsize, e_phnum = struct.unpack_from("<HH", data, 42)
    for i in range(e_phnum):
        p_type, p_offset, p_vaddr, _, p_filesz, _, _, _ = struct.unpack_from("<8I", data, e_phoff + i * e_phentsize)
        if p_type == 1 and p_filesz:   # PT_LOAD; .bss stays zero (fresh mapping)
            uc.mem_write(p_vaddr, data[p_offset:p_offset + p_filesz])
    nm = subprocess.run(["arm-none-eabi-nm", str(elf)], capture_output=True, text=True, check=True).stdout
    return {parts[2]: int(parts[0], 16) for parts in (line.split() for line in nm.splitlines()) if len(parts) == 3}


class M3Runner:
    """One emulated Cortex-M3 with `elf` loaded at 0 in `mem_size` bytes of flat memory."""

    def __init__(self, elf: pathlib.Path, mem_size: int):
        import unicorn
        from unicorn import arm_const

        self._arm = arm_const
        self.uc = unicorn.Uc(unicorn.UC_ARCH_ARM, unicorn.UC_MODE_THUMB | unicorn.UC_MODE_MCLASS)
        self.uc.ctl_set_cpu_model(arm_const.UC_CPU_ARM_CORTEX_M3)
        self.uc.mem_map(0, mem_size)
        self.sym = _load(self.uc, pathlib.Path(elf))
        self.return_addr = mem_size - RETURN_OFFSET
        self.stack_top = mem_size - STACK_OFFSET
        self.uc.mem_write(self.return_addr, b"\x00\xbf" * 8)   # nops where the runner stops
        self._count = 0

        def hook(*_):
            self._count += 1

        self.uc.hook_add(unicorn.UC_HOOK_CODE, hook)

    def call(self, name: str) -> int:
        """Run the exported function `name` (no arguments) to its return; its instruction count."""
        self._count = 0
        self.uc.reg_write(self._arm.UC_ARM_REG_SP, self.stack_top)
        self.uc.reg_write(self._arm.UC_ARM_REG_LR, self.return_addr | 1)
        self.uc.emu_start(self.sym[name] | 1, self.return_addr)
        return self._count

    def feed(self, line: bytes) -> int:
        """Copy `line` into the bench's bench_line / bench_line_len and call bench_feed."""
        self.uc.mem_write(self.sym["bench_line"], line)
        self.uc.mem_write(self.sym["bench_line_len"], struct.pack("<I", len(line)))
        return self.call("bench_feed")
