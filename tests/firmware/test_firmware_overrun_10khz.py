"""No frame pattern a host can send may make the control tick overrun (bench_overrun_m3.py:
every period counted on the Cortex-M3 model while each command kind and the pipelined
patterns are handled). Deterministic: issued instructions and the flash wait-state model's
cycles, no wall clock. Figures: `make bench`."""

from __future__ import annotations


import pytest

BENCH = "bench_overrun_m3.py"
PERIOD_10KHZ_CYCLES = 84e6 / 10000
PERIOD_1KHZ_CYCLES = 84e6 / 1000
CONTROL_TICK_BUDGET = 2000  # issued instructions (test_firmware_tick_budget.py)
# Longest interrupt-masked section of any command (issued instructions): the control interrupt
# waits at most this long. Measured: 575 (`q`; the longest in cycles, `step`: 1,300, 15.5 us).
MASKED_SECTION_BOUND = 600
HOMING = "home 6 joints, the whole homing run (seek, backoff, approach, re-zero, park)"
WHOLE_MOVE = "a whole 6-joint move, every period (accelerate, cruise, brake)"
# The worst homing tick may exceed the worst moving tick by this share. Measured: 4,038 against
# 3,972 instructions (+1.7 %); the difference is the control law's tracking-differentiator
# path on the one tick a homing phase ends at rest. The float homing machine cost 2.1x a
# moving tick.
HOMING_OVER_MOVING = 1.03
# Every command kind the board takes from the link, and the pipelined patterns.
ACCEPTED = {
    "ctl base pd": b"ok ",
    "pd base 0.008 0.015": b"ok ",
    "ctl base adrc": b"ok ",
    "relay base 0.3 4": b"ok ",
    "ctl base adrc (leaves the relay)": b"ok ",
    "8 status pipelined (up to 4 lines per call)": b" tick=",
    "move 6 joints, accepted (plans 6 LSPB)": b"ok ",
    "telem 200 while moving (text lines)": b"\nt ",
    "telem 200 compact while moving": b"\nT ",
    "the same move retransmitted twice (answered from the history)": b"ok ",
    "8 status pipelined while moving, telemetry on": b" tick=",
    "stop 6 moving joints (plans 6 stops)": b"ok ",
    "estop": b"fault board ESTOP",
    "clear (after the e-stop)": b"ok ",
    "step 6 joints (raw, shaped in the tick)": b"ok ",
    "q 6 joints": b"ok ",
    "4 q pipelined (up to 4 lines per call)": b"ok ",
    "8 q pipelined, streaming, telemetry on": b"ok ",
    "qclear while streaming (plans the stops)": b"ok ",
    "host watchdog stop (the loop plans the 6 stops)": b"event watchdog",
    "home base (accepted)": b"ok ",
    HOMING: b"event home",
    WHOLE_MOVE: b"event idle",
}


@pytest.fixture(scope="module")
def evidence(fw):
    bench = fw.load_m3_bench(BENCH, "edarm_bench_overrun_m3")
    with fw.build_lock():
        return bench, bench.measure()


pytestmark = pytest.mark.slow  # ~13,000 counted periods (a whole homing run) on the emulated M3


def test_every_command_kind_and_pattern_ran_and_was_answered(evidence):
    _, ev = evidence
    for name, reply in ACCEPTED.items():
        p = ev.pattern(name)
        assert reply in p.replies, (name, p.replies[-200:])
        assert b" E_" not in p.replies, (name, p.replies[-200:])
        assert p.masked_instructions > 20, name  # the hooks saw its cpsid .. msr
        assert p.isr_instructions > 1000, name  # and the control interrupt ran meanwhile
    assert ev.pattern(HOMING).replies.count(b" done") == 6
    for name in ("8 status pipelined (up to 4 lines per call)", "8 status pipelined while moving, telemetry on"):
        assert ev.pattern(name).replies.count(b" tick=") == 8, name
    retransmit = ev.pattern("the same move retransmitted twice (answered from the history)").replies
    assert retransmit.count(b"ok ") >= 2  # both answered with the stored reply, nothing re-applied


def test_homing_costs_about_what_moving_costs(evidence):
    """The integer homing machine (ramps and replayed LSPB moves): the worst tick of a whole
    six-joint homing run, every state and transition, against the worst tick of a whole
    six-joint move."""
    _, ev = evidence
    homing, moving = ev.pattern(HOMING), ev.pattern(WHOLE_MOVE)
    assert homing.periods > 5000 and moving.periods > 1000  # whole runs were counted, not windows
    assert homing.isr_instructions <= HOMING_OVER_MOVING * moving.isr_instructions, (
        homing.isr_instructions,
        moving.isr_instructions,
    )


def test_no_command_masks_the_control_interrupt_longer_than_its_bound(evidence):
    _, ev = evidence
    worst = ev.worst_masked
    assert max(p.masked_instructions for p in ev.patterns) <= MASKED_SECTION_BOUND, worst


def test_masking_leaves_room_for_a_budget_tick_at_10khz(evidence):
    """Once the control interrupt meets its 2,000-instruction budget (at the worst tick's own
    cycles per instruction), the longest masked section plus exception entry and exit still
    leave it inside the 100 us period."""
    bench, ev = evidence
    per_instruction = ev.worst_isr.isr_cycles / ev.worst_isr.isr_instructions
    budget_tick = CONTROL_TICK_BUDGET * per_instruction
    latency = ev.worst_masked.masked_cycles + bench.ENTRY_CYCLES + bench.EXIT_CYCLES
    assert latency + budget_tick < PERIOD_10KHZ_CYCLES, (latency, budget_tick)


def test_no_frame_pattern_overruns_a_1khz_tick(evidence):
    _, ev = evidence
    assert ev.latency_cycles() < PERIOD_1KHZ_CYCLES


@pytest.mark.xfail(
    strict=True,
    reason="the control interrupt itself is ~3.4-4.9k instructions (~7-10k model cycles; with "
    "the longest masked section, more than the 8,400 of a 10 kHz period) until it meets its "
    "2,000-instruction budget: "
    "test_firmware_tick_budget.py, `make bench`",
)
def test_no_frame_pattern_overruns_a_10khz_tick(evidence):
    _, ev = evidence
    assert ev.latency_cycles() < PERIOD_10KHZ_CYCLES, f"{ev.latency_cycles():.0f} cycles"
