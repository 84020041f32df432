"""The physical plant (native, hil_sim/native/plant_*.c) behind a small Python class.

The struct bindings live in hil_sim/sil_abi.py (checked field by field against the C
layout when the library loads).
"""

from __future__ import annotations

import ctypes
import math
from ctypes import c_void_p

from .native_build import NativeBuildError
from .params import PlantParams
from .sil_abi import (  # noqa: F401  (re-exported)
    BRIDGE_BRAKE,
    BRIDGE_COAST,
    BRIDGE_DRIVE,
    MAX_JOINTS,
    AbiError,
    Board,
    Inputs,
    JointParams,
    Link,
    Params,
    State,
    load_plant,
    plant_member_offset,
)
from .sil_abi import Actuators as EdarmActuators
from .sil_abi import Sensors as EdarmSensors

ROLE_CODES = {"base": 1, "shoulder": 2, "elbow": 3, "wrist_pitch": 4}

_lib = None


def _library():
    global _lib
    if _lib is None:
        try:
            _lib = load_plant()
        except AbiError as exc:
            raise NativeBuildError(str(exc)) from None
    return _lib


def build_params(config, params: PlantParams, seed: int = 0) -> Params:
    """Combine the robot config (joints, geometry, board) with the plant parameters."""
    P = Params()
    joints = config.joints
    if len(joints) > MAX_JOINTS:
        raise ValueError(f"{len(joints)} joints in the config; the plant supports {MAX_JOINTS}")
    P.njoints = len(joints)
    P.substeps = params.substeps
    P.dt = config.board.sample_period_s
    P.supply_v = config.board.supply_voltage_v
    P.bridge_drop_v = params.bridge_drop_v
    P.gravity = params.gravity_m_s2
    geo = config.geometry
    P.a2, P.a3, P.d5 = geo.a2_mm / 1000.0, geo.a3_mm / 1000.0, geo.d5_mm / 1000.0
    a = params.arm
    for i, prefix in enumerate(("upper_arm", "forearm", "wrist")):
        P.link_mass[i] = a[f"{prefix}_mass_kg"]
        P.link_com[i] = a[f"{prefix}_com_m"]
        P.link_inertia[i] = a[f"{prefix}_inertia_kg_m2"]
    P.base_inertia = a["base_inertia_kg_m2"]
    P.stuck_speed_cps = params.stuck_speed_cps
    P.seed = seed & 0xFFFFFFFFFFFFFFFF
    role_of = {name: role for role, name in params.roles.items()}
    for j, jc in enumerate(joints):
        jp = P.joint[j]
        mp = params.joint(jc.name)
        linear = jc.unit == "mm"
        per_unit = jc.counts_per_unit  # counts per deg or per mm
        per_si = per_unit * (1000.0 if linear else 180.0 / math.pi)  # counts per m or per rad
        # physical position at config count 0 (rad or m): motion_range is in deg / mm
        phys0 = jc.to_units(0.0)
        phys0 = phys0 / 1000.0 if linear else math.radians(phys0)
        jp.role = ROLE_CODES.get(role_of.get(jc.name, ""), 0)
        jp.linear = int(linear)
        jp.counts_per_unit = per_si
        jp.unit_at_count0 = phys0
        jp.wiring_sign = float(jc.drive_polarity) * math.copysign(1.0, per_si)
        jp.gear_ratio = abs(per_si) * 2.0 * math.pi / mp.encoder_counts_per_rev
        jp.resistance_ohm = mp.resistance_ohm
        jp.kt_nm_per_a = mp.kt_nm_per_a
        jp.rotor_inertia = mp.rotor_inertia_kg_m2
        jp.coulomb_nm = mp.coulomb_nm
        jp.stiction_nm = mp.stiction_nm
        jp.viscous_nm_s = mp.viscous_nm_s_per_rad
        jp.load_coulomb = mp.load_coulomb_coeff
        jp.load_stiction = mp.load_stiction_coeff
        jp.joint_inertia = mp.joint_inertia
        lo, hi = sorted(jc.encoder_range)
        home = jc.homing
        margin = params.hard_stop_margin_counts
        if home.direction < 0:
            jp.switch_dir = -1
            jp.stop_lo_counts = min(lo, home.switch_counts) - margin
            jp.stop_hi_counts = hi + margin
        else:
            jp.switch_dir = 1
            jp.stop_lo_counts = lo - margin
            jp.stop_hi_counts = max(hi, home.switch_counts) + margin
        jp.switch_counts = home.switch_counts
        jp.switch_hysteresis_counts = params.switch_hysteresis_counts
        jp.start_counts = lo + params.start_fraction * (hi - lo)
        fid = params.fidelity_of(jc.name)
        jp.counts_per_rev = mp.encoder_counts_per_rev
        jp.backlash = fid.backlash_counts / abs(per_si)
        jp.edge_error_counts = fid.encoder_edge_error_counts
        jp.encoder_noise_counts = fid.encoder_noise_counts
        jp.current_noise_a = fid.current_noise_a
        jp.current_lsb_a = fid.current_lsb_a
        jp.stribeck_speed = fid.stribeck_speed_cps / abs(per_si)
    P.tick_jitter_s = params.fidelity.tick_jitter_us * 1e-6
    if P.tick_jitter_s >= 0.5 * P.dt:
        from .params import ParamsError

        raise ParamsError(
            params.path,
            "fidelity.tick_jitter_us",
            f"{params.fidelity.tick_jitter_us:g} us must stay below half the {P.dt * 1e6:g} us period",
        )
    return P


class Plant:
    """One plant instance (native memory owned by this object)."""

    def __init__(self, config, params: PlantParams, seed: int = 0):
        lib = _library()
        self._lib = lib
        self.config = config
        self.params = params
        self.names = config.joint_names
        self._params_struct = build_params(config, params, seed)
        self._mem = ctypes.create_string_buffer(lib.plant_sizeof(5))
        self.handle = ctypes.cast(self._mem, c_void_p)
        lib.plant_init(self.handle, ctypes.byref(self._params_struct))
        base = ctypes.addressof(self._mem)
        self.inputs = Inputs.from_address(base + plant_member_offset(lib, "in"))
        self.state = State.from_address(base + plant_member_offset(lib, "s"))
        self.manual = EdarmActuators.from_address(base + plant_member_offset(lib, "manual"))
        self.sensed = EdarmSensors.from_address(
            base + plant_member_offset(lib, "sensed")
        )  # last reading given to the board
        self.inputs.payload_kg = params.arm["payload_kg"]
        self.nominal_supply_v = self._params_struct.supply_v

    # -- queries -------------------------------------------------------------------
    @property
    def dt(self) -> float:
        return self._params_struct.dt

    @property
    def tick(self) -> int:
        return self.state.tick

    @property
    def time(self) -> float:
        return self.state.t

    def index(self, joint) -> int:
        if isinstance(joint, int):
            return joint
        return self.names.index(joint)

    def counts(self, joint) -> float:
        return self.state.counts[self.index(joint)]

    def encoder(self, joint) -> int:
        return self.state.encoder[self.index(joint)]

    def speed_cps(self, joint) -> float:
        j = self.index(joint)
        return self.state.qd[j] * self._params_struct.joint[j].counts_per_unit

    def current(self, joint) -> float:
        return self.state.current_a[self.index(joint)]

    def motor_counts(self, joint) -> float:
        """Motor-side (encoder) position in config counts: the joint position plus the part
        of the backlash the motor is away from the centre of the play."""
        j = self.index(joint)
        jp = self._params_struct.joint[j]
        return (self.state.qm[j] - jp.unit_at_count0) * jp.counts_per_unit

    def limit_switch(self, joint) -> bool:
        return bool(self.state.limit_switch[self.index(joint)])

    def input_gain(self, joint) -> float:
        """b at the current pose, counts/s^2 per unit drive (rest, full supply minus drop)."""
        return self._lib.plant_input_gain(self.handle, self.index(joint))

    def gravity_torque(self, joint) -> float:
        return self._lib.plant_gravity_torque(self.handle, self.index(joint))

    def joint_params(self, joint) -> JointParams:
        return self._params_struct.joint[self.index(joint)]

    def stops(self, joint) -> tuple[float, float]:
        jp = self.joint_params(joint)
        return jp.stop_lo_counts, jp.stop_hi_counts

    # -- commands ------------------------------------------------------------------
    def set_position(self, joint, counts: float) -> None:
        self._lib.plant_set_position(self.handle, self.index(joint), float(counts))

    def board_reset(self) -> None:
        self._lib.plant_board_reset(self.handle)

    def set_manual(self, joint, duty: float, mode: int = BRIDGE_DRIVE) -> None:
        j = self.index(joint)
        self.manual.duty[j] = duty
        self.manual.mode[j] = mode

    def run(self, ticks: int, board: Board | None = None, link: Link | None = None) -> int:
        """Run `ticks` periods. Without a board the manual actuator command applies."""
        b = board if board is not None else Board()
        return self._lib.plant_run(
            self.handle, ctypes.byref(b), ctypes.byref(link) if link is not None else None, int(ticks)
        )

    def log_open(self, path: str, header: str) -> None:
        if self._lib.plant_log_open(self.handle, str(path).encode(), header.encode()) != 0:
            raise OSError(f"cannot open log file {path}")

    def log_close(self) -> None:
        self._lib.plant_log_close(self.handle)

    def __del__(self):
        try:
            self._lib.plant_log_close(self.handle)
        except Exception:
            pass
