"""`edarm-sim` as a user runs it: --pty and --tcp with an unmodified pyserial client,
the 1200-baud touch on the pty, bench, and bad input (one line, exit 2, nothing left)."""

import json
import os
import subprocess
import sys
import time

import pytest
import serial

import edarm_protocol as P

EDARM_SIM = [sys.executable, "-m", "hil_sim.cli"]


def start(*args):
    proc = subprocess.Popen([*EDARM_SIM, *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    first = proc.stdout.readline().strip()
    if not first:
        err = proc.stderr.read()
        proc.wait(10)
        pytest.fail(f"edarm-sim {' '.join(args)} printed nothing: {err}")
    return proc, first


def stop(proc):
    proc.terminate()
    try:
        assert proc.wait(10) == 0
    finally:
        if proc.poll() is None:
            proc.kill()


def read_reply(port, timeout=5.0):
    """First non-spontaneous line (wall-clock: this is a real serial port)."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        line = port.readline()
        if not line:
            continue
        parsed = P.parse_line(line)
        if getattr(parsed, "seq", None) is not None:
            return parsed
    raise AssertionError("no reply")


def hello_exchange(url, **kw):
    with serial.serial_for_url(url, baudrate=115200, timeout=0.5, **kw) as port:
        port.write(P.encode_frame(9, "hello"))
        reply = read_reply(port)
        assert isinstance(reply, P.Hello) and reply.seq == 9
        return reply


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="pty hang-up detection is Linux behaviour")
def test_sim_cli_pty_hello_with_plain_pyserial():
    proc, path = start("--pty", "--quiet", "--seed", "3")
    try:
        assert path.startswith("/dev/") and os.path.exists(path)
        hello = hello_exchange(path)
        assert hello.reset_cause == "power_on"
    finally:
        stop(proc)


def test_sim_cli_tcp_hello_with_plain_pyserial():
    proc, url = start("--tcp", "127.0.0.1:0", "--quiet")
    try:
        assert url.startswith("socket://127.0.0.1:")
        hello_exchange(url)
        hello_exchange(url)  # reconnect: the same board answers again
    finally:
        stop(proc)


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="pty termios visibility is Linux behaviour")
def test_sim_cli_pty_1200_baud_touch_reboots():
    proc, path = start("--pty", "--quiet", "--speed", "10")
    try:
        first = hello_exchange(path)
        touch = serial.Serial(path, 1200)
        touch.close()
        deadline = time.monotonic() + 10
        while True:
            assert time.monotonic() < deadline, "the board did not come back after the touch"
            time.sleep(0.05)
            with serial.Serial(path, 115200, timeout=0.3) as port:
                port.write(P.encode_frame(3, "hello"))
                line = port.readline()
                if line:
                    again = P.parse_line(line)
                    if isinstance(again, P.Hello):
                        break
        assert again.reset_cause == "software" and again.boot_id != first.boot_id
    finally:
        stop(proc)


def run_cli(*args, timeout=60):
    return subprocess.run([*EDARM_SIM, *args], capture_output=True, text=True, timeout=timeout)


def test_sim_cli_bench_prints_the_figure():
    result = run_cli("bench", "--duration", "2", "--json")
    assert result.returncode == 0, result.stderr
    figure = json.loads(result.stdout)
    assert {"simulated_s", "wall_s", "realtime_factor"} <= set(figure)
    assert figure["simulated_s"] >= 2.0 and figure["faults"] == []


@pytest.mark.parametrize(
    "args, message",
    [
        (["--pty", "--fault", "bogus:elbow"], "unknown kind 'bogus'"),
        (["--pty", "--fault", "jam:knee"], "unknown joint 'knee'"),
        (["--pty", "--fault", "torque_step:base"], "needs nm=VALUE"),
        (["--tcp", "192.0.2.1:5000"], "not a loopback address"),
        (["--tcp", "127.0.0.1:notaport"], "is not a number"),
        (["--pty", "--speed", "-3"], "must be > 0"),
        (["--pty", "--params", "/nonexistent/plant.toml"], "file: not found"),
        (["bench", "--duration", "0"], "must be > 0"),
    ],
)
def test_sim_cli_bad_input_one_line_exit_2(args, message):
    result = run_cli(*args, timeout=30)
    assert result.returncode == 2
    assert result.stdout == ""
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and message in lines[0], result.stderr


def test_sim_cli_tcp_port_in_use_exit_2():
    proc, url = start("--tcp", "127.0.0.1:0", "--quiet")
    try:
        port = url.rsplit(":", 1)[1]
        result = run_cli("--tcp", f"127.0.0.1:{port}", timeout=30)
        assert result.returncode == 2 and "cannot listen" in result.stderr
        assert result.stdout == ""
    finally:
        stop(proc)


@pytest.mark.parametrize(
    "table, key, value, message",
    [
        ("arm", "forearm_mass_kg", -1.5, "arm.forearm_mass_kg: must be > 0"),
        ("motor", "encoder_counts_per_rev", 0, "motor.encoder_counts_per_rev: must be > 0"),
        ("motor", "resistance_ohm", "nine", "expected a number"),
    ],
)
def test_sim_cli_non_physical_params_exit_2(tmp_path, table, key, value, message):
    from hil_sim.params import DEFAULT_PARAMS

    text = DEFAULT_PARAMS.read_text()
    lines = [ln for ln in text.splitlines() if not ln.startswith(f"{key} ")]
    out = []
    for ln in lines:
        out.append(ln)
        if ln.split("#")[0].strip() == f"[{table}]":
            out.append(f"{key} = {json.dumps(value)}")
    bad = tmp_path / "bad.toml"
    bad.write_text("\n".join(out) + "\n")
    result = run_cli("--pty", "--params", str(bad), timeout=30)
    assert result.returncode == 2 and result.stdout == ""
    assert message in result.stderr and len(result.stderr.strip().splitlines()) == 1


def test_sim_cli_missing_param_exit_2(tmp_path):
    from hil_sim.params import DEFAULT_PARAMS

    text = "\n".join(ln for ln in DEFAULT_PARAMS.read_text().splitlines() if not ln.startswith("kt_nm_per_a"))
    bad = tmp_path / "missing.toml"
    bad.write_text(text)
    result = run_cli("bench", "--params", str(bad), timeout=30)
    assert result.returncode == 2 and "motor.kt_nm_per_a: missing" in result.stderr


def test_sim_cli_info_reports_calibration():
    result = run_cli("info", "--json")
    assert result.returncode == 0, result.stderr
    rows = json.loads(result.stdout)
    assert [r["joint"] for r in rows][:2] == ["base", "shoulder"]
    for r in rows:
        assert 0.6 * r["config_b0"] <= r["input_gain_cps2"] <= 1.4 * r["config_b0"], r
        assert 1000 <= r["no_load_cps"] <= 2000, r
    assert next(r for r in rows if r["joint"] == "shoulder")["hold_drive"] > 0.05
