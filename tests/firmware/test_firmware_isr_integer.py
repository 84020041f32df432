"""The control interrupt is integer arithmetic: nothing the Cortex-M3 image's
Board::controlTick can reach calls a soft-float or double helper (__aeabi_f*, __aeabi_d*,
__aeabi_*2f / *2d conversions) or libm. The call graph is read from the disassembly of the
bench image (the firmware's cross-build flags): every direct call (bl) and tail call (b.w to
another function) from controlTick on. An indirect call (blx through a register) would hide an
edge, so the test refuses one as well."""

from __future__ import annotations

import re
import subprocess

import pytest

BENCH = "bench_firmware_tick_m3.py"
# Mangled names (demangled template names hold '>', which the disassembly's <name+off> uses).
ROOT = "_ZN5edarm5Board11controlTick"
FLOAT_HELPER = re.compile(r"^(__aeabi_(f|d|[a-z0-9]*2[fd])|__(add|sub|mul|div)[sd]f3|sqrtf?|sinf?|cosf?|atan2f?)")


@pytest.fixture(scope="module")
def call_graph(fw):
    bench = fw.load_m3_bench(BENCH, "edarm_bench_firmware_tick_m3_isr")
    with fw.build_lock():
        bench.build()
        dis = subprocess.run(
            ["arm-none-eabi-objdump", "-d", "--no-show-raw-insn", str(bench.ELF)],
            capture_output=True,
            text=True,
            check=True,
        ).stdout
    calls: dict[str, set[str]] = {}
    indirect: dict[str, list[str]] = {}
    name = None
    for line in dis.splitlines():
        if line.endswith(">:") and "<" in line:
            name = line[line.index("<") + 1 : -2]
            calls[name], indirect[name] = set(), []
            continue
        if name is None:
            continue
        m = re.search(r"\t(bl|b\.w|b)\t[0-9a-f]+ <([^>+]+)(\+0x[0-9a-f]+)?>", line)
        if m and m.group(2) != name and (m.group(1) == "bl" or not m.group(3)):
            calls[name].add(m.group(2))
        if re.search(r"\tblx\t(r\d+|ip|lr)", line):
            indirect[name].append(line.strip())
    return calls, indirect


def reachable(calls: dict[str, set[str]], root: str) -> set[str]:
    roots = [k for k in calls if k.startswith(root)]
    assert roots, f"{root} not in the image"
    seen, todo = set(roots), list(roots)
    while todo:
        for callee in calls.get(todo.pop(), ()):
            if callee not in seen:
                seen.add(callee)
                todo.append(callee)
    return seen


def test_the_graph_reaches_the_interrupt_path(call_graph):
    calls, _ = call_graph
    r = reachable(calls, ROOT)
    # The law, the supervisor and ProfileTrack::step are inlined into each joint's actJoint<J>
    # (and Board::updateMotion); what stays out of line must still be reached: the tracking
    # differentiator's step, the homing transitions, the track they replay, the queue player.
    for part in (
        "5Board3act",
        "5Board8actJoint",
        "5Board12updateMotion",
        "16JointControllerQ9shapeStep",
        "13HomingMachine9seekEnded",
        "12ProfileTrack6rewind",
        "SetpointPlayer",
    ):
        assert any(part in k for k in r), part


def test_no_float_helper_is_reachable_from_the_control_interrupt(call_graph):
    calls, indirect = call_graph
    r = reachable(calls, ROOT)
    floats = sorted(k for k in r if FLOAT_HELPER.match(k))
    assert not floats, floats
    blx = {k: v for k, v in indirect.items() if k in r and v}
    assert not blx, blx


def test_the_check_would_see_a_float_helper(call_graph):
    """The loop side plans in float: the same walk from a planning command finds the helpers."""
    calls, _ = call_graph
    r = reachable(calls, "_ZN5edarm5Board6moveTo")
    assert any(FLOAT_HELPER.match(k) for k in r)
