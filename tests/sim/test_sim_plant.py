"""The plant alone (no firmware): calibration targets, physics and sensor faults."""

import pytest

from hil_sim.params import parse_params
from hil_sim.plant import BRIDGE_BRAKE, BRIDGE_COAST, Plant


def make(cfg, params, seed=0):
    return Plant(cfg, params, seed=seed)


def start_of(p, joint):
    """The power-up position (config counts): the parameter file's start_fraction of the range."""
    return p.joint_params(joint).start_counts


def with_params(params, **changes):
    """A copy of the plant parameters with [motor]/[arm] values replaced (via the raw TOML)."""
    raw = {k: (dict(v) if isinstance(v, dict) else v) for k, v in params.raw.items()}
    for key, value in changes.items():
        table, name = key.split("__")
        raw[table] = dict(raw[table])
        raw[table][name] = value
    raw["joint"] = {k: dict(v) for k, v in params.raw.get("joint", {}).items()}
    return parse_params(raw, "<test>", list(params.joints))


def test_sim_plant_no_load_speed_in_range(robot_config, plant_params):
    for name in robot_config.joint_names:
        p = make(robot_config, plant_params)
        p.set_manual(name, 1.0)
        p.run(400)
        speed = p.speed_cps(name)
        assert 1000 <= speed <= 2000, (name, speed)


def test_sim_plant_input_gain_near_config_b0(robot_config, plant_params):
    p = make(robot_config, plant_params)
    for jc in robot_config.joints:
        b = p.input_gain(jc.name)
        assert 0.6 * jc.adrc.b0 <= b <= 1.4 * jc.adrc.b0, (jc.name, b)


def test_sim_plant_measured_acceleration_matches_input_gain(robot_config, plant_params):
    """a(1.0) - a(0.6) from rest cancels gravity and friction: it is 0.4 b."""
    for name in robot_config.joint_names:
        accel = []
        for duty in (1.0, 0.6):
            p = make(robot_config, plant_params)
            b = p.input_gain(name)
            p.set_manual(name, duty)
            p.run(1)
            accel.append(p.speed_cps(name) / p.dt)
        measured = (accel[0] - accel[1]) / 0.4
        assert measured == pytest.approx(b, rel=0.05), name  # coupling: neighbours may slip


def test_sim_plant_holds_against_gravity_unpowered(robot_config, plant_params):
    p = make(robot_config, plant_params)
    start = [p.counts(n) for n in robot_config.joint_names]
    p.run(2000)
    assert [p.counts(n) for n in robot_config.joint_names] == pytest.approx(start, abs=1e-6)


def test_sim_plant_gravity_needs_visible_drive_on_shoulder(robot_config, plant_params):
    """The least drive that lifts the shoulder is much larger than the one that lowers it."""

    def breakaway(sign):
        for step in range(1, 101):
            p = make(robot_config, plant_params)
            p.set_manual("shoulder", sign * step / 100)
            p.run(50)
            if abs(p.counts("shoulder") - start_of(p, "shoulder")) > 1.0:
                return step / 100
        return 1.0

    up, down = breakaway(+1), breakaway(-1)
    assert up >= 0.15, up
    assert up > 2 * down, (up, down)


def test_sim_plant_hard_stop_and_limit_switch(robot_config, plant_params):
    p = make(robot_config, plant_params)
    jc = robot_config.joint("elbow")
    lo, hi = p.stops("elbow")
    p.set_manual("elbow", -1.0)
    closed_at = None
    for _ in range(4000):
        p.run(1)
        if closed_at is None and p.limit_switch("elbow"):
            closed_at = p.counts("elbow")
    assert closed_at == pytest.approx(jc.homing.switch_counts, abs=3)
    assert p.counts("elbow") == pytest.approx(lo)
    assert p.speed_cps("elbow") == 0.0
    assert abs(p.current("elbow")) > 2.0  # stalled against the stop: near stall current
    p.set_manual("elbow", 1.0)
    p.run(4000)
    assert p.counts("elbow") == pytest.approx(hi)
    assert not p.limit_switch("elbow")


def test_sim_plant_encoder_counts_motor_shaft_from_zero(robot_config, plant_params):
    p = make(robot_config, plant_params)
    assert p.encoder("base") == 0
    p.set_manual("base", 0.5)
    p.run(300)
    moved = p.counts("base") - start_of(p, "base")
    assert moved > 100
    # the counter was read at the start of the last period: one period of motion behind
    assert abs(p.encoder("base") - moved) <= 1.0 + p.speed_cps("base") * p.dt
    p.board_reset()
    assert p.encoder("base") == 0


def test_sim_plant_brake_stops_faster_than_coast(robot_config, plant_params):
    def coast_distance(mode):
        p = make(robot_config, plant_params)
        p.set_manual("wrist_roll", 1.0)
        p.run(300)
        start = p.counts("wrist_roll")
        p.set_manual("wrist_roll", 0.0, mode)
        p.run(500)
        return p.counts("wrist_roll") - start

    assert coast_distance(BRIDGE_BRAKE) < 0.5 * coast_distance(BRIDGE_COAST)


def test_sim_plant_joints_are_coupled(robot_config, plant_params):
    """Without friction, driving the elbow alone swings the unpowered shoulder (reaction)."""
    frictionless = with_params(
        plant_params,
        motor__coulomb_nm=0.0,
        motor__stiction_nm=0.0,
        motor__load_coulomb_coeff=0.0,
        motor__load_stiction_coeff=0.0,
        environment__gravity_m_s2=0.0,
    )
    p = make(robot_config, frictionless)
    p.set_manual("shoulder", 0.0, BRIDGE_COAST)
    p.set_manual("elbow", 1.0)
    p.run(200)
    assert abs(p.counts("shoulder") - start_of(p, "shoulder")) > 2.0
    # and the base inertia depends on the arm pose
    q = make(robot_config, plant_params)
    b_mid = q.input_gain("base")
    q.set_position("shoulder", 0)  # arm lowered towards horizontal: larger base inertia
    assert q.input_gain("base") < b_mid


def test_sim_plant_deterministic_for_a_seed(robot_config, plant_params):
    def run(seed):
        p = make(robot_config, plant_params, seed)
        p.inputs.joint[0].glitch_rate_hz = 50.0
        p.set_manual("base", 0.7)
        p.run(1000)
        return p.encoder("base"), p.counts("base")

    assert run(5) == run(5)
    assert run(5)[0] != run(6)[0]


def test_sim_plant_encoder_faults(robot_config, plant_params):
    p = make(robot_config, plant_params)
    p.set_manual("base", 0.6)
    p.run(100)
    p.inputs.joint[0].encoder_stuck = 1
    frozen = p.encoder("base")
    p.run(100)
    assert p.encoder("base") == frozen
    p.inputs.joint[0].encoder_stuck = 0
    p.inputs.joint[0].encoder_reversed = 1
    p.run(100)
    assert p.encoder("base") < frozen - 50


def test_sim_plant_open_circuit_and_jam(robot_config, plant_params):
    p = make(robot_config, plant_params)
    p.inputs.joint[4].open_circuit = 1
    p.set_manual("wrist_roll", 1.0)
    p.run(200)
    assert p.counts("wrist_roll") == start_of(p, "wrist_roll") and p.current("wrist_roll") == 0.0
    p.inputs.joint[5].jammed = 1
    p.set_manual("gripper", 1.0)
    p.run(200)
    assert p.counts("gripper") == start_of(p, "gripper") and p.current("gripper") > 2.0


def test_sim_plant_payload_and_supply_sag(robot_config, plant_params):
    p = make(robot_config, plant_params)
    g0 = p.gravity_torque("shoulder")
    p.inputs.payload_kg = 1.0
    assert p.gravity_torque("shoulder") > g0 + 3.0
    p.set_manual("wrist_roll", 1.0)
    p.run(400)
    fast = p.speed_cps("wrist_roll")
    p.inputs.supply_v = 12.0
    p.run(400)
    assert p.speed_cps("wrist_roll") < 0.6 * fast


def test_sim_plant_external_torque_backdrives(robot_config, plant_params):
    p = make(robot_config, plant_params)
    p.inputs.joint[0].ext_torque = 20.0  # N·m on the base, beyond the gear's breakaway
    p.run(500)
    assert p.counts("base") > start_of(p, "base") + 10.0


def test_sim_plant_source_is_warning_free_c99(tmp_path):
    import shutil
    import subprocess

    from hil_sim.native_build import PLANT_SOURCES, SIL_HEADER_DIR

    cc = shutil.which("cc")
    if cc is None:
        pytest.skip("needs a C compiler: install gcc")
    for source in PLANT_SOURCES:
        out = tmp_path / (source.stem + ".o")
        proc = subprocess.run(
            [
                cc,
                "-std=c99",
                "-pedantic",
                "-Wall",
                "-Wextra",
                "-Werror",
                "-O2",
                "-fPIC",
                "-c",
                f"-I{SIL_HEADER_DIR}",
                str(source),
                "-o",
                str(out),
            ],
            capture_output=True,
            text=True,
        )
        assert proc.returncode == 0, (source.name, proc.stderr)
