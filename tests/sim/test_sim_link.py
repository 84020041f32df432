"""The emulated link as the real parts behave: a bounded host output buffer that blocks the
writer (CDC back-pressure), a pty close + reopen seen as a new host, boot ids that differ
between fresh emulators unless a seed is given, and the bench's queue bookkeeping."""

import signal
import subprocess
import sys
import textwrap
import time

import pytest
import serial

import edarm_protocol as P
from hil_sim.emulator import Emulator


def test_sim_params_load_with_tomli_when_tomllib_is_missing():
    """Python 3.10 has no tomllib: the loader falls back to tomli (same API)."""
    code = textwrap.dedent("""
        import sys
        try:
            import tomllib
        except ModuleNotFoundError:             # Python 3.10: the real backport is what runs
            import tomli as tomllib
        sys.modules["tomli"] = tomllib          # stands in for the backport
        sys.modules["tomllib"] = None           # import tomllib -> ModuleNotFoundError
        from hil_sim.params import load_params, tomllib as used
        assert sys.modules["tomli"] is used
        print(load_params().substeps)
    """)
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "2"


def test_sim_host_write_buffer_is_bounded_and_blocks(sim_port):
    port = sim_port("seed=1")
    emu = port.emulator
    cap = emu.params.host_write_buffer_bytes
    junk = b"\n" * 64  # empty lines: the board ignores them
    big = junk * (40_000_000 // len(junk))
    # non-blocking (write_timeout=0): only what fits in the host's output buffer is taken
    port.write_timeout = 0
    assert port.write(big) == cap
    assert emu.pending_to_board == cap
    assert port.write(b"more") == 0  # still full: nothing taken
    # blocking: virtual time passes while the board drains the buffer at the link byte rate
    port.reset_output_buffer()
    port.write_timeout = None
    payload = junk * 400  # 25 KB
    t0 = port.clock()
    assert port.write(payload) == len(payload)
    per_s = emu.params.usb_bytes_per_frame / 0.001
    assert port.clock() - t0 >= (len(payload) - cap) / per_s - 0.002
    assert emu.pending_to_board <= cap
    # a write timeout shorter than the drain time raises, as pyserial does
    port.write_timeout = 0.01
    with pytest.raises(serial.SerialTimeoutException):
        port.write(big)
    assert emu.pending_to_board <= cap


def test_sim_boot_id_fresh_without_seed_and_fixed_with_one():
    a, b = Emulator(), Emulator()
    c, d = Emulator(seed=4), Emulator(seed=4)
    try:
        assert a.boot_id != b.boot_id  # two power-ups of the board
        assert c.boot_id == d.boot_id  # a seed makes the session repeatable
    finally:
        for e in (a, b, c, d):
            e.close()


def _spontaneous_hello(port, wait_s=5.0):
    end = time.monotonic() + wait_s
    while time.monotonic() < end:
        line = port.readline()
        msg = P.parse_line(line) if line else None
        if isinstance(msg, P.Hello) and msg.seq is None:
            return msg
    return None


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="pty packet mode is Linux behaviour")
def test_sim_pty_close_and_immediate_reopen_is_a_new_host():
    """The emulator is stopped (SIGSTOP) while the host closes and reopens the port, so it
    never sees the pty hung up: it must still tell the new host from the old one (the Due
    sees DTR drop and rise) and greet it with a spontaneous hello."""
    proc = subprocess.Popen(
        [sys.executable, "-m", "hil_sim.cli", "--pty", "--quiet"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        path = proc.stdout.readline().strip()
        assert path, proc.stderr.read()
        first = serial.Serial(path, 115200, timeout=0.5)
        assert _spontaneous_hello(first) is not None
        proc.send_signal(signal.SIGSTOP)
        try:
            first.close()
            second = serial.Serial(path, 115200, timeout=0.5)
        finally:
            proc.send_signal(signal.SIGCONT)
        with second:
            assert _spontaneous_hello(second) is not None, "the reopen was not seen as a new host"
    finally:
        proc.terminate()
        proc.wait(10)


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="pty back-pressure is Linux behaviour")
def test_sim_pty_writer_is_back_pressured():
    """A host writing faster than the link takes it waits (the pty fills) instead of the
    emulator buffering without limit."""
    proc = subprocess.Popen(
        [sys.executable, "-m", "hil_sim.cli", "--pty", "--quiet"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        path = proc.stdout.readline().strip()
        with serial.Serial(path, 115200, timeout=0.1, write_timeout=0.5) as port:
            junk = b"\n" * 64
            with pytest.raises(serial.SerialTimeoutException):
                port.write(junk * (8_000_000 // len(junk)))  # 8 MB: 2 minutes at 64 B/ms
    finally:
        proc.terminate()
        proc.wait(10)


def test_sim_bench_keeps_the_intended_queue():
    from hil_sim.bench import run_bench

    r = run_bench(1.0, seed=0)
    assert r["faults"] == []
    assert 1 <= r["max_queue_waiting"] <= r["keep_queued"]
