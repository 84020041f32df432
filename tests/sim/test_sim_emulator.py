"""The emulated board through sim:// (lockstep virtual time): hello, steps under ADRC and
PD, determinism, the 1200-baud touch, the link byte rate."""

import pytest

import edarm_protocol as P
from sim_test_client import LinkClient

STEP = 400


def homed_client(sim_port, joints, query="seed=1"):
    port = sim_port(query)
    client = LinkClient(port)
    client.hello()
    client.home(*joints)
    client.settle(0.5)
    return port, client


def test_sim_url_hello_and_virtual_clock(sim_port):
    port = sim_port("seed=3")
    first = P.parse_line(port.readline())
    assert isinstance(first, P.Hello) and first.seq is None and first.reset_cause == "power_on"
    assert port.clock() < 0.01  # the spontaneous hello comes on the first ticks
    client = LinkClient(port)
    hello = client.hello()
    assert hello.boot_id == first.boot_id
    assert hello.joints == port.emulator.names
    before = port.clock()
    port.sleep(2.5)
    assert port.clock() == pytest.approx(before + 2.5, abs=1e-9)


def step_error(client, joint, delta, controller, settle_s=3.0):
    assert isinstance(client.request("ctl", joint, controller), P.Ok)
    client.settle(0.3)
    start = client.status().joint(joint).position
    reply = client.request("step", **{joint: start + delta})
    assert isinstance(reply, P.Ok), reply
    client.settle(settle_s)
    js = client.status().joint(joint)
    assert js.faults == 0, js.fault_names
    return js.position - (start + delta)


@pytest.mark.parametrize("joint", ["base", "shoulder", "elbow", "wrist_pitch", "wrist_roll", "gripper"])
def test_sim_adrc_step_settles_within_one_count(sim_port, joint):
    port, client = homed_client(sim_port, [joint])
    for delta in (+STEP, -STEP):
        err = step_error(client, joint, delta, "adrc")
        assert abs(err) <= 1, (joint, delta, err)


def test_sim_pd_step_leaves_gravity_error(sim_port, record_property):
    """PD (Ziegler-Nichols gains from the config) leaves the error the physics gives: larger
    lifting the shoulder against gravity than lowering it. Reported, not tuned away."""
    port, client = homed_client(sim_port, ["shoulder"])
    up = step_error(client, "shoulder", +STEP, "pd")
    down = step_error(client, "shoulder", -STEP, "pd")
    record_property("pd_shoulder_error_up_counts", up)
    record_property("pd_shoulder_error_down_counts", down)
    assert abs(up) >= 0.02 * STEP  # a visible steady-state error (paper: ~5 %)
    assert abs(up) > abs(down)  # gravity makes lifting worse
    adrc = step_error(client, "shoulder", +STEP, "adrc")
    assert abs(adrc) <= 1


def test_sim_drive_saturation_slows_large_steps(sim_port):
    """Twice the step takes clearly more than the same time: the drive saturates."""
    port, client = homed_client(sim_port, ["base"])

    def time_to_reach(delta):
        start = client.status().joint("base").position
        client.request("step", base=start + delta)
        t0 = client.clock()
        while client.clock() - t0 < 10:
            client.settle(0.02)
            if abs(client.status().joint("base").position - (start + delta)) <= 5:
                return client.clock() - t0
        raise AssertionError("step never arrived")

    small, large = time_to_reach(500), time_to_reach(4000)
    assert large > 4 * small  # a linear loop would take the same time for both


def transcript(sim_port, seed, log_path=None):
    query = f"seed={seed}&fault=encoder_glitch:wrist_roll@1.0,rate=5,counts=1,for=0.5"
    if log_path:
        query += f"&log={log_path}"
    port = sim_port(query, name=f"det-{seed}-{log_path.name if log_path else 'nolog'}")
    client = LinkClient(port)
    client.hello()
    client.request("telem", 50)
    client.request("home", "base", "wrist_roll")
    client.settle(3.0)
    data = b"".join(line.raw for line in client.lines)
    port.emulator.close_log()
    return data, port.emulator.tick


def test_sim_same_seed_same_bytes_and_log(sim_port, tmp_path):
    a, ticks = transcript(sim_port, 7, tmp_path / "a.csv")
    b, _ = transcript(sim_port, 7, tmp_path / "b.csv")
    c, _ = transcript(sim_port, 8)
    assert len(a) > 5000 and a == b
    assert a != c  # the boot id (and the glitch pattern) follow the seed
    log_a, log_b = (tmp_path / "a.csv").read_bytes(), (tmp_path / "b.csv").read_bytes()
    assert log_a == log_b
    lines = log_a.decode().splitlines()
    assert lines[0].startswith("t_s,base.pos_counts,base.encoder,")
    assert len(lines) == ticks + 1  # header + one row per control period (full rate)
    assert not (tmp_path / "a.csv.partial").exists()


def test_sim_touch_1200_reboots_with_new_boot_id(sim_port):
    port = sim_port("seed=4", name="touch-board")
    client = LinkClient(port)
    first = client.hello()
    port.baudrate = 1200
    port.close()
    again = sim_port(name="touch-board")  # same NAME: same board
    dwell = again.emulator.params.bootloader_dwell_s
    t0 = again.clock()
    assert again.read_until(b"\n") == b""  # boot loader: silent
    line = None
    while again.clock() - t0 < dwell + 1.0:
        raw = again.readline()
        if raw:
            line = P.parse_line(raw)
            break
    assert isinstance(line, P.Hello)
    assert line.reset_cause == "software" and line.boot_id != first.boot_id
    assert again.clock() - t0 >= dwell - 0.01


def test_sim_reopen_without_touch_keeps_the_board(sim_port):
    port = sim_port("seed=5", name="keep-board")
    boot = LinkClient(port).hello().boot_id
    port.close()
    port = sim_port(name="keep-board")
    assert LinkClient(port).hello().boot_id == boot


def test_sim_link_byte_rate_is_bounded(sim_port):
    """Host-to-board bytes enter at most usb_bytes_per_frame per 1 ms frame, and bytes
    the 512-byte RX ring refuses wait on the host side."""
    port = sim_port("seed=6")
    emu = port.emulator
    port.readline()
    per_frame = emu.params.usb_bytes_per_frame
    burst = b"status\n" * 300  # 2100 bytes
    port.write(burst)
    emu.run(1)
    assert emu.pending_to_board == len(burst) - per_frame
    emu.run(9)
    accepted = len(burst) - emu.pending_to_board
    assert 512 <= accepted < 10 * per_frame  # the RX ring filled: the rest waits (NAK), not lost
    replies = 0
    for _ in range(3000):  # the host reads: everything it sent is taken and answered
        emu.run(1)
        replies += emu.host_read().count(b"\n")
        if emu.pending_to_board == 0:
            break
    assert emu.pending_to_board == 0


def test_sim_url_rejects_unknown_option(sim_port):
    import serial

    with pytest.raises(serial.SerialException, match="unknown option 'sed'"):
        sim_port("sed=1")
    with pytest.raises(serial.SerialException, match="unknown kind"):
        sim_port("fault=bogus")
