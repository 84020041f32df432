"""Builds and runs each C++ unit test binary (firmware/tests/test_*.cpp, tiny_test.h):
the exit code is the number of failed checks."""

from __future__ import annotations

import pathlib
import subprocess

import pytest

FIRMWARE_TESTS = pathlib.Path(__file__).resolve().parents[2] / "firmware" / "tests"
NAMES = sorted(p.stem for p in FIRMWARE_TESTS.glob("test_*.cpp"))


@pytest.mark.parametrize("name", NAMES)
def test_firmware_cpp_unit(fw, name):
    fw.make_ok(f"build/tests/{name}")
    proc = subprocess.run([str(fw.build / "tests" / name)], cwd=fw.repo, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stdout[-6000:] + proc.stderr[-2000:]
