"""Benchmark (not a test): Cortex-M3 instructions of the firmware's control tick, per scenario.

    .venv/bin/python tests/firmware/bench_firmware_tick_m3.py [--profile]     (or: make bench)

--profile adds, for every isr row, where its instructions go: issued instructions per function
of the image (block addresses attributed with arm-none-eabi-nm; inlined code counts where it
was inlined).

Builds the core with the firmware's Cortex-M3 flags (`make -C firmware arm-bench`:
arm-none-eabi-g++ -std=gnu++11 -Os -mcpu=cortex-m3 -mthumb, newlib-nano, soft float) around
firmware/tests/arm_bench_main.cpp and runs it under the Unicorn CPU emulator
(tests/m3_unicorn.py): a "tick" is what the SysTick handler runs, a model of the Due HAL's
reads and writes included. Counts are ISSUED instructions (block hook), deterministic.
Cycles: the flash wait-state model of tests/m3_unicorn.py (stated in the output).

Rows:
  isr: ...   the control interrupt (HAL model + Board::controlTick) in a state, max over a
             window of periods; the last row is the worst over every period measured,
             frames and telemetry included (they run in the loop, not here)
  masked: ... the longest interrupt-masked section (CriticalSection: cpsid i .. msr PRIMASK)
             a command kind took in the loop, issued instructions: how long it can delay the
             control interrupt
  loop: ...  one Board::serviceHost call of the main loop (at most kLinesPerService = 4
             host lines, then due telemetry): the worst call while that frame pattern is handled = the loop
             latency it adds before the next byte is read

Needs arm-none-eabi-g++ (Debian gcc-arm-none-eabi, libnewlib-arm-none-eabi) and the Python
package `unicorn`; says so and exits 2 if either is missing.
"""

from __future__ import annotations

import dataclasses
import pathlib
import subprocess
import sys

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))  # tests/: the shared harness
from m3_unicorn import CPI, F_CPU, M3Runner, cycle_model, cycles, frame, micros, missing_tool  # noqa: E402,F401

REPO = pathlib.Path(__file__).resolve().parents[2]
ELF = REPO / "firmware" / "build" / "arm" / "edarm_bench.elf"
MEM_SIZE = 0x200000
PERIOD_US = 1000.0
HOST_TIMEOUT_TICKS = 1000  # host_timeout_ms at 1 kHz (config/ed7220c.toml)
PARK6 = "move base=7500 shoulder=1000 elbow=1700 wrist_pitch=2250 wrist_roll=3115 gripper=750"
MOVE6 = "move base=9000 shoulder=2000 elbow=2500 wrist_pitch=3000 wrist_roll=4000 gripper=1000"
STEP6 = "step base=7600 shoulder=1100 elbow=1800 wrist_pitch=2350 wrist_roll=3215 gripper=850"
LONG6 = "move base=14000 shoulder=3500 elbow=3200 wrist_pitch=4300 wrist_roll=6000 gripper=1400"


@dataclasses.dataclass(frozen=True)
class Row:
    name: str
    instructions: int
    blocks: int
    # --profile: issued instructions per executed block address of this call
    profile: tuple[tuple[int, int], ...] = dataclasses.field(default=(), compare=False, repr=False)

    @property
    def cycles(self) -> float:
        return cycles(self.instructions, self.blocks)


def build() -> None:
    subprocess.run(
        ["make", "--no-print-directory", "-s", "-C", str(REPO / "firmware"), "arm-bench"],
        check=True,
        stdout=subprocess.DEVNULL,
    )


worst_period = [""]  # measure(): the phase the worst period fell in


def measure(profile: bool = False) -> list[Row]:
    """Every scenario row; builds the image first. `isr:` rows are the control interrupt
    (HAL model + Board::controlTick), `loop:` rows one Board::serviceHost call (the host link
    in the main loop). profile: the isr rows carry their per-block profile."""
    build()
    m3 = M3Runner(ELF, MEM_SIZE)
    if profile:
        m3.start_profile()
    rows: list[Row] = []
    seq = [0]
    isr_seen: list[Row] = []
    phase = ["setup"]  # what the bench is doing: names the worst period (its profile row)

    def period() -> tuple[Row, Row]:
        """One period as on the Due: plant + TX drain, the interrupt, then the link once."""
        m3.call("bench_between")
        m3.take_profile()
        n = m3.call("bench_tick")
        isr = Row(phase[0], n, m3.blocks, tuple(m3.take_profile().items()))
        isr_seen.append(isr)
        n = m3.call("bench_service")
        return isr, Row("", n, m3.blocks)

    def run(n: int) -> None:
        m3.write("bench_run_ticks", n.to_bytes(4, "little"))
        m3.call("bench_run", count=False)

    def worst_isr(name: str, n: int) -> Row:
        phase[0] = name
        w = max((period()[0] for _ in range(n)), key=lambda r: r.instructions)
        rows.append(dataclasses.replace(w, name=f"isr: {name}"))
        return w

    def send(*bodies: str) -> None:
        phase[0] = "after " + " / ".join(b.split()[0] for b in bodies)
        data = b""
        for body in bodies:
            seq[0] += 1
            data += frame(f"{seq[0]} {body}")
        m3.write("bench_line", data)
        m3.write("bench_line_len", len(data).to_bytes(4, "little"))
        m3.call("bench_feed")

    masked: list[Row] = []

    def note_masked(name: str) -> None:
        masked.append(Row(f"masked: {name}", m3.max_masked, 0))
        m3.reset_masked()

    def loop_cost(name: str, *bodies: str, periods: int = 1) -> Row:
        """Worst serviceHost call while the frames are handled (kLinesPerService lines per call),
        and the longest interrupt-masked section they took."""
        m3.reset_masked()
        send(*bodies)
        w = max((period()[1] for _ in range(periods)), key=lambda r: r.instructions)
        row = dataclasses.replace(w, name=f"loop: {name}")
        rows.append(row)
        period()
        note_masked(name)
        return row

    m3.call("bench_setup")
    m3.watch_masking()
    for _ in range(3):
        period()
    send("hello")
    period(), period()
    worst_isr("hold, 6 joints ADRC (not homed)", 20)
    loop_cost("move 6 joints, refused (not homed)", MOVE6)
    m3.call("bench_pd_all")
    worst_isr("hold, 6 joints PD", 20)
    m3.call("bench_adrc_all")
    m3.reset_masked()
    m3.call("bench_home_all")
    note_masked("home 6 joints (accepted)")
    worst_isr("homing, 6 joints seeking", 20)
    m3.call("bench_home_complete", count=False)  # every joint homed and parked
    period(), period()
    worst_isr("hold, 6 joints ADRC (homed)", 20)
    idle = max((period()[1] for _ in range(5)), key=lambda r: r.instructions)
    rows.append(dataclasses.replace(idle, name="loop: nothing to do"))
    loop_cost("hello", "hello")
    loop_cost("status (~360-byte reply)", "status")
    loop_cost("ctl base adrc", "ctl base adrc")
    loop_cost("3 status pipelined (up to 4 lines per call)", "status", "status", "status", periods=2)
    loop_cost("8 hello pipelined (up to 4 lines per call)", *(["hello"] * 8), periods=3)
    loop_cost("move 6 joints, accepted (plans 6 LSPB)", MOVE6)
    worst_isr("moving, 6 joints LSPB", 30)
    send("telem 200")
    period(), period()
    tel = [period() for _ in range(25)]
    rows.append(
        dataclasses.replace(
            max((t[0] for t in tel), key=lambda r: r.instructions), name="isr: moving, telemetry at 200 Hz"
        )
    )
    rows.append(
        dataclasses.replace(
            max((t[1] for t in tel), key=lambda r: r.instructions), name="loop: one 6-joint telemetry line"
        )
    )
    send("telem 200 compact")
    period(), period()
    tel = [period() for _ in range(25)]
    rows.append(
        dataclasses.replace(
            max((t[1] for t in tel), key=lambda r: r.instructions), name="loop: one 6-joint compact telemetry line (T)"
        )
    )
    send("telem 0")
    loop_cost("stop 6 moving joints (plans 6 stops)", "stop")
    run(300)
    send(PARK6)
    run(4000)
    worst_isr("hold after a move (homed)", 10)

    # Accelerating segments within each joint's limits (the board refuses a segment faster than
    # max_speed or whose speed change exceeds max_accel): counts per 20 ms segment grow by
    # `step` up to `cap` (shoulder / elbow: 170-190 counts/s, 2800-3000 counts/s^2).
    def pos(i: int, step: int, cap: int) -> int:
        return sum(min(step * k, cap) for k in range(1, i + 1))

    q = [
        f"q 20 base={7500 + pos(i, 3, 24)} shoulder={1000 + pos(i, 1, 3)} elbow={1700 + pos(i, 1, 3)} "
        f"wrist_pitch={2250 + pos(i, 3, 24)} wrist_roll={3115 + pos(i, 3, 24)} gripper={750 + pos(i, 2, 16)}"
        for i in range(1, 9)
    ]
    loop_cost("step 6 joints (raw, shaped in the tick)", STEP6)
    worst_isr("raw step, 6 joints tracking differentiator", 40)
    run(1500)
    send(PARK6)
    run(3000)
    loop_cost("q 6 joints", q[0])
    loop_cost("4 q pipelined (up to 4 lines per call)", *q[1:5], periods=2)
    worst_isr("streaming, 6 joints queue-driven", 30)
    # The host goes silent during a long move: the watchdog fires in the tick, which asks the
    # loop to plan the six stop profiles (float) at its next pass.
    loop_cost("stop while streaming", "stop")
    run(1000)
    send(LONG6)
    period()
    for _ in range(HOST_TIMEOUT_TICKS - 10):  # silence: no frame, no hostActivity
        for fn in ("bench_between", "bench_tick", "bench_service"):
            m3.call(fn, count=False)
    m3.reset_masked()
    worst_isr("host watchdog fires (the loop plans the 6 stops)", 30)
    note_masked("host watchdog stop (the loop plans the 6 stops)")
    w = max(isr_seen, key=lambda r: r.instructions)
    rows.append(dataclasses.replace(w, name="isr: worst over every period above (frames included)"))
    worst_period[0] = w.name
    rows.extend(masked)
    rows.append(Row("masked: longest over every command kind above", max(r.instructions for r in masked), 0))
    return rows


def table(rows: list[Row]) -> str:
    out = [
        f"{'Cortex-M3 -Os, isr = HAL + controlTick, loop = serviceHost':52s} {'instr':>7s} {'blocks':>6s} "
        f"{'cycles':>7s} {'us@84MHz':>8s} {'% 1kHz':>6s} {'% 10kHz':>7s}"
    ]
    for r in rows:
        if r.name.startswith("masked"):
            continue
        us = r.cycles / F_CPU * 1e6
        out.append(
            f"{r.name:52s} {r.instructions:7d} {r.blocks:6d} {r.cycles:7.0f} {us:8.1f} "
            f"{100 * us / PERIOD_US:5.1f}% {100 * us / (PERIOD_US / 10):6.1f}%"
        )
    isr = max((r for r in rows if r.name.startswith("isr")), key=lambda r: r.instructions)
    loop = max((r for r in rows if r.name.startswith("loop")), key=lambda r: r.instructions)
    out.append(
        f"worst control interrupt: {isr.instructions} instructions, ~{isr.cycles / F_CPU * 1e6:.0f} us; "
        f"worst loop call: {loop.instructions} instructions ({loop.name[6:]}), ~{loop.cycles / F_CPU * 1e6:.0f} us"
    )
    out.append("")
    out.append(f"{'longest interrupt-masked section (PRIMASK set, cpsid..msr)':60s} {'instr':>7s} {'~us@1.5CPI':>10s}")
    for r in rows:
        if r.name.startswith("masked"):
            out.append(f"{r.name[8:]:60s} {r.instructions:7d} {micros(r.instructions):10.1f}")
    out.append(cycle_model())
    return "\n".join(out)


def profile_table(rows: list[Row], elf: pathlib.Path = ELF, top: int = 14) -> str:
    """Per-function split of each isr row (inlined code counts where it was inlined)."""
    m3 = M3Runner(elf, MEM_SIZE)
    out = []
    for r in rows:
        if not r.name.startswith("isr") or not r.profile:
            continue
        out.append(f"\n{r.name}: {r.instructions} instructions")
        funcs = m3.functions(dict(r.profile))
        for name, n in funcs[:top]:
            out.append(f"  {n:6d} {100 * n / r.instructions:5.1f}%  {name[:90]}")
        rest = sum(n for _, n in funcs[top:])
        if rest:
            out.append(f"  {rest:6d} {100 * rest / r.instructions:5.1f}%  ({len(funcs) - top} more functions)")
    return "\n".join(out)


def main(argv: list[str] | None = None) -> int:
    import argparse

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--profile", action="store_true", help="also print each isr row's per-function split")
    args = ap.parse_args(argv)
    missing = missing_tool()
    if missing:
        print(f"needs {missing}", file=sys.stderr)
        return 2
    rows = measure(profile=args.profile)
    print(table(rows))
    print(f"the worst period came {worst_period[0]}")
    if args.profile:
        print(profile_table(rows))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
