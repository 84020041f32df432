"""Link: go-back-N retransmission, exactly-once application, handshake, reconnect.

Runs against the firmware's own protocol and board code (SIL library) with seeded byte faults
in virtual time; the board's counters (status frames_applied) are the ground truth.
"""

import pytest
import serial

import edarm_protocol as proto
from edarm_config.errors import EXIT_LINK, LinkError
from edarm.link import Link


def open_link(port, **kw):
    link = Link("silport", open_port=lambda url, baudrate: port, **kw)
    link.open()
    link.handshake()
    return link


def toggling_ctl(n):
    # ctl frames are short, change board state, and count in frames_applied.
    return [("ctl", ("base", "pd" if i % 2 else "adrc"), i) for i in range(n)]


def test_clean_link_needs_no_retransmits(silport):
    port = silport()
    link = open_link(port)
    fa0 = link.request("status").status().frames_applied
    got = []
    link.exchange(toggling_ctl(500), on_reply=lambda tag, r: got.append((tag, type(r).__name__)))
    assert [t for t, _ in got] == list(range(500))
    assert {k for _, k in got} <= {"Ok", "NoneType"}
    assert link.request("status").status().frames_applied - fa0 == 500
    assert link.stats.retransmits == 0


@pytest.mark.parametrize("seed", [1, 2])
def test_noisy_link_applies_each_frame_exactly_once(silport, seed):
    port = silport(seed=seed)
    link = open_link(port)
    fa0 = link.request("status").status().frames_applied
    port.corrupt, port.drop = 0.01, 0.005  # 1 % of bytes corrupted, 0.5 % dropped
    order = []
    link.exchange(toggling_ctl(1500), on_reply=lambda tag, r: order.append(tag))
    port.corrupt = port.drop = 0.0
    st = link.request("status").status()
    assert order == list(range(1500))  # complete and in order
    assert st.frames_applied - fa0 == 1500  # each applied exactly once (board's count)
    assert link.stats.retransmits > 0 and link.stats.corrupt_lines > 0
    assert st.link["dup"] > 0 or st.link["seqe"] > 0  # the board saw the retransmissions


def test_lost_frame_triggers_go_back_not_a_timeout(silport):
    port = silport()
    link = open_link(port, rto=10.0)  # a timeout would take 10 virtual seconds
    fa0 = link.request("status").status().frames_applied
    real_write = port.write
    state = {"n": 0}

    def write(data):
        state["n"] += 1
        if state["n"] == 3:  # lose the third frame of the window on the way out
            return len(data)
        return real_write(data)

    port.write = write
    t0 = port.clock()
    link.exchange(toggling_ctl(8))
    assert port.clock() - t0 < 1.0
    assert link.stats.go_backs >= 1 and link.stats.timeouts == 0
    port.write = real_write
    assert link.request("status").status().frames_applied - fa0 == 8


def test_dead_link_is_a_link_error(silport):
    port = silport()
    link = open_link(port, rto=0.01, max_tries=5)
    port.drop = 1.0
    with pytest.raises(LinkError, match="no reply") as exc:
        link.request("stop")
    assert exc.value.exit_code == EXIT_LINK


def test_hello_reports_board_identity(silport):
    port = silport(boot_id=0xCAFEF00D)
    link = Link("silport", open_port=lambda url, baudrate: port)
    link.open()
    hello = link.handshake()
    assert hello.boot_id == 0xCAFEF00D
    assert hello.protocol == proto.PROTOCOL_VERSION
    assert len(hello.joints) == 6 and hello.joints[0] == "base"


def test_port_that_vanishes_and_returns_is_reopened(silport):
    port = silport()
    opened = []

    def open_port(url, baudrate):
        opened.append(url)
        return port

    link = Link("silport", open_port=open_port)
    link.open()
    link.handshake()
    fa0 = link.request("status").status().frames_applied
    real_read = port.read
    state = {"fail": 2}

    def flaky_read(size=1):
        if state["fail"]:
            state["fail"] -= 1
            raise serial.SerialException("device reports readiness to read but returned no data")
        return real_read(size)

    port.read = flaky_read
    link.exchange(toggling_ctl(20))
    port.read = real_read
    assert link.stats.reconnects == 2 and len(opened) == 3
    assert link.request("status").status().frames_applied - fa0 == 20


def test_reconnect_to_a_restarted_board_is_refused(silport):
    first, second = silport(boot_id=1), silport(boot_id=2)
    ports = [first]
    warned = []
    link = Link("silport", open_port=lambda url, baudrate: ports[-1], warn=warned.append)
    link.open()
    link.handshake()
    ports.append(second)

    def gone(size=1):
        raise serial.SerialException("port vanished")

    first.read = gone
    with pytest.raises(LinkError, match="restarted"):
        link.request("status")
    assert warned and "restarted" in warned[0]


def test_spontaneous_hello_with_new_boot_id_warns(silport):
    port = silport(boot_id=5)
    warnings = []
    link = Link("silport", open_port=lambda url, baudrate: port, warn=warnings.append)
    link.open()
    link.handshake()
    body = b"hello - fw=0.1.0 proto=2 boot=00000006 reset=watchdog config=x period_us=1000 tmax=200 queue=64 joints=1 names=base"
    link._dispatch(proto.parse_line(proto.with_crc(body)))
    assert warnings and "restarted" in warnings[0] and "watchdog" in warnings[0]
    assert link.stats.board_resets == 1


def test_telemetry_is_demultiplexed_into_the_buffer(silport):
    port = silport()
    link = open_link(port)
    assert link.request("telem", 100).fields["hz"] == "100"
    link.wait(0.2)
    link.request("telem", 0)
    n = len(link.telemetry)
    assert 15 <= n <= 25  # 100 Hz for 0.2 s of virtual time
    ticks = [t.tick for t in link.telemetry]
    assert ticks == sorted(ticks)


def test_board_restart_fails_the_frame_in_flight_then_resynchronises(silport):
    port = silport(boot_id=0x10)
    warnings = []
    link = open_link(port, warn=warnings.append)
    link.request("status")
    port.reset(boot_id=0x20)
    with pytest.raises(LinkError, match="restarted"):
        link.request("ctl", "base", "pd")
    assert warnings and "00000010 -> 00000020" in warnings[0]
    st = link.request("status").status()  # a new session: works again
    assert link.hello.boot_id == 0x20 and st.frames_applied == 0
    link.request("ctl", "base", "pd")
    assert link.request("status").status().frames_applied == 1
