"""Cortex-M3 instruction budget of the protocol (deterministic counts, not timings).

Counts come from tests/protocol/bench_protocol_m3.py (the firmware's code, cross-compiled,
run under an instruction-counting emulator). The bounds are about 2x today's figures: they
catch a regression such as double-precision or per-character soft-float work creeping into
the formatter, not a few percent.
"""

import importlib.util
import pathlib

import pytest

HERE = pathlib.Path(__file__).resolve().parent
spec = importlib.util.spec_from_file_location("bench_protocol_m3", HERE / "bench_protocol_m3.py")
bench = importlib.util.module_from_spec(spec)
spec.loader.exec_module(bench)

BOUNDS = {
    "tick, telemetry off": 1_000,
    "tick between telemetry lines": 1_000,
    "tick emitting a telemetry line": 25_000,
    "frame: 4 status (reply ~360 bytes)": 26_000,
    "frame: 3 move (6 joints)": 14_000,
    "frame: 2 q 20 base=7510 shoulder=1205": 7_000,
    "retransmission of 3 (history reply)": 9_000,
    "159-byte line, bad CRC": 11_000,
    "200-byte over-long line": 12_000,
}


def test_protocol_instruction_budget():
    try:
        rows = dict(bench.measure())
    except RuntimeError as exc:
        pytest.skip(str(exc))
    assert set(rows) == set(BOUNDS)
    over = {k: (v, BOUNDS[k]) for k, v in rows.items() if v > BOUNDS[k]}
    assert not over, f"instructions over budget (got, bound): {over}"
    # the counter really counts: a status reply costs far more than an idle tick
    assert rows["frame: 4 status (reply ~360 bytes)"] > 10 * rows["tick, telemetry off"]
