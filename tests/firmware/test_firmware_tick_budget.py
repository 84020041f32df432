"""The control interrupt's cost on the Cortex-M3, by ISSUED instruction count (deterministic;
see bench_firmware_tick_m3.py and tests/m3_unicorn.py). Figures: `make bench`."""

from __future__ import annotations


import pytest

BENCH = "bench_firmware_tick_m3.py"
CONTROL_TICK_BUDGET = 2000  # issued instructions, 6 joints, HAL included
WORST_ALL = "isr: worst over every period above (frames included)"


@pytest.fixture(scope="module")
def rows(fw):
    bench = fw.load_m3_bench(BENCH, "edarm_bench_firmware_tick_m3")
    with fw.build_lock():
        return bench, {r.name: r for r in bench.measure()}


def test_bench_measures_real_work(rows):
    _, r = rows
    n = {k: v.instructions for k, v in r.items()}
    assert 1000 < n["isr: hold, 6 joints PD"] < n["isr: hold, 6 joints ADRC (homed)"]
    assert n["isr: moving, 6 joints LSPB"] > n["isr: hold, 6 joints ADRC (homed)"]  # six LSPB samples
    assert n["loop: status (~360-byte reply)"] > 5 * n["loop: nothing to do"]
    assert n["loop: one 6-joint telemetry line"] > 5 * n["loop: nothing to do"]


def test_the_control_interrupt_does_no_link_work(rows):
    """Parsing, replies and telemetry run in the loop: nothing the interrupt path calls
    (Board::controlTick, sense, act) branches into the protocol."""
    import subprocess

    bench, _ = rows
    dis = subprocess.run(
        ["arm-none-eabi-objdump", "-d", "-C", "--no-show-raw-insn", str(bench.ELF)],
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    name, calls = None, {}
    for line in dis.splitlines():
        if line.endswith(">:") and "<" in line:
            name = line[line.index("<") + 1 : -2]
            calls[name] = []
        elif name and "\tbl\t" in line or (name and "\tb.w\t" in line):
            calls[name].append(line)
    isr = [
        k for k in calls if k.startswith(("edarm::Board::controlTick(", "edarm::Board::sense(", "edarm::Board::act("))
    ]
    assert len(isr) >= 1
    for k in isr:
        assert not [c for c in calls[k] if "Protocol" in c], (k, [c for c in calls[k] if "Protocol" in c])


def test_pipelined_frames_cost_at_most_four_lines_per_loop_call(rows):
    """max_lines bounds the loop (kLinesPerService = 4): eight pipelined frames are served
    over two calls, each costing about four frames' work, not eight."""
    _, r = rows
    hello, idle = r["loop: hello"].instructions, r["loop: nothing to do"].instructions
    eight = r["loop: 8 hello pipelined (up to 4 lines per call)"].instructions
    assert 3 * hello < eight < 4 * hello + idle
    status = r["loop: status (~360-byte reply)"].instructions
    assert 2.5 * status < r["loop: 3 status pipelined (up to 4 lines per call)"].instructions < 3.1 * status


def test_control_interrupt_fits_the_1khz_period(rows):
    bench, r = rows
    worst = r[WORST_ALL]
    assert worst.cycles < bench.F_CPU / 1000, f"~{worst.cycles / bench.F_CPU * 1e6:.0f} us"


# What the interrupt costs today (docs/realtime.md, "Figures"), with ~8 % margin: a change that
# makes the control tick dearer has to move these on purpose (the budget above is the goal).
CURRENT_COST = {
    "isr: hold, 6 joints ADRC (homed)": 3700,
    "isr: moving, 6 joints LSPB": 4100,
    "isr: streaming, 6 joints queue-driven": 4200,
    "isr: homing, 6 joints seeking": 4400,
    "isr: raw step, 6 joints tracking differentiator": 5200,
    WORST_ALL: 5400,
}


def test_control_interrupt_does_not_get_dearer(rows):
    _, r = rows
    over = {k: r[k].instructions for k, bound in CURRENT_COST.items() if r[k].instructions > bound}
    assert not over, f"control interrupt dearer than {CURRENT_COST}: {over}"


@pytest.mark.xfail(
    strict=True,
    reason="the fixed-point interrupt (per-joint code with each joint's gains folded in, integer "
    "homing) costs ~3.4-3.9k issued instructions holding, moving, streaming and homing and ~5.0k "
    "in a raw step's first ticks (tracking differentiator: fhan and its exact 64-bit square root), "
    "about 570-830 a joint against the ~330 the budget allows: `make bench`, "
    "`bench_firmware_tick_m3.py --profile` for the per-function split",
)
def test_control_interrupt_within_budget_and_10khz(rows):
    bench, r = rows
    worst = r[WORST_ALL]
    assert worst.instructions <= CONTROL_TICK_BUDGET
    assert worst.cycles < bench.F_CPU / 10000


def test_link_commands_mask_the_control_interrupt_on_the_m3(rows):
    """On the Cortex-M3 every BoardControl method the loop calls, and the status snapshot,
    run with PRIMASK set (cpsid i) and restore it (msr primask); the interrupt path does not."""
    import subprocess

    bench, _ = rows
    dis = subprocess.run(
        ["arm-none-eabi-objdump", "-d", "-C", "--no-show-raw-insn", str(bench.ELF)],
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    bodies, name = {}, None
    for line in dis.splitlines():
        if line.endswith(">:") and "<" in line:
            name = line[line.index("<") + 1 : -2]
            bodies[name] = []
        elif name:
            bodies[name].append(line)

    def body(prefix):
        hits = [k for k in bodies if k.startswith(prefix)]
        assert hits, f"{prefix} not in the image"
        return "\n".join(bodies[hits[0]])

    for method in (
        "edarm::Board::moveTo(",
        "edarm::Board::queuePush(",
        "edarm::Board::setController(",
        "edarm::Board::status(",
        "edarm::Board::home(",
    ):
        text = body(method)
        assert "cpsid\ti" in text and "msr\tPRIMASK" in text.replace("primask", "PRIMASK"), method
    assert "cpsid" not in body("edarm::Board::controlTick(")


# Longest interrupt-masked section a command may take (issued instructions). The control
# interrupt is delayed by at most this much: 2,000 instructions is ~36 us at 1.5 CPI / 84 MHz
# (~3.6 % of the 1 kHz period; with the worst control tick, ~5 k instructions today, the
# tick still ends well inside its period, and a 2 k-instruction tick as budgeted above plus
# this delay fits 10 kHz's 100 us). Planning (float LSPB, queue validation, status
# conversions) runs unmasked; only snapshots and publishing are masked.
MASKED_SECTION_BUDGET = 2000


def test_no_command_masks_the_control_interrupt_for_long(rows):
    _, r = rows
    masked = {k: v.instructions for k, v in r.items() if k.startswith("masked: ")}
    kinds = [k for k in masked if "longest" not in k]
    # Every command kind the bench drives was measured, with real masked work in it.
    for kind in (
        "move 6 joints, accepted (plans 6 LSPB)",
        "q 6 joints",
        "4 q pipelined (up to 4 lines per call)",
        "stop 6 moving joints (plans 6 stops)",
        "status (~360-byte reply)",
        "home 6 joints (accepted)",
        "host watchdog stop (the loop plans the 6 stops)",
        "step 6 joints (raw, shaped in the tick)",
    ):
        assert f"masked: {kind}" in masked, kind
        assert masked[f"masked: {kind}"] > 20, kind  # the hooks saw a cpsid .. msr pair
    worst = max(kinds, key=masked.get)
    assert masked[worst] <= MASKED_SECTION_BUDGET, f"{worst}: {masked[worst]} instructions masked"
    assert masked["masked: longest over every command kind above"] == masked[worst]
