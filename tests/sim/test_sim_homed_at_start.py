"""`sim://` with no name is a board homed at start (by the firmware's own homing), so one-shot
CLI commands work; a named board boots un-homed like the Due; `homed=0|1` overrides."""

import re
import subprocess
import sys

import pytest
import serial

import hil_sim.protocol_sim as protocol_sim
from edarm.arm import connect


@pytest.fixture(autouse=True)
def _fresh_boards():
    protocol_sim.discard_all()
    yield
    protocol_sim.discard_all()


def _homed(url):
    with connect(url) as arm:
        return {name: js["homed"] for name, js in arm.status()["joints"].items()}


def test_unnamed_board_is_homed_named_board_is_not():
    assert all(_homed("sim://").values())
    assert not any(_homed("sim://fresh-board").values())
    assert all(_homed("sim://fresh-homed?homed=1").values())


def test_bad_homed_value_is_refused():
    with pytest.raises(serial.SerialException, match="homed='yes' must be 0 or 1"):
        serial.serial_for_url("sim://x?homed=yes")


def _edarm(*args):
    return subprocess.run([sys.executable, "-m", "edarm.cli", *args], capture_output=True, text=True, timeout=120)


def test_one_shot_move_on_plain_sim_ends_within_one_count():
    r = _edarm("--port", "sim://", "move", "base=1000", "--wait")
    assert r.returncode == 0, r.stderr
    m = re.search(r"base=(-?\d+)", r.stdout)
    assert m and abs(int(m.group(1)) - 1000) <= 1, r.stdout


def test_one_shot_move_outside_the_soft_limits_exits_2_and_names_the_limit():
    r = _edarm("--port", "sim://", "move", "base=16000", "--wait")
    assert r.returncode == 2
    assert "0..15000" in r.stderr and "nothing was sent" in r.stderr


def test_bad_sim_option_is_bad_usage_exit_2_missing_device_is_link_failure_exit_3():
    r = _edarm("--port", "sim://x?bogus=1", "status")
    assert r.returncode == 2 and "unknown option 'bogus'" in r.stderr
    r = _edarm("--port", "/dev/ttyEDARM-NOPE", "status")
    assert r.returncode == 3 and "cannot open" in r.stderr
