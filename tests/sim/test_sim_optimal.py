"""hil_sim.optimal: the public plant-bound API hosts use instead of driving the plant."""

import pytest

from hil_sim.optimal import joint_facts, time_optimal_rest_to_rest
from hil_sim.plant import BRIDGE_BRAKE, BRIDGE_DRIVE, Plant


def park(cfg):
    return {j.name: int(j.homing.park_counts) for j in cfg.joints}


def bang_bang_travel(cfg, params, joint, start, duty, switch_ticks, total_ticks):
    """The experiment by hand (Python loop), as the reference the native runner must match."""
    p = Plant(cfg, params)
    for name, c in start.items():
        p.set_position(name, c)
    for name in cfg.joint_names:
        p.set_manual(name, 0.0, BRIDGE_BRAKE)
    x0 = p.counts(joint)
    p.set_manual(joint, duty, BRIDGE_DRIVE)
    p.run(switch_ticks)
    p.set_manual(joint, -duty, BRIDGE_DRIVE)
    p.run(total_ticks - switch_ticks)
    return p.counts(joint) - x0, p.speed_cps(joint)


def test_sim_time_optimal_is_the_bang_bang_bound(robot_config, plant_params):
    cfg = robot_config
    start = park(cfg)
    for joint, delta in (("shoulder", 400), ("shoulder", -400), ("elbow", 120), ("base", -1000)):
        t = time_optimal_rest_to_rest(cfg, joint, delta, drive_limit=0.8, start=start, params=plant_params)
        ticks = round(t / cfg.board.sample_period_s)
        duty = (1 if delta > 0 else -1) * cfg.joint(joint).drive_polarity * 0.8
        # the switching tick: the first that reaches delta (bisection on the by-hand run)
        reach = lambda k: bang_bang_travel(cfg, plant_params, joint, start, duty, k, ticks)  # noqa: B023  (used in this iteration only)
        lo, hi = 0, ticks
        assert abs(reach(hi)[0]) >= abs(delta), f"{joint} {delta}: no switching tick reaches the target in T*"
        while hi - lo > 1:
            mid = (lo + hi) // 2
            lo, hi = (mid, hi) if abs(reach(mid)[0]) < abs(delta) else (lo, mid)
        moved, speed = reach(hi)
        assert moved * delta > 0
        # stopping one tick earlier is not possible: the joint is still moving one period before T*
        assert reach(hi)[1] == speed
        early = bang_bang_travel(cfg, plant_params, joint, start, duty, hi, ticks - 1)[1]
        assert early * delta > 0
        assert speed * delta <= 0  # at rest (or just reversing) at T*
        # a step may not be faster than travelling at the no-load speed all the way
        assert t >= abs(delta) / joint_facts(cfg, joint, params=plant_params)["no_load_cps"]


def test_sim_time_optimal_follows_the_plant_variant(robot_config, plant_params):
    cfg, start = robot_config, park(robot_config)
    t = lambda **kw: time_optimal_rest_to_rest(
        cfg, "shoulder", 300, drive_limit=0.8, start=start, params=plant_params, **kw
    )
    nominal = t()
    assert time_optimal_rest_to_rest(cfg, "shoulder", 600, drive_limit=0.8, start=start) > nominal
    assert t(supply_v=0.8 * cfg.board.supply_voltage_v) > nominal
    assert t(payload_kg=1.0) > nominal  # lifting more
    assert t(fidelity="backlash_counts=20") >= nominal  # the motor crosses the play first
    assert time_optimal_rest_to_rest(cfg, "shoulder", 0) == 0.0


def test_sim_time_optimal_bad_input(robot_config):
    with pytest.raises(ValueError, match="shoulder: drive_limit"):
        time_optimal_rest_to_rest(robot_config, "shoulder", 100, drive_limit=1.5)
    with pytest.raises(ValueError, match="elbow: 100000 counts not reachable"):
        time_optimal_rest_to_rest(robot_config, "elbow", 100000, max_s=0.5)


def test_sim_joint_facts(robot_config, plant_params):
    f = joint_facts(robot_config, "shoulder", params=plant_params)
    p = Plant(robot_config, plant_params)
    assert f["input_gain_cps2"] == p.input_gain("shoulder")
    assert f["gravity_nm"] == p.gravity_torque("shoulder") > 0
    assert 0 < f["hold_drive"] < 1
    heavy = joint_facts(robot_config, "shoulder", params=plant_params, payload_kg=1.0)
    assert heavy["hold_drive"] > f["hold_drive"]
    sag = joint_facts(robot_config, "shoulder", params=plant_params, supply_v=12.0)
    assert sag["stall_torque_nm"] < f["stall_torque_nm"]
