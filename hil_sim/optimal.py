"""Plant-bound figures for hosts and tools, without driving the plant by hand.

    from hil_sim.optimal import time_optimal_rest_to_rest, joint_facts
    t_star = time_optimal_rest_to_rest(config, "shoulder", 400, drive_limit=0.8)

Both run on a private open-loop instance of the emulator's own plant model (no firmware),
so a host can compare a controller with what the plant allows.
"""

from __future__ import annotations

import ctypes
import math
from collections.abc import Mapping

from .params import PlantParams, load_params
from .plant import BRIDGE_BRAKE, Plant


def _plant(config, params, supply_v, payload_kg, fidelity, start) -> Plant:
    if params is None:
        params = load_params(joint_names=config.joint_names)
    if fidelity:
        params = params.with_fidelity(fidelity)
    plant = Plant(config, params)
    if supply_v is not None:
        plant.inputs.supply_v = float(supply_v)
    if payload_kg is not None:
        plant.inputs.payload_kg = float(payload_kg)
    for name, counts in (start or {}).items():
        plant.set_position(name, counts)
    return plant


def time_optimal_rest_to_rest(
    config,
    joint: str,
    delta: float,
    *,
    drive_limit: float = 1.0,
    start: Mapping[str, float] | None = None,
    params: PlantParams | None = None,
    supply_v: float | None = None,
    payload_kg: float | None = None,
    fidelity=None,
    max_s: float = 10.0,
) -> float:
    """T*: the shortest rest-to-rest time (s) for `delta` counts on `joint` with
    |u| <= drive_limit: bang-bang (full drive, then full reverse until the joint stops), the
    switching tick found by bisection, on the emulated plant with friction, gravity and
    back-EMF; the other joints braked. The firmware's current limiter is not applied, so T*
    is a lower bound for any controller on this plant.

    start: joint positions (config counts) to start from (default: the power-up pose);
    params / supply_v (bridge supply, default the config's) / payload_kg (default the
    params') / fidelity (PlantParams.with_fidelity spec): the plant variant.
    Raises ValueError when `delta` is not reachable within max_s at that drive."""
    if delta == 0:
        return 0.0
    if not 0.0 < drive_limit <= 1.0:
        raise ValueError(f"{joint}: drive_limit must be in (0, 1], got {drive_limit:g}")
    template = _plant(config, params, supply_v, payload_kg, fidelity, start)
    for name in config.joint_names:
        template.set_manual(name, 0.0, BRIDGE_BRAKE)
    j = template.index(joint)
    sign = 1 if delta > 0 else -1
    duty = sign * config.joint(joint).drive_polarity * drive_limit
    limit_ticks = int(max_s / template.dt)
    trial = Plant(template.config, template.params)
    lib, size = template._lib, ctypes.sizeof(template._mem)
    travelled = ctypes.c_double()

    def travel(switch_ticks: int) -> tuple[float, int]:
        ctypes.memmove(trial._mem, template._mem, size)  # a fresh copy of the start state
        ticks = lib.plant_bang_bang(trial.handle, j, duty, sign, switch_ticks, limit_ticks, ctypes.byref(travelled))
        return travelled.value, ticks

    lo, hi = 0, 1
    while travel(hi)[0] < abs(delta):
        lo, hi = hi, hi * 2
        if hi > limit_ticks:
            raise ValueError(f"{joint}: {delta} counts not reachable within {max_s} s at drive {drive_limit:g}")
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if travel(mid)[0] < abs(delta):
            lo = mid
        else:
            hi = mid
    return travel(hi)[1] * template.dt


def joint_facts(
    config,
    joint: str,
    *,
    params: PlantParams | None = None,
    supply_v: float | None = None,
    payload_kg: float | None = None,
    start: Mapping[str, float] | None = None,
) -> dict:
    """What the plant model says about one joint at a pose (default: the power-up pose):
    gear ratio, input gain b (counts/s^2 per unit drive, at rest), gravity torque (N*m at the
    joint), stall torque at full drive (N*m at the joint), the drive whose torque equals
    gravity, the no-load speed at full drive (counts/s) and the hard stops (config counts)."""
    plant = _plant(config, params, supply_v, payload_kg, None, start)
    jp = plant.joint_params(joint)
    mp = plant.params.joint(joint)
    volts = plant.inputs.supply_v - plant.params.bridge_drop_v
    stall_a = max(0.0, volts) / mp.resistance_ohm
    stall_nm = jp.gear_ratio * mp.kt_nm_per_a * stall_a
    gravity = plant.gravity_torque(joint)
    no_load = (
        (mp.kt_nm_per_a * stall_a - mp.coulomb_nm)
        / (mp.kt_nm_per_a**2 / mp.resistance_ohm + mp.viscous_nm_s_per_rad)
        * mp.encoder_counts_per_rev
        / (2 * math.pi)
    )
    return {
        "joint": joint,
        "gear_ratio": jp.gear_ratio,
        "input_gain_cps2": plant.input_gain(joint),
        "gravity_nm": gravity,
        "stall_torque_nm": stall_nm,
        "stall_current_a": stall_a,
        "hold_drive": abs(gravity) / stall_nm if stall_nm else math.inf,
        "no_load_cps": no_load,
        "position_counts": plant.counts(joint),
        "hard_stops": plant.stops(joint),
    }
