"""Pieces that need no board: metrics on synthetic responses, port detection, progress, CSV."""

import io
import math

import numpy as np
import pytest

from edarm.metrics import step_metrics
from edarm.ports import find_due, list_ports, resolve_port
from edarm_config.errors import LinkError, UsageError
from edarm.progress import Progress


def test_first_order_step_metrics_match_theory():
    t = np.arange(0, 2, 0.001)
    tau = 0.1
    y = 500 + 1000 * (1 - np.exp(-t / tau))  # starts at 500: metrics must subtract it
    m = step_metrics(t, y, np.full_like(t, 1500.0))
    assert m["rise_time_s"] == pytest.approx(tau * math.log(9), abs=0.002)
    assert m["settling_time_s"] == pytest.approx(tau * math.log(50), abs=0.002)
    assert m["overshoot_pct"] == pytest.approx(0, abs=1e-3)
    assert abs(m["steady_state_error_counts"]) < 0.01


def test_negative_underdamped_step_overshoot_and_error():
    t = np.arange(0, 3, 0.001)
    z, wn = 0.3, 20.0
    wd = wn * math.sqrt(1 - z * z)
    shape = 1 - np.exp(-z * wn * t) * (np.cos(wd * t) + z / math.sqrt(1 - z * z) * np.sin(wd * t))
    y = 4000 - 475 * shape  # a step of -500 that stops 25 counts short
    m = step_metrics(t, y, np.full_like(t, 3500.0), delta=-500)
    # About the reference (3500), not the final value (3525): peak 475*(1 + OS) below 4000.
    os_final = math.exp(-math.pi * z / math.sqrt(1 - z * z))
    assert m["overshoot_pct"] == pytest.approx(100 * (475 * (1 + os_final) - 500) / 500, rel=0.01)
    assert m["steady_state_error_counts"] == pytest.approx(-25, abs=0.1)
    assert m["steady_state_error_pct"] == pytest.approx(5.0, abs=0.02)
    assert m["settling_time_s"] is None  # 25 counts short of a 10-count band: never settled


def test_settling_band_is_two_percent_or_one_count():
    t = np.arange(0, 1, 0.001)
    y = np.where(t < 0.2, 1000 + 5 * t / 0.2, 1005.0)  # a 5-count step, linear, then exact
    m = step_metrics(t, y, np.full_like(t, 1005.0))
    assert m["settling_band_counts"] == 1.0
    assert m["settling_time_s"] == pytest.approx(0.8 * 0.2, abs=0.002)


def test_no_motion_gives_no_times():
    t = np.arange(0, 1, 0.01)
    m = step_metrics(t, np.zeros_like(t), np.full_like(t, 100.0))
    assert m["rise_time_s"] is None and m["steady_state_error_pct"] == pytest.approx(100)


class FakePort:
    def __init__(self, device, vid=None, pid=None, description=""):
        self.device, self.vid, self.pid, self.description, self.serial_number = device, vid, pid, description, None


def test_due_detection_prefers_the_native_port():
    ports = [FakePort("/dev/ttyS0"), FakePort("/dev/ttyACM1", 0x2341, 0x003D), FakePort("/dev/ttyACM0", 0x2341, 0x003E)]
    assert [p.kind for p in list_ports(lambda: ports)] == ["due-native", "due-programming", "other"]
    assert find_due(lambda: ports) == "/dev/ttyACM0"
    assert find_due(lambda: [FakePort("/dev/ttyACM3", 0x2A03, 0x003E)]) == "/dev/ttyACM3"


def test_no_due_is_a_clear_link_error(monkeypatch):
    monkeypatch.delenv("EDARM_PORT", raising=False)
    with pytest.raises(LinkError, match="no Arduino Due found"):
        resolve_port(None, lambda: [FakePort("/dev/ttyS0")])
    monkeypatch.setenv("EDARM_PORT", "sim://env")
    assert resolve_port(None, lambda: []) == "sim://env"
    assert resolve_port("sim://arg", lambda: []) == "sim://arg"


def test_two_dues_are_ambiguous():
    two = [FakePort("/dev/ttyACM0", 0x2341, 0x003E), FakePort("/dev/ttyACM1", 0x2341, 0x003E)]
    with pytest.raises(UsageError, match="several"):
        find_due(lambda: two)


def test_progress_draws_only_when_enabled():
    buf = io.StringIO()
    with Progress(10, "homing", enabled=True, stream=buf) as bar:
        bar(10, 10)
    assert "100%" in buf.getvalue() and "10/10" in buf.getvalue()
    quiet = io.StringIO()
    with Progress(10, "homing", enabled=False, stream=quiet) as bar:
        bar(5, 10)
    assert quiet.getvalue() == ""


def test_csv_is_written_whole_or_not_at_all(tmp_path):
    from edarm.plotting import write_csv

    path = tmp_path / "x.csv"
    write_csv(str(path), {"t": [0.0, 0.5], "pos": [1, 2]})
    assert path.read_text() == "t,pos\n0,1\n0.5,2\n"
    with pytest.raises(ValueError):
        write_csv(str(path), {"t": [0.0], "pos": [1, 2]})
    assert path.read_text() == "t,pos\n0,1\n0.5,2\n"  # untouched
    assert [p.name for p in tmp_path.iterdir()] == ["x.csv"]  # no temp file left


def test_flash_programming_port_waits_for_its_node_and_gives_up_clearly(monkeypatch):
    from edarm import flash

    present = iter([False, False, True])  # the 16U2's node returns after the reset
    state = {"t": 0.0}
    monkeypatch.setattr(flash.os.path, "exists", lambda p: next(present, True))
    sleep = lambda s: state.__setitem__("t", state["t"] + s)  # noqa: E731
    assert (
        flash.wait_for_upload_port(
            "/dev/ttyACM0", "due-programming", comports=lambda: [], timeout=5.0, sleep=sleep, clock=lambda: state["t"]
        )
        == "/dev/ttyACM0"
    )
    monkeypatch.setattr(flash.os.path, "exists", lambda p: False)
    with pytest.raises(LinkError, match="did not come back"):
        flash.wait_for_upload_port(
            "/dev/ttyACM0", "due-programming", comports=lambda: [], timeout=2.0, sleep=sleep, clock=lambda: state["t"]
        )
