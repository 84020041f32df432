"""Plant fidelity options (docs/emulator.md "Fidelity options"): each off by default, each
doing what the real part does when switched on, and reachable from the parameter file, the
sim:// URL, the CLI and the Python API."""

import math
import statistics
import subprocess
import sys

import pytest

from hil_sim.params import FIDELITY_KEYS, FIDELITY_PRESETS, ParamsError, parse_params
from hil_sim.plant import BRIDGE_COAST, Plant


def plant(cfg, params, seed=0, **fid):
    return Plant(cfg, params.with_fidelity(fid) if fid else params, seed=seed)


def test_sim_fidelity_is_off_by_default(plant_params):
    assert plant_params.fidelity == FIDELITY_PRESETS["ideal"]
    assert plant_params.fidelity.active() == {}
    assert set(FIDELITY_PRESETS["realistic"].active()) == set(FIDELITY_KEYS)


def test_sim_backlash_motor_moves_through_the_play_before_the_joint(robot_config, plant_params):
    """Encoder on the motor: reversing, the counter moves by the play while the joint stays."""
    lash = 12.0
    p = plant(robot_config, plant_params, backlash_counts=lash)
    x = p.counts("wrist_roll")
    p.set_manual("wrist_roll", 0.3)
    p.run(300)  # engaged, driving
    forward = math.copysign(1.0, p.counts("wrist_roll") - x)  # count direction of a positive duty
    p.set_manual("wrist_roll", 0.0, BRIDGE_COAST)
    p.run(500)  # coast to rest (the link may overrun the motor)
    joint0, motor0 = p.counts("wrist_roll"), p.motor_counts("wrist_roll")
    assert abs(motor0 - joint0) == pytest.approx(lash / 2, abs=1e-6)  # resting against one side
    across = -math.copysign(1.0, motor0 - joint0)  # towards the other side
    p.set_manual("wrist_roll", 0.15 * across * forward)
    moved_motor_alone = None
    for _ in range(400):
        p.run(1)
        if abs(p.counts("wrist_roll") - joint0) > 0.05:
            moved_motor_alone = abs(p.motor_counts("wrist_roll") - motor0)
            break
    assert moved_motor_alone == pytest.approx(lash, abs=1.5)
    # without backlash the joint and the motor move together from the first tick
    q = plant(robot_config, plant_params)
    q.set_manual("wrist_roll", -0.15)
    q.run(50)
    assert q.counts("wrist_roll") == q.motor_counts("wrist_roll") != q.joint_params("wrist_roll").start_counts


def test_sim_backlash_gravity_joint_settles_on_the_gear(robot_config, plant_params):
    """Unpowered (motor centred in the play at power-up), the shoulder falls freely through
    half the play, hits the gear (the impact pushes the motor on a little, until the gear
    friction stops both) and then stays."""
    lash = 10.0
    p = plant(robot_config, plant_params, backlash_counts=lash)
    start = p.counts("shoulder")
    p.run(500)
    drop = abs(start - p.counts("shoulder"))
    pushed = abs(start - p.motor_counts("shoulder"))
    assert drop == pytest.approx(lash / 2 + pushed, abs=1e-6)
    assert 0.0 < pushed < lash / 2
    settled = p.counts("shoulder")
    p.run(1000)
    assert p.counts("shoulder") == pytest.approx(settled, abs=1e-6)


def test_sim_encoder_edge_error_moves_edges_but_not_by_a_count(robot_config, plant_params):
    p = plant(robot_config, plant_params, seed=3, encoder_edge_error_counts=0.4)
    ideal = plant(robot_config, plant_params, seed=3)
    diffs = set()
    for pl in (p, ideal):
        pl.set_position("base", 7000.5)  # mid-count: both counters start at the same reading
        pl.board_reset()
        pl.set_manual("base", 0.3)
    for _ in range(1000):
        p.run(1)
        ideal.run(1)
        diffs.add(p.encoder("base") - ideal.encoder("base"))
    assert diffs <= {-1, 0, 1} and diffs != {0}
    assert p.encoder("base") == ideal.encoder("base") or abs(p.encoder("base") - ideal.encoder("base")) == 1
    # static: at rest the reading does not chatter
    p.set_manual("base", 0.0, BRIDGE_COAST)
    p.run(300)
    held = p.encoder("base")
    p.run(300)
    assert p.encoder("base") == held


def test_sim_encoder_noise_chatters_at_an_edge(robot_config, plant_params):
    p = plant(robot_config, plant_params, seed=1, encoder_noise_counts=0.2)
    p.set_position("wrist_roll", 3000.02)  # just past an edge
    p.board_reset()
    seen = []
    for _ in range(400):
        p.run(1)
        seen.append(p.encoder("wrist_roll"))
    assert set(seen) == {-1, 0}  # back and forth across the edge
    # the ideal encoder holds still
    q = plant(robot_config, plant_params, seed=1)
    q.set_position("wrist_roll", 3000.02)
    q.board_reset()
    q.run(400)
    assert q.encoder("wrist_roll") == 0


def test_sim_current_adc_noise_and_quantum(robot_config, plant_params):
    sigma, lsb = 0.05, 0.01
    p = plant(robot_config, plant_params, seed=2, current_noise_a=sigma, current_lsb_a=lsb)
    p.inputs.joint[5].jammed = 1  # gripper jammed: a constant stall current
    p.set_manual("gripper", 0.5)
    p.run(5)
    readings = []
    for _ in range(2000):
        p.run(1)
        readings.append(p.sensed.current_a[5])
    true = abs(p.current("gripper"))
    assert statistics.mean(readings) == pytest.approx(true - lsb / 2, abs=0.01)  # floor() quantizer
    assert statistics.pstdev(readings) == pytest.approx(sigma, rel=0.15)
    assert all(abs(r / lsb - round(r / lsb)) < 1e-3 for r in readings)
    q = plant(robot_config, plant_params)
    q.inputs.joint[5].jammed = 1
    q.set_manual("gripper", 0.5)
    q.run(10)
    assert q.sensed.current_a[5] == pytest.approx(abs(q.current("gripper")), rel=1e-6)


def test_sim_stribeck_friction_stops_a_coasting_joint_sooner(robot_config, plant_params):
    def coast(**fid):
        p = plant(robot_config, plant_params, **fid)
        p.set_manual("wrist_roll", 0.2)
        p.run(400)
        p.set_manual("wrist_roll", 0.0, BRIDGE_COAST)
        x0 = p.counts("wrist_roll")
        p.run(1000)
        assert p.speed_cps("wrist_roll") == 0.0
        return p.counts("wrist_roll") - x0

    plain, stribeck = coast(), coast(stribeck_speed_cps=100.0)
    assert 0 < stribeck < plain


def test_sim_tick_jitter_moves_the_sampling_instants(robot_config, plant_params):
    jitter_us = 100.0
    p = plant(robot_config, plant_params, seed=5, tick_jitter_us=jitter_us)
    p.set_manual("base", 0.8)
    delays, steps = [], []
    last = p.counts("base")
    p.run(300)
    for _ in range(500):
        last = p.counts("base")
        p.run(1)
        delays.append(p.time - p.tick * p.dt)
        steps.append(p.counts("base") - last)
    assert 0.0 <= min(delays) and max(delays) <= jitter_us * 1e-6 + 1e-12
    assert max(delays) - min(delays) > 0.5 * jitter_us * 1e-6
    # at a constant speed the travel between two reads now varies with the period length
    assert statistics.pstdev(steps) > 0.01 * statistics.mean(steps)
    q = plant(robot_config, plant_params, seed=5, tick_jitter_us=jitter_us)
    q.set_manual("base", 0.8)
    q.run(800)
    assert q.counts("base") == p.counts("base")  # seeded: the same jitter sequence


def test_sim_fidelity_from_the_parameter_file(robot_config, plant_params):
    raw = {k: (dict(v) if isinstance(v, dict) else v) for k, v in plant_params.raw.items()}
    raw["fidelity"] = {"backlash_counts": 6.0, "tick_jitter_us": 10.0}
    raw["joint"] = {k: dict(v) for k, v in raw.get("joint", {}).items()}
    raw["joint"]["elbow"] = {"backlash_counts": 2.0}
    params = parse_params(raw, "<test>", robot_config.joint_names)
    assert params.fidelity_of("base").backlash_counts == 6.0
    assert params.fidelity_of("elbow").backlash_counts == 2.0
    assert params.fidelity_of("elbow").tick_jitter_us == 10.0
    raw["fidelity"] = {"backlash": 6.0}
    with pytest.raises(ParamsError, match="fidelity.backlash: unknown key"):
        parse_params(raw, "<test>", robot_config.joint_names)
    raw["fidelity"] = {"encoder_edge_error_counts": 0.7}
    with pytest.raises(ParamsError, match="must be <= 0.45"):
        parse_params(raw, "<test>", robot_config.joint_names)


def test_sim_fidelity_on_the_sim_url(sim_port):
    port = sim_port("seed=1&backlash_counts=8&backlash_counts.elbow=0")
    params = port.emulator.params
    assert params.fidelity_of("shoulder").backlash_counts == 8.0
    assert params.fidelity_of("elbow").backlash_counts == 0.0
    port2 = sim_port("seed=1&fidelity=realistic")
    assert port2.emulator.params.fidelity == FIDELITY_PRESETS["realistic"]
    import serial

    with pytest.raises(serial.SerialException, match="not a number"):
        sim_port("backlash_counts=lots")
    with pytest.raises(serial.SerialException, match="unknown option 'blacklash'"):
        sim_port("fidelity=blacklash=3")


def test_sim_fidelity_on_the_cli():
    run = [sys.executable, "-m", "hil_sim.cli", "info", "--json"]
    ok = subprocess.run(
        run + ["--fidelity", "realistic,backlash_counts.base=0"], capture_output=True, text=True, timeout=60
    )
    assert ok.returncode == 0, ok.stderr
    bad = subprocess.run(run + ["--fidelity", "tick_jitter_us=800"], capture_output=True, text=True, timeout=60)
    assert bad.returncode == 2 and "tick_jitter_us" in bad.stderr and "half" in bad.stderr
    assert len(bad.stderr.strip().splitlines()) == 1


def test_sim_realistic_plant_still_homes_and_holds_under_adrc(sim_port):
    """Closed loop with every effect on: the firmware homes and a step ends near the target
    without a fault (how close is the control design's business; the demo reports it)."""
    from sim_test_client import LinkClient

    port = sim_port("seed=2&fidelity=realistic")
    client = LinkClient(port)
    client.hello()
    client.home("wrist_roll", "elbow")
    client.settle(0.5)
    st = client.status()
    for name in ("wrist_roll", "elbow"):
        js = st.joint(name)
        assert js.homed and js.faults == 0, (name, js.fault_names)
    start = st.joint("elbow").position
    client.request("step", elbow=start + 300)
    client.settle(3.0)
    js = client.status().joint("elbow")
    assert js.faults == 0 and abs(js.position - (start + 300)) <= 12
