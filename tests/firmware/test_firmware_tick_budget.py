"""The control tick fits its period on the Cortex-M3 (estimate from executed instructions,
see bench_firmware_tick_m3.py): holding, homing, a host frame and a telemetry line are each
measured; even their sum must stay inside the 1 ms period at the assumed 1.5 cycles per
instruction. Deterministic (instruction counts), ~4 s."""

from __future__ import annotations

import importlib.util
import pathlib

import pytest

BENCH = pathlib.Path(__file__).with_name("bench_firmware_tick_m3.py")


def load_bench():
    spec = importlib.util.spec_from_file_location("edarm_bench_firmware_tick_m3", BENCH)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_firmware_tick_fits_the_period_on_cortex_m3(fw):
    bench = load_bench()
    missing = bench.missing_tool()
    if missing:
        pytest.skip(f"install {missing}")
    with open(fw.build / ".make.lock", "w") as lock:
        import fcntl
        fcntl.flock(lock, fcntl.LOCK_EX)
        rows = dict(bench.measure())
    hold = rows["hold, 6 joints ADRC, no telemetry"]
    assert 1000 < hold < rows["homing, 6 joints seeking"]           # the bench measured real work
    # Worst plausible tick: six joints homing + a frame parsed + a telemetry line.
    frame_extra = rows["tick parsing a frame (move, refused: not homed)"] - hold
    telemetry_extra = rows["tick emitting a 6-joint telemetry line (200 Hz)"] - hold
    worst = rows["homing, 6 joints seeking"] + frame_extra + telemetry_extra
    assert bench.micros(worst) < bench.PERIOD_US, f"worst tick ~{bench.micros(worst):.0f} us"
