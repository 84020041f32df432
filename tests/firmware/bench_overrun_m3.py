"""Benchmark (not a test): can a frame pattern a host sends make the control tick overrun?

    .venv/bin/python tests/firmware/bench_overrun_m3.py      (or: make bench)

The same Cortex-M3 image and Unicorn model as bench_firmware_tick_m3.py (HAL model +
Board::controlTick in the SysTick handler, Board::serviceHost in the main loop). Here every
period is counted, the control interrupt and the main loop's link both, while the host sends
each command kind and the pipelined patterns: a whole 6-joint homing run (seek, backoff,
approach, re-zero, park), ctl / pd / relay / estop / clear / home, move, stop, step, 8
pipelined status frames, retransmissions, telemetry (text and compact) while moving,
streamed q segments (4 and 8 pipelined), qclear, and the host watchdog's stop.

The control interrupt starts late by at most the longest interrupt-masked section
(CriticalSection, PRIMASK set: the loop's commands), then pays the exception entry and exit.
Worst-case latency model, cycles at 84 MHz (the flash wait-state model of tests/m3_unicorn.py):

    longest masked section + entry + worst control interrupt + exit  <  period

with entry = 12 cycles (stacking, vector fetch) + 2 prefetch refills (the vector read and the
handler's first fetch from flash, FLASH_WAIT_STATES + 1 each), exit = 12 + 1 refill. Not in
the model: the quadrature edge interrupts, which run above the control tick
(edarm_pins.h kPriorityEncoders) and add their own few instructions per encoder edge.

Rows: per pattern, the longest masked section and the worst control interrupt seen while it
was handled; then the worst of each over every pattern and the sum against 1 kHz and 10 kHz.
"""

from __future__ import annotations

import dataclasses
import pathlib
import sys

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))
import bench_firmware_tick_m3 as tick_bench  # noqa: E402
from m3_unicorn import F_CPU, FLASH_WAIT_STATES, M3Runner, cycle_model, cycles, frame, missing_tool  # noqa: E402,F401

ENTRY_CYCLES = 12 + 2 * (FLASH_WAIT_STATES + 1)
EXIT_CYCLES = 12 + (FLASH_WAIT_STATES + 1)
WHOLE_MAX_PERIODS = 20000  # the bench plant homes all six joints in ~12,900 ticks
HOMING = "home 6 joints, the whole homing run (seek, backoff, approach, re-zero, park)"
WHOLE_MOVE = "a whole 6-joint move, every period (accelerate, cruise, brake)"
DEBUG = bool(__import__("os").environ.get("R15H_DEBUG"))
HOST_KEEPALIVE = 200
RX_BATCH = 480  # bytes fed at once: fit the board's 512-byte RX ring ...
RX_BYTES_PER_TICK = 192  # ... which the link reads at up to 192 bytes per period (board.h)  # a status frame every 200 periods while homing: the host watchdog stays quiet


@dataclasses.dataclass(frozen=True)
class Pattern:
    name: str
    masked_instructions: int
    masked_cycles: float
    isr_instructions: int
    isr_cycles: float
    periods: int
    replies: bytes = dataclasses.field(repr=False, default=b"")  # what the board sent meanwhile


@dataclasses.dataclass(frozen=True)
class Evidence:
    patterns: list[Pattern]
    worst_isr: Pattern  # the pattern with the costliest control interrupt (cycles)
    worst_masked: Pattern  # the pattern with the longest masked section (cycles)

    def latency_cycles(self) -> float:
        return self.worst_masked.masked_cycles + ENTRY_CYCLES + self.worst_isr.isr_cycles + EXIT_CYCLES

    def pattern(self, name: str) -> Pattern:
        return next(p for p in self.patterns if p.name == name)


def _q_frames(n: int, first: int = 1) -> list[str]:
    """Streamed 20 ms segments within every joint's speed and acceleration limits (the board
    refuses others): counts per segment grow by `step` up to `cap`, from the park pose."""

    def pos(i: int, step: int, cap: int) -> int:
        return sum(min(step * k, cap) for k in range(1, i + 1))

    return [
        f"q 20 base={7500 + pos(i, 3, 24)} shoulder={1000 + pos(i, 1, 3)} elbow={1700 + pos(i, 1, 3)} "
        f"wrist_pitch={2250 + pos(i, 3, 24)} wrist_roll={3115 + pos(i, 3, 24)} gripper={750 + pos(i, 2, 16)}"
        for i in range(first, first + n)
    ]


def measure() -> Evidence:
    tick_bench.build()
    m3 = M3Runner(tick_bench.ELF, tick_bench.MEM_SIZE)
    m3.call("bench_setup")
    m3.watch_masking()
    seq = [0]
    patterns: list[Pattern] = []
    state = {"isr": 0, "isr_cycles": 0.0, "periods": 0}

    replies: list[bytes] = []

    def period() -> None:
        m3.call("bench_between")
        replies.append(m3.read("bench_tx", min(m3.u32("bench_tx_bytes"), 2048)))
        n = m3.call("bench_tick")
        c = m3.cycles()
        if c > state["isr_cycles"]:
            state["isr"], state["isr_cycles"] = n, c
        state["periods"] += 1
        m3.call("bench_service")

    def encode(*bodies: str) -> bytes:
        data = b""
        for body in bodies:
            seq[0] += 1
            data += frame(f"{seq[0]} {body}")
        return data

    def feed(data: bytes) -> None:
        m3.write("bench_line", data)
        m3.write("bench_line_len", len(data).to_bytes(4, "little"))
        m3.call("bench_feed")

    def begin() -> None:
        m3.reset_masked()
        replies.clear()
        state.update(isr=0, isr_cycles=0.0, periods=0)

    def end(name: str) -> None:
        sent = b"".join(replies)
        if DEBUG:
            print(name, sent[-300:])
        replies.clear()
        patterns.append(
            Pattern(
                name, m3.max_masked, m3.max_masked_cycles, state["isr"], state["isr_cycles"], state["periods"], sent
            )
        )

    def pattern(name: str, *bodies: str, periods: int = 30, data: bytes | None = None) -> bytes:
        """Send the frames (or raw bytes) and count at least `periods` periods. Frames go in
        batches of at most RX_BATCH bytes, the next once the link has read the last, as a USB
        host's writes wait for room in the board's receive ring."""
        begin()
        sent = encode(*bodies) if data is None else data
        lines = sent.splitlines(keepends=True)
        while lines:
            batch = b""
            while lines and len(batch) + len(lines[0]) <= RX_BATCH:
                batch += lines.pop(0)
            feed(batch)
            for _ in range(-(-len(batch) // RX_BYTES_PER_TICK)):  # until the ring is read
                period()
                periods -= 1
        for _ in range(periods):
            period()
        end(name)
        return sent

    def settle(n: int) -> None:  # uncounted: the host keeps talking, the plant follows
        m3.write("bench_run_ticks", n.to_bytes(4, "little"))
        m3.call("bench_run", count=False)

    for _ in range(3):
        period()
    pattern("hello", "hello", periods=3)
    pattern("move 6 joints, refused (not homed)", tick_bench.MOVE6, periods=3)

    def whole(name: str, body: str, marker: bytes) -> None:
        """A whole motion, every period counted, until six joints reported `marker`; the
        host polls status now and then (the host watchdog stays quiet)."""
        begin()
        feed(encode(body))
        done = 0
        for k in range(WHOLE_MAX_PERIODS):
            period()
            done += replies[-1].count(marker)
            if done >= 6:
                break
            if k % HOST_KEEPALIVE == HOST_KEEPALIVE - 1:
                feed(encode("status"))
        if done < 6:
            raise RuntimeError(f"{name}: not over in {WHOLE_MAX_PERIODS} periods ({done} joints)")
        end(name)

    whole(HOMING, "home", b" done")
    settle(200)

    pattern("ctl base pd", "ctl base pd", periods=5)
    pattern("pd base 0.008 0.015", "pd base 0.008 0.015", periods=5)
    pattern("ctl base adrc", "ctl base adrc", periods=5)
    pattern("relay base 0.3 4", "relay base 0.3 4", periods=5)
    pattern("ctl base adrc (leaves the relay)", "ctl base adrc", periods=5)
    pattern("8 status pipelined (up to 4 lines per call)", *(["status"] * 8), periods=4)
    pattern("move 6 joints, accepted (plans 6 LSPB)", tick_bench.MOVE6, periods=5)
    pattern("telem 200 while moving (text lines)", "telem 200", periods=30)
    pattern("telem 200 compact while moving", "telem 200 compact", periods=30)
    sent = pattern("move 6 joints again, telemetry on", tick_bench.PARK6, periods=5)
    pattern("the same move retransmitted twice (answered from the history)", periods=5, data=sent + sent)
    pattern("8 status pipelined while moving, telemetry on", *(["status"] * 8), periods=5)
    pattern("stop 6 moving joints (plans 6 stops)", "stop", periods=5)
    pattern("telem 0", "telem 0", periods=2)
    settle(300)
    pattern("estop", "estop", periods=5)
    pattern("clear (after the e-stop)", "clear", periods=5)
    pattern("move to the park pose", tick_bench.PARK6, periods=5)
    settle(3000)
    pattern("step 6 joints (raw, shaped in the tick)", tick_bench.STEP6, periods=40)
    settle(1500)
    pattern("move to the park pose again", tick_bench.PARK6, periods=5)
    settle(3000)
    q = _q_frames(14)
    pattern("q 6 joints", q[0], periods=2)
    pattern("4 q pipelined (up to 4 lines per call)", *q[1:5], periods=3)
    pattern("8 q pipelined, streaming, telemetry on", "telem 200 compact", *q[5:13], periods=30)
    pattern("qclear while streaming (plans the stops)", "qclear", periods=5)
    pattern("telem 0 again", "telem 0", periods=2)
    settle(1000)
    # The host goes silent during a long move: the tick's watchdog asks the loop to plan the stops.
    pattern("a long move", tick_bench.LONG6, periods=2)
    for _ in range(tick_bench.HOST_TIMEOUT_TICKS - 10):
        for fn in ("bench_between", "bench_tick", "bench_service"):
            m3.call(fn, count=False)
    pattern("host watchdog stop (the loop plans the 6 stops)", periods=30, data=b"")
    settle(1000)
    pattern("move to the park pose, last", tick_bench.PARK6, periods=5)
    settle(4000)
    whole(WHOLE_MOVE, tick_bench.MOVE6, b"event idle")
    pattern("home base (accepted)", "home base", periods=5)

    worst_isr = max(patterns, key=lambda p: p.isr_cycles)
    worst_masked = max(patterns, key=lambda p: p.masked_cycles)
    return Evidence(patterns, worst_isr, worst_masked)


def table(ev: Evidence) -> str:
    us = 1e6 / F_CPU
    out = [
        f"{'frame pattern (every period counted)':66s} {'masked':>7s} {'cycles':>7s} {'isr':>6s} {'cycles':>7s} "
        f"{'periods':>7s}"
    ]
    for p in ev.patterns:
        out.append(
            f"{p.name[:66]:66s} {p.masked_instructions:7d} {p.masked_cycles:7.0f} {p.isr_instructions:6d} "
            f"{p.isr_cycles:7.0f} {p.periods:7d}"
        )
    total = ev.latency_cycles()
    out += [
        "",
        f"longest masked section: {ev.worst_masked.masked_cycles:.0f} cycles ({ev.worst_masked.masked_instructions} "
        f"instructions, {ev.worst_masked.masked_cycles * us:.1f} us): {ev.worst_masked.name}",
        f"worst control interrupt: {ev.worst_isr.isr_cycles:.0f} cycles ({ev.worst_isr.isr_instructions} "
        f"instructions, {ev.worst_isr.isr_cycles * us:.1f} us): {ev.worst_isr.name}",
        f"exception entry + exit: {ENTRY_CYCLES} + {EXIT_CYCLES} cycles",
        f"worst tick latency + work: {total:.0f} cycles = {total * us:.1f} us; "
        f"1 kHz period {F_CPU / 1000:.0f} cycles: {'fits' if total < F_CPU / 1000 else 'OVERRUNS'}; "
        f"10 kHz period {F_CPU / 10000:.0f} cycles: {'fits' if total < F_CPU / 10000 else 'OVERRUNS'}",
        cycle_model(),
    ]
    return "\n".join(out)


def main() -> int:
    missing = missing_tool()
    if missing:
        print(f"needs {missing}", file=sys.stderr)
        return 2
    print(table(measure()))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
