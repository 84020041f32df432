"""The one Python binding of the native ABIs: the firmware core's SIL library
(firmware/sil/edarm_sil.h) and the emulator's plant library (hil_sim/native/plant.h).

Every ctypes struct here mirrors a C struct; `check_layout` compares each field's name,
offset and size (and the struct's size) with the table the library itself exports
(`edarm_sil_layout`, `plant_layout`, built from offsetof), so a field added, moved or
resized on one side fails loudly at load time instead of corrupting memory.

    lib = load_sil()          # built by `make -C firmware sil`, typed, layout-checked
    sil = lib.edarm_sil_create(0x1234, RESET_POWER_ON)
    lib.edarm_sil_tick(sil, ctypes.byref(Sensors()), ctypes.byref(out := Actuators()))

Used by the emulator (hil_sim.emulator, hil_sim.plant) and the test fixtures
(tests/firmware/conftest.py, tests/host/host_silport.py).
"""

from __future__ import annotations

import ctypes
import pathlib
from ctypes import (
    POINTER,
    c_char_p,
    c_double,
    c_float,
    c_int,
    c_int32,
    c_int64,
    c_size_t,
    c_uint8,
    c_uint16,
    c_uint32,
    c_uint64,
    c_void_p,
)

# The joint limit of protocol/protocol.toml (the C side's EDARM_SIL_MAX_JOINTS is generated from it
# too); the array sizes below are checked against the C layout.
from edarm_protocol import MAX_JOINTS

SIL_ABI_VERSION = 1
RESET_POWER_ON, RESET_WATCHDOG, RESET_SOFTWARE, RESET_USER = 0, 1, 2, 3
BRIDGE_COAST, BRIDGE_DRIVE, BRIDGE_BRAKE = 0, 1, 2


class AbiError(RuntimeError):
    """A native library's struct layout or ABI version differs from this binding (one line)."""


# ------------------------------------------------------------------ firmware/sil/edarm_sil.h


class Sensors(ctypes.Structure):
    """edarm_sensors"""

    _fields_ = [
        ("encoder_count", c_int32 * MAX_JOINTS),
        ("encoder_illegal", c_uint16 * MAX_JOINTS),
        ("current_a", c_float * MAX_JOINTS),
        ("limit_switch", c_uint8 * MAX_JOINTS),
        ("estop_input", c_uint8),
        ("host_connected", c_uint8),
    ]


class Actuators(ctypes.Structure):
    """edarm_actuators"""

    _fields_ = [("duty", c_float * MAX_JOINTS), ("mode", c_uint8 * MAX_JOINTS)]


# ------------------------------------------------------------------ hil_sim/native/plant.h


class JointParams(ctypes.Structure):
    """plant_joint_params"""

    _fields_ = [
        ("role", c_int32),
        ("linear", c_int32),
        ("counts_per_unit", c_double),
        ("unit_at_count0", c_double),
        ("wiring_sign", c_double),
        ("gear_ratio", c_double),
        ("resistance_ohm", c_double),
        ("kt_nm_per_a", c_double),
        ("rotor_inertia", c_double),
        ("coulomb_nm", c_double),
        ("stiction_nm", c_double),
        ("viscous_nm_s", c_double),
        ("load_coulomb", c_double),
        ("load_stiction", c_double),
        ("joint_inertia", c_double),
        ("stop_lo_counts", c_double),
        ("stop_hi_counts", c_double),
        ("switch_counts", c_double),
        ("switch_dir", c_int32),
        ("switch_hysteresis_counts", c_double),
        ("start_counts", c_double),
        ("counts_per_rev", c_double),
        ("backlash", c_double),
        ("edge_error_counts", c_double),
        ("encoder_noise_counts", c_double),
        ("current_noise_a", c_double),
        ("current_lsb_a", c_double),
        ("stribeck_speed", c_double),
    ]


class Params(ctypes.Structure):
    """plant_params"""

    _fields_ = [
        ("njoints", c_int32),
        ("substeps", c_int32),
        ("dt", c_double),
        ("supply_v", c_double),
        ("bridge_drop_v", c_double),
        ("gravity", c_double),
        ("a2", c_double),
        ("a3", c_double),
        ("d5", c_double),
        ("link_mass", c_double * 3),
        ("link_com", c_double * 3),
        ("link_inertia", c_double * 3),
        ("base_inertia", c_double),
        ("stuck_speed_cps", c_double),
        ("tick_jitter_s", c_double),
        ("seed", c_uint64),
        ("joint", JointParams * MAX_JOINTS),
    ]


class JointFaults(ctypes.Structure):
    """plant_joint_faults"""

    _fields_ = [
        ("open_circuit", c_int32),
        ("jammed", c_int32),
        ("encoder_stuck", c_int32),
        ("encoder_reversed", c_int32),
        ("glitch_rate_hz", c_double),
        ("glitch_max_counts", c_int32),
        ("pad_", c_int32),
        ("ext_torque", c_double),
        ("ext_sine_amp", c_double),
        ("ext_sine_hz", c_double),
        ("ext_sine_t0", c_double),
    ]


class Inputs(ctypes.Structure):
    """plant_inputs"""

    _fields_ = [
        ("supply_v", c_double),
        ("payload_kg", c_double),
        ("estop_input", c_int32),
        ("pad_", c_int32),
        ("joint", JointFaults * MAX_JOINTS),
    ]


class State(ctypes.Structure):
    """plant_state"""

    _fields_ = [
        ("t", c_double),
        ("tick", c_uint64),
        ("q", c_double * MAX_JOINTS),
        ("qd", c_double * MAX_JOINTS),
        ("current_a", c_double * MAX_JOINTS),
        ("counts", c_double * MAX_JOINTS),
        ("encoder", c_int32 * MAX_JOINTS),
        ("illegal", c_uint16 * MAX_JOINTS),
        ("limit_switch", c_uint8 * MAX_JOINTS),
        ("mode", c_uint8 * MAX_JOINTS),
        ("duty", c_double * MAX_JOINTS),
        ("raw_last", c_int64 * MAX_JOINTS),
        ("rng", c_uint64),
        ("qm", c_double * MAX_JOINTS),
        ("qmd", c_double * MAX_JOINTS),
        ("noise_rng", c_uint64),
        ("tick_delay_s", c_double),
    ]


class Board(ctypes.Structure):
    """plant_board: the SIL instance and its entry points, called by the native runner."""

    _fields_ = [
        ("sil", c_void_p),
        ("tick", c_void_p),
        ("receive", c_void_p),
        ("transmit", c_void_p),
        ("probe", c_void_p),
    ]


class Link(ctypes.Structure):
    """plant_link: the USB byte pacing between the host buffers and the board."""

    _fields_ = [
        ("rx_buf", c_void_p),
        ("rx_len", c_uint64),
        ("rx_pos", c_uint64),
        ("tx_buf", c_void_p),
        ("tx_cap", c_uint64),
        ("tx_len", c_uint64),
        ("rx_per_tick", c_double),
        ("tx_per_tick", c_double),
        ("rx_credit", c_double),
        ("tx_credit", c_double),
        ("host_connected", c_int32),
        ("stop_byte", c_int32),
        ("stop_len", c_uint64),
        ("tx_discarded", c_uint64),
    ]


class PlantMembers(ctypes.Structure):
    """The members of `plant` Python reaches into (by offset: the rest is private to C)."""

    _fields_ = [("in", Inputs), ("s", State), ("manual", Actuators), ("sensed", Sensors)]


# struct index in the library's layout table -> (C name, binding)
SIL_STRUCTS = {0: ("edarm_sensors", Sensors), 1: ("edarm_actuators", Actuators)}
PLANT_STRUCTS = {
    0: ("plant_params", Params),
    1: ("plant_inputs", Inputs),
    2: ("plant_state", State),
    3: ("plant_link", Link),
    4: ("plant_board", Board),
    5: ("plant", PlantMembers),
    6: ("edarm_sensors", Sensors),
    7: ("edarm_actuators", Actuators),
    8: ("plant_joint_params", JointParams),
    9: ("plant_joint_faults", JointFaults),
}


def _c_layout(fn, which: int) -> list[tuple[str, int, int]]:
    name, off, size = c_char_p(), c_size_t(), c_size_t()
    out, i = [], 0
    while fn(which, i, ctypes.byref(name), ctypes.byref(off), ctypes.byref(size)) == 0:
        out.append((name.value.decode(), off.value, size.value))
        i += 1
    return out


def check_layout(fn, structs: dict, library: str) -> None:
    """Compare every binding struct with the C layout table `fn` (the library's *_layout).
    The `plant` struct is compared by its listed members only (the rest is C-private)."""
    sizes = {name: size for name, _, size in _c_layout(fn, -1)}
    for which, (cname, cls) in structs.items():
        c_fields = _c_layout(fn, which)
        py_fields = [(f[0], getattr(cls, f[0]).offset, getattr(cls, f[0]).size) for f in cls._fields_]
        if cls is PlantMembers:
            c_map = {n: (o, s) for n, o, s in c_fields}
            for n, o, s in py_fields:
                if n not in c_map or c_map[n][1] != s:
                    raise AbiError(f"{library}: {cname}.{n}: C layout {c_map.get(n)}, binding (offset {o}, size {s})")
            continue
        if sizes.get(cname) != ctypes.sizeof(cls):
            raise AbiError(
                f"{library}: sizeof({cname}) is {sizes.get(cname)} B in C, {ctypes.sizeof(cls)} B in the binding"
            )
        if [f[0] for f in c_fields] != [f[0] for f in py_fields]:
            raise AbiError(
                f"{library}: {cname} fields differ: C {[f[0] for f in c_fields]}, binding {[f[0] for f in py_fields]}"
            )
        for (n, co, cs), (_, po, ps) in zip(c_fields, py_fields):
            if (co, cs) != (po, ps):
                raise AbiError(
                    f"{library}: {cname}.{n}: offset {co} size {cs} in C, offset {po} size {ps} in the binding"
                )


def plant_member_offset(lib, member: str) -> int:
    for name, off, _ in _c_layout(lib.plant_layout, 5):
        if name == member:
            return off
    raise AbiError(f"plant library: no member {member!r} in its layout table")


def bind_sil(lib: ctypes.CDLL) -> ctypes.CDLL:
    """Declare the SIL entry points on `lib` and check its ABI version and struct layout."""
    if getattr(lib, "_edarm_bound", False):
        return lib
    lib.edarm_sil_abi_version.restype = c_int
    lib.edarm_sil_create.restype = c_void_p
    lib.edarm_sil_create.argtypes = [c_uint32, c_uint8]
    lib.edarm_sil_destroy.argtypes = [c_void_p]
    lib.edarm_sil_tick.argtypes = [c_void_p, POINTER(Sensors), POINTER(Actuators)]
    lib.edarm_sil_receive.restype = c_size_t
    lib.edarm_sil_receive.argtypes = [c_void_p, c_void_p, c_size_t]
    lib.edarm_sil_transmit.restype = c_size_t
    lib.edarm_sil_transmit.argtypes = [c_void_p, c_void_p, c_size_t]
    lib.edarm_sil_sample_period.restype = c_float
    lib.edarm_sil_config_hash.restype = c_char_p
    lib.edarm_sil_probe.restype = c_int
    lib.edarm_sil_probe.argtypes = [c_void_p, c_int, POINTER(c_float), c_int]
    lib.edarm_sil_layout.restype = c_int
    lib.edarm_sil_layout.argtypes = [c_int, c_int, POINTER(c_char_p), POINTER(c_size_t), POINTER(c_size_t)]
    version = lib.edarm_sil_abi_version()
    if version != SIL_ABI_VERSION:
        raise AbiError(f"firmware SIL ABI version {version}, this binding speaks {SIL_ABI_VERSION}")
    check_layout(lib.edarm_sil_layout, SIL_STRUCTS, "firmware SIL library")
    lib._edarm_bound = True
    return lib


PLANT_ABI = 4


def bind_plant(lib: ctypes.CDLL) -> ctypes.CDLL:
    """Declare the plant library's entry points on `lib` and check its struct layout."""
    if getattr(lib, "_edarm_bound", False):
        return lib
    lib.plant_abi.restype = c_int
    lib.plant_layout.restype = c_int
    lib.plant_layout.argtypes = [c_int, c_int, POINTER(c_char_p), POINTER(c_size_t), POINTER(c_size_t)]
    lib.plant_sizeof.restype = c_size_t
    lib.plant_sizeof.argtypes = [c_int]
    lib.plant_init.argtypes = [c_void_p, POINTER(Params)]
    lib.plant_board_reset.argtypes = [c_void_p]
    lib.plant_input_gain.argtypes = [c_void_p, c_int]
    lib.plant_input_gain.restype = c_double
    lib.plant_gravity_torque.argtypes = [c_void_p, c_int]
    lib.plant_gravity_torque.restype = c_double
    lib.plant_set_position.argtypes = [c_void_p, c_int, c_double]
    lib.plant_run.argtypes = [c_void_p, POINTER(Board), POINTER(Link), c_int64]
    lib.plant_run.restype = c_int64
    lib.plant_log_open.argtypes = [c_void_p, c_char_p, c_char_p]
    lib.plant_log_close.argtypes = [c_void_p]
    lib.plant_bang_bang.argtypes = [c_void_p, c_int, c_double, c_int, c_int64, c_int64, POINTER(c_double)]
    lib.plant_bang_bang.restype = c_int64
    if lib.plant_abi() != PLANT_ABI:
        raise AbiError(f"plant library ABI {lib.plant_abi()}, this binding speaks {PLANT_ABI}")
    check_layout(lib.plant_layout, PLANT_STRUCTS, "plant library")
    lib._edarm_bound = True
    return lib


def load_sil(path: str | pathlib.Path | None = None) -> ctypes.CDLL:
    """The firmware SIL library, typed and checked. path None: `make -C firmware sil` (a
    no-op when up to date) or $EDARM_SIL_LIB; a path: that file, loaded as it is."""
    from .native_build import load_sil_library

    lib = ctypes.CDLL(str(path)) if path is not None else load_sil_library()
    return bind_sil(lib)


def load_plant() -> ctypes.CDLL:
    """The plant library (compiled on first use), typed and checked."""
    from .native_build import load_plant_library

    return bind_plant(load_plant_library())
