"""Each injectable fault, and the supervisor reaction docs/firmware.md documents for it
(fault code, detection bound, safe state), observed through the serial protocol. The
bridge state is read from the plant (the emulator's own view of the bridge pins)."""

import pytest

import edarm_protocol as P
from hil_sim.plant import BRIDGE_BRAKE, BRIDGE_COAST, BRIDGE_DRIVE
from sim_test_client import LinkClient


def homed(sim_port, joint, query="seed=2"):
    port = sim_port(query)
    client = LinkClient(port)
    client.hello()
    client.home(joint)
    client.settle(0.5)
    return port, client, port.emulator


def wait_fault(client, joint, timeout=3.0):
    """(fault line, seconds from now until it arrived)."""
    t0 = client.clock()
    line = client.wait_async(lambda l: isinstance(l, P.Fault) and l.scope == joint, timeout)
    assert line is not None, f"no fault line for {joint} within {timeout} s"
    return line, client.clock() - t0


def bridge_mode(emu, joint):
    return emu.plant.state.mode[emu.names.index(joint)]


SAFE_STATE = {"OVERCURRENT": BRIDGE_COAST}  # every other joint fault brakes (docs/firmware.md) ...


def held_or_braked(emu, joint):
    """... except on a gravity axis (fault_hold_drive > 0), where STALL / FOLLOWING / LIMIT /
    HOMING faults hold position on a bounded drive so the arm does not fall."""
    return BRIDGE_DRIVE if emu.config.joint(joint).supervisor.fault_hold_drive > 0 else BRIDGE_BRAKE


def overload_fault(emu, joint):
    """A motor stalled at full drive: OVERCURRENT, unless the firmware's current limit keeps
    the current under overcurrent_a, in which case the stall detector catches it."""
    sup = emu.config.joint(joint).supervisor
    limit = getattr(sup, "current_limit_a", None)
    return "STALL" if limit is not None and limit < sup.overcurrent_a else "OVERCURRENT"


def start_motion(client, joint, command, delta):
    pos = client.status().joint(joint).position
    reply = client.request(command, **{joint: pos + delta})
    assert isinstance(reply, P.Ok), reply
    return pos


def test_sim_fault_encoder_stuck_during_move_is_following_error(sim_port):
    port, client, emu = homed(sim_port, "shoulder")
    sup = emu.config.joint("shoulder").supervisor
    start_motion(client, "shoulder", "move", 1500)
    emu.inject("encoder_stuck:shoulder")
    line, dt = wait_fault(client, "shoulder")
    # The reference runs away from a frozen count (FOLLOWING), unless the stall detector (drive
    # up, no motion, far from the reference) sees it first: on a slow profile it does.
    assert line.name in ("FOLLOWING", "STALL")
    speed = emu.config.joint("shoulder").motion.max_speed_cps
    assert dt < min(sup.following_error_counts / speed, (sup.stall_ms + 100) / 1000) + 0.3
    js = client.status().joint("shoulder")
    assert line.name in js.fault_names
    assert bridge_mode(emu, "shoulder") == held_or_braked(emu, "shoulder")
    reply = client.request("move", shoulder=js.position + 10)
    assert isinstance(reply, P.Err) and reply.code == "E_FAULT"


def test_sim_fault_encoder_stuck_during_step_is_stall(sim_port):
    port, client, emu = homed(sim_port, "elbow")
    sup = emu.config.joint("elbow").supervisor
    emu.inject("encoder_stuck:elbow")
    start_motion(client, "elbow", "step", 600)
    line, dt = wait_fault(client, "elbow")
    assert line.name == "STALL"
    assert sup.stall_ms / 1000 - 1e-9 <= dt <= (sup.stall_ms + 100) / 1000 + 0.05  # 1e-9: float time stamps
    assert bridge_mode(emu, "elbow") == held_or_braked(emu, "elbow")


def test_sim_fault_encoder_glitch_is_encoder_fault_and_unhomes(sim_port):
    port, client, emu = homed(sim_port, "wrist_pitch")
    emu.inject("encoder_glitch:wrist_pitch,rate=1000,counts=1")  # a burst every period
    line, dt = wait_fault(client, "wrist_pitch")
    assert line.name == "ENCODER"
    assert dt <= 0.01  # "the same tick" + the link
    js = client.status().joint("wrist_pitch")
    assert not js.homed
    assert bridge_mode(emu, "wrist_pitch") == BRIDGE_BRAKE


def test_sim_fault_encoder_reversed_during_move_is_following_error(sim_port):
    port, client, emu = homed(sim_port, "base")
    emu.inject("encoder_reversed:base")
    start_motion(client, "base", "move", 3000)
    line, dt = wait_fault(client, "base")
    assert line.name == "FOLLOWING"
    assert dt < 1.0
    assert bridge_mode(emu, "base") == BRIDGE_BRAKE


def test_sim_fault_encoder_reversed_during_step_is_a_runaway_encoder_fault(sim_port):
    """A raw step has no following check; the supervisor's runaway check (counts moving against
    a strong drive) latches ENCODER before the joint reaches its hard stop."""
    port, client, emu = homed(sim_port, "shoulder")
    emu.inject("encoder_reversed:shoulder")
    start_motion(client, "shoulder", "step", 800)
    line, dt = wait_fault(client, "shoulder", timeout=5.0)
    assert line.name == "ENCODER"
    assert dt < 0.5
    lo, hi = emu.plant.stops("shoulder")
    assert lo < emu.plant.counts("shoulder") < hi
    assert bridge_mode(emu, "shoulder") == BRIDGE_BRAKE


def test_sim_fault_open_circuit_is_stall(sim_port):
    port, client, emu = homed(sim_port, "wrist_roll")
    emu.inject("open_circuit:wrist_roll")
    start_motion(client, "wrist_roll", "step", 800)
    line, dt = wait_fault(client, "wrist_roll")
    assert line.name == "STALL"
    assert dt <= 0.45
    assert emu.plant.current("wrist_roll") == 0.0
    assert "STALL" in client.status().joint("wrist_roll").fault_names


def test_sim_fault_jam_is_an_overload_fault(sim_port):
    port, client, emu = homed(sim_port, "gripper")
    sup = emu.config.joint("gripper").supervisor
    emu.inject("jam:gripper")
    start_motion(client, "gripper", "step", 600)
    line, dt = wait_fault(client, "gripper")
    # full drive into a jammed joint draws the stall current (> overcurrent_a, < peak)
    assert line.name == overload_fault(emu, "gripper")
    bound = sup.overcurrent_ms if line.name == "OVERCURRENT" else sup.stall_ms + 100
    assert dt <= bound / 1000 + 0.05
    assert bridge_mode(emu, "gripper") == SAFE_STATE.get(line.name, BRIDGE_BRAKE)


def test_sim_fault_torque_step_rejected_by_adrc(sim_port):
    port, client, emu = homed(sim_port, "shoulder")
    hold = client.status().joint("shoulder").position
    emu.inject("torque_step:shoulder,nm=6")
    client.settle(3.0)
    js = client.status().joint("shoulder")
    assert js.faults == 0
    assert abs(js.position - hold) <= 1  # the observer's z3 takes the disturbance


def test_sim_fault_large_torque_step_latches_a_fault(sim_port):
    port, client, emu = homed(sim_port, "base")
    emu.inject("torque_step:base,nm=400")  # beyond what the motor can hold: back-driven
    line, dt = wait_fault(client, "base")
    assert line.name in ("OVERCURRENT", "STALL")
    assert bridge_mode(emu, "base") == SAFE_STATE.get(line.name, BRIDGE_BRAKE)


def sine_error(sim_port, controller):
    port, client, emu = homed(sim_port, "elbow", query="seed=3")
    client.request("ctl", "elbow", controller)
    client.settle(0.5)
    hold = client.status().joint("elbow").position
    emu.inject("torque_sine:elbow,nm=8,hz=1")
    worst = 0
    for _ in range(40):
        client.settle(0.05)
        worst = max(worst, abs(client.status().joint("elbow").position - hold))
    assert client.status().joint("elbow").faults == 0
    return worst


def test_sim_fault_torque_sine_adrc_beats_pd(sim_port):
    adrc, pd = sine_error(sim_port, "adrc"), sine_error(sim_port, "pd")
    assert adrc < pd
    assert adrc <= 30


def payload_step(sim_port, kg):
    port, client, emu = homed(sim_port, "shoulder")
    g0 = emu.plant.gravity_torque("shoulder")
    emu.inject(f"payload,kg={kg}")
    client.settle(1.0)
    assert emu.plant.gravity_torque("shoulder") > g0
    pos = client.status().joint("shoulder").position
    client.request("step", shoulder=pos + 300)
    client.settle(3.0)
    js = client.status().joint("shoulder")
    return js, js.position - (pos + 300)


def test_sim_fault_payload_raises_gravity_adrc_still_settles(sim_port):
    js, err = payload_step(sim_port, 0.5)
    assert js.faults == 0 and abs(err) <= 1


def test_sim_fault_full_payload_near_horizontal_holds(sim_port):
    js, err = payload_step(sim_port, 1.0)
    assert js.faults == 0 and abs(err) <= 1


def test_sim_fault_supply_sag_during_move_is_following_error(sim_port):
    port, client, emu = homed(sim_port, "base")
    start_motion(client, "base", "move", 4000)
    emu.inject("supply_sag,v=6")
    line, dt = wait_fault(client, "base")
    assert line.name == "FOLLOWING"
    assert bridge_mode(emu, "base") == BRIDGE_BRAKE


def test_sim_fault_serial_corruption_is_detected_not_applied(sim_port):
    port = sim_port("seed=4&fault=serial_corrupt,rate=0.02,dir=rx")
    client = LinkClient(port)
    port.readline()
    refused = 0
    for _ in range(60):
        try:
            reply = client.request("status", timeout=0.1)
            refused += isinstance(reply, P.Err)
        except TimeoutError:
            refused += 1
    port.emulator.clear_faults()
    client.hello()  # resynchronise the sequence numbers
    status = client.status()
    assert refused > 0
    assert status.link["crc"] + status.link["seqe"] > 0  # the board saw and counted it


def test_sim_fault_serial_corruption_board_to_host_fails_crc(sim_port):
    port = sim_port("seed=4&fault=serial_corrupt,rate=0.01,dir=tx")
    client = LinkClient(port)
    for _ in range(20):
        try:
            client.request("status", timeout=0.1)
        except TimeoutError:
            pass
    assert any(isinstance(l, P.Corrupt) for l in client.lines)


def test_sim_fault_serial_drop_loses_bytes(sim_port):
    port = sim_port("seed=4&fault=serial_drop,rate=0.02,dir=rx")
    client = LinkClient(port)
    port.readline()
    lost = 0
    for _ in range(60):
        try:
            reply = client.request("status", timeout=0.1)
            lost += isinstance(reply, P.Err)
        except TimeoutError:
            lost += 1
    assert lost > 0


def test_sim_fault_port_close_mid_move_trips_host_watchdog(sim_port):
    port, client, emu = homed(sim_port, "base")
    timeout_s = emu.config.board.host_timeout_ms / 1000
    start = start_motion(client, "base", "move", 6000)
    emu.inject(f"port_close,for={timeout_s + 1.0}")
    port.sleep(timeout_s + 1.5)  # the host is gone: no frames, and the board cannot write
    hello = client.wait_async(lambda l: isinstance(l, P.Hello), 1.0)
    assert hello is not None  # the port is back: a spontaneous hello
    ev = client.wait_async(lambda l: isinstance(l, P.Event) and l.name == "watchdog", 1.0)
    assert ev is not None and ev.args == ("hold",)
    js = client.status().joint("base")
    assert not js.moving
    assert js.position - start < 6000 - 1000  # stopped well short of the target
    assert js.faults == 0


def test_sim_fault_estop_button_brakes_everything(sim_port):
    port, client, emu = homed(sim_port, "elbow")
    start_motion(client, "elbow", "move", 1000)
    emu.inject("estop_button,for=1.0")
    line = client.wait_async(lambda l: isinstance(l, P.Fault) and l.scope == "board", 1.0)
    assert line is not None and line.name == "ESTOP"
    assert all(m == BRIDGE_BRAKE for m in emu.plant.state.mode[: len(emu.names)])
    reply = client.request("clear")
    assert isinstance(reply, P.Err) and reply.code == "E_ESTOP"  # still pressed
    client.settle(1.2)
    assert isinstance(client.request("clear"), P.Ok)


def test_sim_fault_scheduled_from_url_at_start_time(sim_port):
    port = sim_port("seed=5&fault=encoder_stuck:base@0.5,for=0.25")
    emu = port.emulator
    emu.run(400)
    assert not emu.active_faults
    emu.run(200)
    assert [f.kind for f in emu.active_faults] == ["encoder_stuck"]
    emu.run(200)
    assert not emu.active_faults
    assert [text for _, text in emu.event_log][-2:] == [
        "fault on: encoder_stuck:base@0.5,for=0.25",
        "fault off: encoder_stuck:base@0.5,for=0.25",
    ]


# ---------------------------------------------------------------- rated payload: holds, pick-up, homing
# The arm near horizontal (park poses) with the rated 1 kg: gravity on the shoulder and elbow
# exceeds what the gear's friction holds with the motor shorted, so these only pass when the
# controller keeps the load compensated at rest and the supervisor tells a hold from a stall.


def trace(client, joint, seconds, every=0.05):
    out = []
    for _ in range(int(round(seconds / every))):
        client.settle(every)
        js = client.status().joint(joint)
        out.append((js.position, js.reference, js.faults))
    return out


@pytest.mark.parametrize("joint", ["shoulder", "elbow"])
def test_sim_fault_full_payload_hold_stays_within_a_count_no_stall(sim_port, joint):
    port, client, emu = homed(sim_port, joint)
    emu.inject("payload,kg=1.0")
    rows = trace(client, joint, 3.0)
    assert all(f == 0 for _, _, f in rows)
    assert max(abs(p - r) for p, r, _ in rows[10:]) <= 1  # after the pick-up transient
    assert bridge_mode(emu, joint) != BRIDGE_BRAKE


@pytest.mark.parametrize("delta", [300, -300, 20, -20, 5, -5])
def test_sim_fault_full_payload_steps_settle_within_a_count(sim_port, delta):
    port, client, emu = homed(sim_port, "shoulder")
    emu.inject("payload,kg=1.0")
    client.settle(1.0)
    pos = client.status().joint("shoulder").reference
    client.request("step", shoulder=pos + delta)
    client.settle(2.0)
    js = client.status().joint("shoulder")
    assert js.faults == 0 and abs(js.position - (pos + delta)) <= 1


def test_sim_fault_payload_picked_up_during_hold_is_rejected(sim_port):
    """1 kg appears at the gripper while the elbow holds: back within a count, no fault."""
    port, client, emu = homed(sim_port, "elbow")
    hold = client.status().joint("elbow").reference
    emu.inject("payload,kg=1.0")
    rows = trace(client, "elbow", 2.0, every=0.02)
    assert all(f == 0 for _, _, f in rows)
    assert max(abs(p - hold) for p, _, _ in rows) <= 3
    assert all(abs(p - hold) <= 1 for p, _, _ in rows[15:])  # within +-1 count after 0.3 s


def test_sim_fault_push_at_horizontal_is_held(sim_port):
    """A -8 N*m push on the shoulder near horizontal with 1 kg held: no STALL, back on target."""
    port, client, emu = homed(sim_port, "shoulder")
    emu.inject("payload,kg=1.0")
    client.settle(1.0)
    hold = client.status().joint("shoulder").reference
    emu.inject("torque_step:shoulder,nm=-8")
    rows = trace(client, "shoulder", 2.0, every=0.02)
    assert all(f == 0 for _, _, f in rows)
    assert abs(rows[-1][0] - hold) <= 1


def test_sim_fault_homing_at_power_up_with_full_payload(sim_port):
    port = sim_port("seed=2&fault=payload,kg=1.0")
    client = LinkClient(port)
    client.hello()
    client.home("base", "shoulder", "elbow", "wrist_pitch")
    client.settle(0.5)
    st = client.status()
    for name in ("base", "shoulder", "elbow", "wrist_pitch"):
        js = st.joint(name)
        assert js.homed and js.faults == 0, (name, js)


def test_sim_fault_gravity_axis_fault_holds_instead_of_falling(sim_port):
    """A FOLLOWING fault on the loaded shoulder (an impossible profile on a jammed joint
    released at once) holds the arm where it was; it does not sink on a shorted motor."""
    port, client, emu = homed(sim_port, "shoulder")
    emu.inject("payload,kg=1.0")
    client.settle(1.0)
    emu.inject("jam:shoulder,for=1.2")
    start_motion(client, "shoulder", "step", 400)
    line, _ = wait_fault(client, "shoulder", timeout=3.0)
    assert line.name == "STALL"
    client.settle(1.5)  # the jam is gone: gravity pulls, the hold holds
    where = client.status().joint("shoulder").position
    client.settle(2.0)
    js = client.status().joint("shoulder")
    assert "STALL" in js.fault_names
    assert bridge_mode(emu, "shoulder") == held_or_braked(emu, "shoulder")
    assert abs(js.position - where) <= 3


def test_end_fault_ends_one_injected_fault_now(sim_port):
    """The public way to end an injected fault before its duration (the control bench's
    disturbances use it): the named fault goes, the others stay, ending it twice is a no-op."""
    port = sim_port("seed=2")
    client = LinkClient(port)
    emu = port.emulator
    push = emu.inject("torque_step:elbow,nm=-1.0")
    stuck = emu.inject("encoder_stuck:base")
    client.settle(0.01)  # injected faults start on the next tick
    assert push in emu.active_faults and stuck in emu.active_faults
    emu.end_fault(push)
    assert push not in emu.active_faults and stuck in emu.active_faults
    emu.end_fault(push)
    assert emu.active_faults == [stuck]
