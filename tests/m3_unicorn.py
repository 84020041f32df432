"""Shared harness of the Cortex-M3 cost benchmarks (benchmarks/bench_m3.py,
tests/firmware/bench_firmware_tick_m3.py, tests/protocol/bench_protocol_m3.py): load a
bare-metal ELF into the Unicorn CPU emulator and count the instructions each exported function
ISSUES, soft-float helpers included.

Counting: a block hook adds the number of Thumb instructions of every translated block that
runs. A code hook would undercount: QEMU does not call it for instructions of an IT block whose
condition fails, yet the core still issues them (they take a cycle each). Blocks end at every
branch, so every instruction of an executed block is issued.

Cycles are a MODEL, not a measurement (`cycles()`): SAM3X8E at 84 MHz runs its flash with
4 wait states (5 clocks per 128-bit fetch of up to 8 Thumb instructions, EEFC_FMR.FWS = 4);
sequential code is mostly hidden by the 128-bit prefetch buffer, a taken branch refills it.
The model charges 1 cycle per instruction, +1 per instruction for loads/stores/multiplies
(CPI_EXTRA), and FLASH_WAIT_STATES + 1 pipeline cycles per executed block (one fetch
redirect each). The older flat figure (1.5 cycles per instruction, `micros`) is kept for the
benchmarks that quote it. Measure on a Due (DWT cycle counter) for the real figure."""

from __future__ import annotations

import bisect
import functools
import pathlib
import shutil
import struct
import subprocess
import zlib

FIRMWARE_DIR = pathlib.Path(__file__).resolve().parents[1] / "firmware"
CPI, F_CPU = 1.5, 84e6
FLASH_WAIT_STATES = 4  # SAM3X8E datasheet: FWS = 4 for 84 MHz at 3.3 V
CPI_BASE, CPI_EXTRA = 1.0, 0.3  # model: 1 cycle each, +30 % for loads/stores/multiplies
RETURN_OFFSET = 0x100  # below the top of memory: the runner stops when a call returns here
STACK_OFFSET = 0x1000  # stack top, below the return pad


def frame(body: str) -> bytes:
    """A host frame with its CRC-32 suffix (docs/protocol.md)."""
    b = body.encode()
    return b + b"*%08X\n" % zlib.crc32(b)


def micros(instructions: int) -> float:
    """The flat estimate: instructions x 1.5 cycles / 84 MHz."""
    return instructions * CPI / F_CPU * 1e6


def cycles(instructions: int, blocks: int) -> float:
    """The wait-state model above: cycles of `instructions` issued in `blocks` blocks."""
    return instructions * (CPI_BASE + CPI_EXTRA) + blocks * (FLASH_WAIT_STATES + 1)


def cycle_model() -> str:
    return (
        f"cycles = {CPI_BASE + CPI_EXTRA:g} x instructions + {FLASH_WAIT_STATES + 1} x blocks "
        f"(SAM3X flash {FLASH_WAIT_STATES} wait states at 84 MHz, one prefetch refill per branch target; "
        f"a model, not a measurement)"
    )


@functools.cache
def firmware_arm_cflags() -> tuple[str, ...]:
    """The firmware's Cortex-M3 compile flags, as firmware/Makefile states them (ARM_CFLAGS)."""
    proc = subprocess.run(
        ["make", "-s", "--no-print-directory", "-C", str(FIRMWARE_DIR), "print-arm-cflags"],
        capture_output=True,
        text=True,
        check=True,
    )
    return tuple(proc.stdout.split())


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
    (e_phoff,) = struct.unpack_from("<I", data, 28)
    e_phentsize, e_phnum = struct.unpack_from("<HH", data, 42)
    for i in range(e_phnum):
        p_type, p_offset, p_vaddr, _, p_filesz, _, _, _ = struct.unpack_from("<8I", data, e_phoff + i * e_phentsize)
        if p_type == 1 and p_filesz:  # PT_LOAD; .bss stays zero (fresh mapping)
            uc.mem_write(p_vaddr, data[p_offset : p_offset + p_filesz])
    nm = subprocess.run(["arm-none-eabi-nm", str(elf)], capture_output=True, text=True, check=True).stdout
    return {parts[2]: int(parts[0], 16) for parts in (line.split() for line in nm.splitlines()) if len(parts) == 3}


@functools.cache
def _functions(elf: pathlib.Path) -> list[tuple[int, int, str]]:
    """(start, size, demangled name) of every function symbol in `elf`, by address."""
    nm = subprocess.run(
        ["arm-none-eabi-nm", "-C", "-S", "--defined-only", str(elf)], capture_output=True, text=True, check=True
    ).stdout
    out = []
    for line in nm.splitlines():
        parts = line.split(maxsplit=3)
        if len(parts) == 4 and parts[2] in "tTwW":
            out.append((int(parts[0], 16) & ~1, int(parts[1], 16), parts[3]))
    return sorted(out)


def thumb_instruction_count(code: bytes) -> int:
    """Instructions in a run of Thumb-2 code: a halfword whose top five bits are 0b11101,
    0b11110 or 0b11111 starts a 32-bit instruction, anything else is a 16-bit one."""
    n = i = 0
    while i + 1 < len(code):
        hw = code[i] | code[i + 1] << 8
        i += 4 if (hw >> 11) in (0b11101, 0b11110, 0b11111) else 2
        n += 1
    return n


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
        self.uc.mem_write(self.return_addr, b"\x00\xbf" * 8)  # nops where the runner stops
        self._count = 0
        self.blocks = 0  # blocks of the last call (for cycles())
        self._sizes: dict[tuple[int, int], int] = {}
        self._block_start, self._block_n = 0, 0
        # Profiling (start_profile): issued instructions per block start address of the calls
        # since, for `functions()` to attribute to the image's symbols.
        self.profile: dict[int, int] | None = None

        def block_hook(uc, address, size, _user):
            key = (address, size)
            n = self._sizes.get(key)
            if n is None:
                n = self._sizes[key] = thumb_instruction_count(bytes(uc.mem_read(address, size)))
            self._count += n
            self.blocks += 1
            self._block_start, self._block_n = address, n
            if self.profile is not None:
                self.profile[address] = self.profile.get(address, 0) + n

        self._hook_kind, self._hook_fn = unicorn.UC_HOOK_BLOCK, block_hook
        self._hook = self.uc.hook_add(self._hook_kind, block_hook)
        self._elf = pathlib.Path(elf)
        self._masking = False
        self._counting = True
        self.max_masked = 0  # longest interrupt-masked section of the calls since reset_masked()
        self.max_masked_cycles = 0.0  # the longest one in model cycles (cycles())
        self._masked_blocks_from = 0

    def watch_masking(self) -> None:
        """Also measure interrupt-masked sections: a code hook on every `cpsid i` (PRIMASK set,
        a CriticalSection begins) and every `msr PRIMASK` (it restores the saved value; sections
        nest, so the outermost restore ends the section). The section's length is the issued
        instructions from the cpsid to the msr, both included, exact to the instruction: each
        hook works out its instruction's place inside the block the block hook just counted."""
        import unicorn

        dis = subprocess.run(
            ["arm-none-eabi-objdump", "-d", "--no-show-raw-insn", str(self._elf)],
            capture_output=True,
            text=True,
            check=True,
        ).stdout
        begins, ends = [], []
        for line in dis.splitlines():
            parts = line.split("\t")
            if len(parts) < 3 or not parts[0].strip().endswith(":"):
                continue
            op, args = parts[1].strip(), parts[2].strip().lower()
            addr = int(parts[0].strip()[:-1], 16)
            if op == "cpsid" and args.startswith("i"):
                begins.append(addr)
            elif op == "msr" and args.startswith("primask"):
                ends.append(addr)
        if not begins or not ends:
            raise RuntimeError(f"no cpsid i / msr PRIMASK in {self._elf}: nothing masks interrupts")
        self._depth = 0
        self._masked_from = 0

        def place(uc, address) -> int:
            start = self._block_start
            return self._count - self._block_n + thumb_instruction_count(bytes(uc.mem_read(start, address - start)))

        def begin(uc, address, size, _user):
            if self._depth == 0 and self._counting:
                self._masked_from = place(uc, address)
                self._masked_blocks_from = self.blocks  # the cpsid's block is counted already
            self._depth += 1

        def end(uc, address, size, _user):
            self._depth -= 1
            if self._depth == 0 and self._counting:
                n = place(uc, address) + 1 - self._masked_from
                self.max_masked = max(self.max_masked, n)
                # The wait-state model over the section's blocks (the first one counted whole).
                c = cycles(n, self.blocks - self._masked_blocks_from + 1)
                self.max_masked_cycles = max(self.max_masked_cycles, c)

        for a in begins:
            self.uc.hook_add(unicorn.UC_HOOK_CODE, begin, begin=a, end=a)
        for a in ends:
            self.uc.hook_add(unicorn.UC_HOOK_CODE, end, begin=a, end=a)
        self._masking = True
        self.uc.ctl_flush_tb()

    def reset_masked(self) -> None:
        self.max_masked = 0
        self.max_masked_cycles = 0.0

    def call(self, name: str, count: bool = True) -> int:
        """Run the exported function `name` (no arguments) to its return; the instructions it
        issued (the return pad's block is not counted). count=False runs it at full emulator
        speed, uncounted (setup work such as homing), and returns 0."""
        self._count = 0
        self.blocks = 0
        self._counting = count  # uncounted calls do not measure masked sections either
        self.uc.reg_write(self._arm.UC_ARM_REG_SP, self.stack_top)
        self.uc.reg_write(self._arm.UC_ARM_REG_LR, self.return_addr | 1)
        # Translated blocks carry the hooks they were translated with: flush on every change.
        if not count:
            self.uc.hook_del(self._hook)
            self.uc.ctl_flush_tb()
        try:
            self.uc.emu_start(self.sym[name] | 1, self.return_addr)
        finally:
            if not count:
                self._hook = self.uc.hook_add(self._hook_kind, self._hook_fn)
                self.uc.ctl_flush_tb()
        return self._count

    def start_profile(self) -> None:
        """Count issued instructions per executed block from now on (take_profile reads them)."""
        self.profile = {}

    def take_profile(self) -> dict[int, int]:
        """The per-block counts since start_profile (or the last take_profile), and restart."""
        prof, self.profile = self.profile or {}, {} if self.profile is not None else None
        return prof

    def functions(self, profile: dict[int, int]) -> list[tuple[str, int]]:
        """A block profile attributed to the image's functions (demangled names, from
        arm-none-eabi-nm): [(function, issued instructions)], most expensive first. Inlined code
        counts in the function it was inlined into."""
        syms = _functions(self._elf)
        starts = [a for a, _, _ in syms]
        out: dict[str, int] = {}
        for addr, n in profile.items():
            i = bisect.bisect_right(starts, addr) - 1
            name = f"?{addr:#x}"
            if i >= 0 and addr < syms[i][0] + max(syms[i][1], 2):
                name = syms[i][2]
            out[name] = out.get(name, 0) + n
        return sorted(out.items(), key=lambda kv: -kv[1])

    def u32(self, symbol: str) -> int:
        return struct.unpack("<I", self.read(symbol, 4))[0]

    def cycles(self) -> float:
        """Model cycles of the last call."""
        return cycles(self._count, self.blocks)

    def write(self, symbol: str, data: bytes) -> None:
        self.uc.mem_write(self.sym[symbol], data)

    def read(self, symbol: str, size: int) -> bytes:
        return bytes(self.uc.mem_read(self.sym[symbol], size))

    def feed(self, line: bytes) -> int:
        """Copy `line` into the bench's bench_line / bench_line_len and call bench_feed."""
        self.uc.mem_write(self.sym["bench_line"], line)
        self.uc.mem_write(self.sym["bench_line_len"], struct.pack("<I", len(line)))
        return self.call("bench_feed")
