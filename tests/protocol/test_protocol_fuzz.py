"""A short libFuzzer run of the real Protocol + Board behind the oracle (firmware/fuzz):
no crash, no sanitizer report, no oracle violation. The long campaign (10 M executions) is
`make fuzz`; this is its smoke test in `make test`."""

from __future__ import annotations

import pathlib
import re
import shutil
import subprocess

import pytest

REPO = pathlib.Path(__file__).resolve().parents[2]
FUZZ = REPO / "firmware" / "fuzz"
RUNS = 20_000


def _have_libfuzzer() -> str | None:
    clang = shutil.which("clang++")
    if not clang:
        return "clang++ not found: install clang (with libFuzzer) to run the protocol fuzz smoke test"
    probe = subprocess.run(
        [clang, "-fsanitize=fuzzer", "-x", "c++", "-", "-o", "/dev/null"],
        input='extern "C" int LLVMFuzzerTestOneInput(const unsigned char*, unsigned long){return 0;}',
        capture_output=True,
        text=True,
    )
    if probe.returncode != 0:
        return "clang++ has no libFuzzer (-fsanitize=fuzzer): install clang's compiler-rt"
    return None


def test_fuzz_smoke_finds_nothing():
    missing = _have_libfuzzer()
    if missing:
        pytest.skip(missing)
    build = subprocess.run(["make", "-C", str(FUZZ), "--no-print-directory"], capture_output=True, text=True)
    assert build.returncode == 0, build.stdout[-3000:] + build.stderr[-3000:]
    run = subprocess.run(
        ["make", "-C", str(FUZZ), "--no-print-directory", "smoke", f"RUNS={RUNS}", "SEED=7"],
        capture_output=True,
        text=True,
        timeout=1800,
    )
    log = run.stdout + run.stderr
    assert "ORACLE VIOLATION" not in log, log[-4000:]
    assert "ERROR: AddressSanitizer" not in log and "runtime error" not in log, log[-4000:]
    assert run.returncode == 0, log[-4000:]
    m = re.search(r"stat::number_of_executed_units: (\d+)", log)
    assert m and int(m.group(1)) >= RUNS, log[-2000:]
