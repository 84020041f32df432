"""Once as a user would: `edarm-sim --pty` in one process, the `edarm` CLI in others."""

import json
import pathlib
import subprocess
import sys

import pytest


@pytest.fixture(scope="module")
def pty_board():
    sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[2] / "benchmarks"))  # the benchmark scripts
    from bench_latency import start_pty_emulator

    try:
        proc, path = start_pty_emulator(speed=10)  # 10x: homing takes ~1.6 s of wall time
    except (OSError, RuntimeError) as exc:
        pytest.skip(f"edarm-sim --pty unavailable ({exc}); build the emulator (hil_sim) first")
    yield path
    proc.terminate()
    proc.wait(timeout=5)


def edarm(*argv):
    return subprocess.run([sys.executable, "-m", "edarm.cli", *argv], capture_output=True, text=True, timeout=120)


def test_cli_through_a_pty(pty_board):
    r = edarm("--port", pty_board, "info", "--json")
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)["config_matches"]
    assert edarm("--port", pty_board, "home").returncode == 0
    r = edarm("--port", pty_board, "move", "base=1000", "--wait", "--json")
    assert r.returncode == 0, r.stderr
    assert abs(json.loads(r.stdout)["positions"]["base"] - 1000) <= 1
    assert edarm("--port", pty_board, "move", "base=99999").returncode == 2
    r = edarm("--port", pty_board, "status", "--json")
    assert r.returncode == 0 and abs(json.loads(r.stdout)["joints"]["base"]["position"] - 1000) <= 1
