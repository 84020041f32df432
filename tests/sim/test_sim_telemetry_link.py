"""Compact telemetry on the emulated 64 B/ms USB link (docs/protocol.md section 7): at the
board's maximum rate (200 Hz) every line arrives, evenly spaced, none skipped, and a `q`
frame's acknowledgement keeps its latency; the readable `t` lines at the same rate do not
fit (which is what the compact form is for). Virtual time: deterministic."""

import pytest

import edarm_protocol as P
from hil_sim.bench import link_figures, run_bench


@pytest.fixture(scope="module")
def figures():
    return link_figures(telemetry_hz=200, frames=40, seconds=2.0, seed=1)


def test_compact_telemetry_at_200_hz_skips_nothing(figures):
    c = figures["compact"]
    assert c["skipped"] == 0 and c["tick_gaps"] == 0
    assert 399 <= c["lines"] <= 401  # 2 s at 200 Hz, read every 10 ms
    assert c["line_bytes"] == 156  # "T " + 144 base64 + "*" + 8 hex + "\n" for six joints


def test_compact_telemetry_keeps_the_reply_latency(figures):
    off, c = figures["off"]["latency"], figures["compact"]["latency"]
    assert c["p50_ms"] == off["p50_ms"]
    # at worst the reply waits behind one T line already on the wire: 156 B at 64 B/ms
    assert c["max_ms"] <= off["max_ms"] + 3.0


def test_readable_telemetry_at_200_hz_does_not_fit(figures):
    t = figures["text"]
    assert t["skipped"] > 0 and t["tick_gaps"] > 0
    assert t["latency"]["p50_ms"] > figures["off"]["latency"]["p50_ms"] + 5.0


def test_streaming_bench_with_compact_telemetry_skips_nothing():
    r = run_bench(3.0, seed=2, telemetry_hz=200)
    assert r["telemetry_format"] == "compact" and r["telemetry_hz"] == 200
    assert r["telemetry_skipped"] == 0 and r["telemetry_tick_gaps"] == 0
    assert abs(r["telemetry_lines"] - 200 * r["simulated_s"]) <= 2
    assert r["faults"] == [] and r["overruns"] == 0
    assert r["setpoints_sent"] >= 3.0 / 0.02


def test_host_telemetry_arrays_decode_compact_lines_like_the_readable_ones():
    """The same board state through `t` and `T` lines gives the same arrays (to the `t`
    line's rounding)."""
    from edarm.status import telemetry_arrays
    from hil_sim.client import InProcessHost
    from hil_sim.emulator import Emulator

    emu = Emulator(seed=4)
    try:
        host = InProcessHost(emu)
        emu.host_open()
        host.request("hello")
        host.home()
        emu.advance(3.0)  # settled on the park pose
        got = {}
        for fmt in ("text", "compact"):
            host.request("telem", 100, fmt)
            emu.host_read()
            data = b""
            for _ in range(20):  # read every 10 ms, as a host does
                emu.advance(0.01)
                data += emu.host_read()
            lines = []
            for raw in data.split(b"\n"):
                msg = P.parse_line(raw) if raw else None
                if isinstance(msg, (P.Telemetry, P.CompactTelemetry)):
                    if isinstance(msg, P.CompactTelemetry):
                        msg.names = emu.names
                    lines.append(msg)
            host.request("telem", 0)
            got[fmt] = telemetry_arrays(lines, emu.dt)
        for fmt in got:
            assert got[fmt]["tick"].size >= 19
        # the arm holds still: both formats see the same references and flags, positions within
        # a count, the same drive (to the t line's 3 decimals) and current (2 decimals)
        for name in emu.names:
            tx, cp = got["text"][name], got["compact"][name]
            assert set(tx["ref"].tolist()) == set(cp["ref"].tolist()), name
            assert set(tx["flags"].tolist()) == set(cp["flags"].tolist()), name
            assert abs(tx["pos"].mean() - cp["pos"].mean()) <= 1.0, name
            assert cp["drive"].mean() == pytest.approx(tx["drive"].mean(), abs=2e-3), name
            assert cp["current"].mean() == pytest.approx(tx["current"].mean(), abs=2e-2), name
    finally:
        emu.close()
