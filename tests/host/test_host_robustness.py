"""Must-show: 10,000 setpoints through a link that corrupts 1 % of bytes and drops 0.5 %
arrive complete, in order, each applied exactly once (the firmware's own counters)."""

import math

import pytest

pytest.importorskip("hil_sim.protocol_sim", reason="the emulator (hil_sim) is needed: make venv && make sil")


def test_ten_thousand_setpoints_through_a_noisy_link():
    from hil_sim import protocol_sim

    from edarm.arm import connect

    n = 10_000
    with connect("sim://host-robust?seed=11") as arm:
        arm.home()
        st0 = arm.status_raw()
        emu = arm.link.port.emulator
        emu.inject("serial_corrupt,rate=0.01")
        emu.inject("serial_drop,rate=0.005")
        # A smooth path (within the profile speed limits: even one count per 3 ms segment is
        # 333 counts/s, so two joints whose limits allow it) so the board accepts every point.
        points = [
            (0.003, {"base": int(7500 + 300 * math.sin(i / 200)), "wrist_roll": int(3115 + 100 * math.sin(i / 100))})
            for i in range(n)
        ]
        acked = []
        summary = arm.stream(points, wait=False, progress=lambda done, total: acked.append(done))
        emu.clear_faults()  # status replies (~420 bytes) rarely survive the noise
        st = arm.wait_queue_empty(timeout=60)
    protocol_sim.discard("host-robust")

    assert acked == list(range(1, n + 1))  # complete, in order
    assert st.queue_applied - st0.queue_applied == n  # each setpoint played once
    assert st.frames_applied - st0.frames_applied == summary["frames"]  # each frame applied once
    assert summary["frames"] == n + summary["refused_probes"]
    assert summary["retransmits"] > 0 and summary["corrupt_lines"] > 0
    assert st.link["crc"] > 0  # the board saw corruption too
    print(
        f"\n10,000 setpoints: {summary['retransmits']} retransmits, {summary['go_backs']} go-backs, "
        f"{summary['timeouts']} timeouts, {summary['send_time_s']:.1f} s virtual"
    )


def test_link_survives_the_port_going_quiet_and_coming_back():
    """sim fault port_close: the host's port is dead for 1 s (like a pulled USB cable)."""
    from hil_sim import protocol_sim

    from edarm.arm import connect

    with connect("sim://host-outage?seed=4") as arm:
        st0 = arm.status_raw()
        arm.link.port.emulator.inject("port_close,for=1.0")
        t0 = arm.clock()
        for i in range(10):
            arm.set_controller("base", "pd" if i % 2 else "adrc")
        waited = arm.clock() - t0
        st = arm.status_raw()
        stats = arm.link.stats
    protocol_sim.discard("host-outage")
    assert 1.0 <= waited < 3.0  # retried with backoff, then recovered
    assert stats.timeouts > 0 and stats.board_resets == 0
    assert st.frames_applied - st0.frames_applied == 10  # nothing lost, nothing doubled
