"""Plant parameters (hil_sim/params/ed7220c.toml): load, validate, resolve per joint.

A bad file raises ParamsError whose str() is one line: "<file>: <field>: <reason>".
"""

from __future__ import annotations

import math
import pathlib

try:  # Python >= 3.11
    import tomllib
except ModuleNotFoundError:  # Python 3.10: the same parser, packaged as tomli
    import tomli as tomllib
from dataclasses import dataclass, field, fields, replace
from typing import Any
from collections.abc import Mapping

DEFAULT_PARAMS = pathlib.Path(__file__).resolve().parent / "params" / "ed7220c.toml"
SCHEMA_VERSION = 1
ROLES = ("base", "shoulder", "elbow", "wrist_pitch")
MOTOR_KEYS = (
    "resistance_ohm",
    "inductance_h",
    "kt_nm_per_a",
    "rotor_inertia_kg_m2",
    "encoder_counts_per_rev",
    "coulomb_nm",
    "stiction_nm",
    "viscous_nm_s_per_rad",
    "load_coulomb_coeff",
    "load_stiction_coeff",
)
# (key, must be > 0). Everything else must be >= 0.
_POSITIVE = {"resistance_ohm", "inductance_h", "kt_nm_per_a", "rotor_inertia_kg_m2", "encoder_counts_per_rev"}
# Fidelity options: effects of the real hardware the ideal model leaves out. Each defaults to
# 0 = off (the ideal model every figure in docs/emulator.md was made with); FIDELITY_PRESETS
# ["realistic"] holds the values docs/emulator.md gives with their sources.
JOINT_FIDELITY_KEYS = (
    "backlash_counts",
    "encoder_edge_error_counts",
    "encoder_noise_counts",
    "current_noise_a",
    "current_lsb_a",
    "stribeck_speed_cps",
)
FIDELITY_KEYS = JOINT_FIDELITY_KEYS + ("tick_jitter_us",)
# (upper bound, why): values past these are not a fidelity effect any more
FIDELITY_LIMITS = {
    "backlash_counts": (500.0, "counts of play"),
    "encoder_edge_error_counts": (0.45, "counts (an edge may not move past its neighbour)"),
    "encoder_noise_counts": (5.0, "counts"),
    "current_noise_a": (2.0, "A"),
    "current_lsb_a": (0.5, "A"),
    "stribeck_speed_cps": (1e5, "counts/s"),
    "tick_jitter_us": (900.0, "us (below the 1 ms period)"),
}
JOINT_KEYS = MOTOR_KEYS + ("joint_inertia",) + JOINT_FIDELITY_KEYS


@dataclass(frozen=True)
class Fidelity:
    """Fidelity options of one joint (tick_jitter_us is board-wide). 0 = off."""

    backlash_counts: float = 0.0  # total play motor <-> joint, in motor-encoder counts
    encoder_edge_error_counts: float = 0.0  # static edge placement error, +- counts, per motor revolution
    encoder_noise_counts: float = 0.0  # position noise at each read (sigma, counts): edge chatter
    current_noise_a: float = 0.0  # shunt ADC noise (sigma, A)
    current_lsb_a: float = 0.0  # shunt ADC quantum (A); 0 = not quantized
    stribeck_speed_cps: float = 0.0  # Stribeck velocity (counts/s); 0 = friction steps from stiction to Coulomb
    tick_jitter_us: float = 0.0  # control tick latency, uniform 0..this (us)

    def active(self) -> dict:
        return {f.name: getattr(self, f.name) for f in fields(self) if getattr(self, f.name)}


FIDELITY_PRESETS = {
    "ideal": Fidelity(),
    # the "on" values of docs/emulator.md (each with its source there)
    "realistic": Fidelity(
        backlash_counts=8.0,
        encoder_edge_error_counts=0.15,
        encoder_noise_counts=0.02,
        current_noise_a=0.03,
        current_lsb_a=0.0016,
        stribeck_speed_cps=20.0,
        tick_jitter_us=20.0,
    ),
}


class ParamsError(ValueError):
    def __init__(self, path, fieldname: str, reason: str):
        self.path, self.field, self.reason = str(path), fieldname, reason
        super().__init__(f"{path}: {fieldname}: {reason}")


@dataclass(frozen=True)
class JointPlant:
    resistance_ohm: float
    inductance_h: float
    kt_nm_per_a: float
    rotor_inertia_kg_m2: float
    encoder_counts_per_rev: float
    coulomb_nm: float
    stiction_nm: float
    viscous_nm_s_per_rad: float
    load_coulomb_coeff: float
    load_stiction_coeff: float
    joint_inertia: float


@dataclass(frozen=True)
class PlantParams:
    path: pathlib.Path
    gravity_m_s2: float
    bridge_drop_v: float
    arm: Mapping[str, float]
    roles: Mapping[str, str]  # role -> config joint name
    joints: Mapping[str, JointPlant]  # config joint name -> values (defaults filled in)
    hard_stop_margin_counts: float
    switch_hysteresis_counts: float
    start_fraction: float
    substeps: int
    stuck_speed_cps: float
    usb_bytes_per_frame: int
    host_buffer_bytes: int
    bootloader_dwell_s: float
    host_write_buffer_bytes: int = 4096
    fidelity: Fidelity = Fidelity()  # [fidelity]: every joint (+ tick jitter)
    joint_fidelity: Mapping[str, Fidelity] = field(default_factory=dict)  # joint name -> resolved values
    raw: Mapping[str, Any] = field(repr=False, default_factory=dict)

    def joint(self, name: str) -> JointPlant:
        return self.joints[name]

    def fidelity_of(self, name: str) -> Fidelity:
        return self.joint_fidelity.get(name, self.fidelity)

    def with_fidelity(self, spec=None, **values) -> PlantParams:
        """A copy with fidelity options changed. `spec`: a preset name ("ideal",
        "realistic"), a spec string ("realistic,backlash_counts=4,backlash_counts.elbow=0"),
        or a mapping {KEY: value, "KEY.JOINT": value, KEY: {JOINT: value}}; keyword values
        apply after it. A value for every joint replaces that key's per-joint values."""
        given = parse_fidelity_spec(spec) if isinstance(spec, str) else dict(spec or {})
        given.update(values)
        base = self.fidelity
        per_joint = {name: dict(vars(f)) for name, f in self.joint_fidelity.items()}  # resolved values
        if "preset" in given:
            base, per_joint = FIDELITY_PRESETS[given.pop("preset")], {}
        every, single = {}, []  # {KEY: value}, [(KEY, JOINT, value)]
        for key, value in given.items():
            key, _, joint = key.partition(".")
            if key not in FIDELITY_KEYS:
                raise ParamsError(self.path, f"fidelity.{key}", f"unknown option (options: {', '.join(FIDELITY_KEYS)})")
            if joint:
                single.append((key, joint, value))
            elif isinstance(value, Mapping):
                single.extend((key, name, v) for name, v in value.items())
            else:
                every[key] = _fidelity_value(self.path, f"fidelity.{key}", key, value)
        base = replace(base, **every)
        for d in per_joint.values():
            d.update(every)
        for key, joint, value in single:
            if key == "tick_jitter_us":
                raise ParamsError(self.path, "fidelity.tick_jitter_us", "is board-wide, not per joint")
            if joint not in self.joints:
                raise ParamsError(self.path, f"fidelity.{key}.{joint}", "no joint of that name")
            per_joint.setdefault(joint, dict(vars(base)))[key] = _fidelity_value(
                self.path, f"fidelity.{key}.{joint}", key, value
            )
        return replace(self, fidelity=base, joint_fidelity={n: Fidelity(**d) for n, d in per_joint.items()})


def _fidelity_value(path, name: str, key: str, value) -> float:
    hi, unit = FIDELITY_LIMITS[key]
    v = _number(path, {key: value}, "", key, lo=0.0)
    if v > hi:
        raise ParamsError(path, name, f"must be <= {hi:g} {unit}, got {v:g}")
    return v


def parse_fidelity_spec(spec: str) -> dict:
    """ "realistic,backlash_counts=4,backlash_counts.elbow=0" -> {"preset": "realistic",
    "backlash_counts": 4.0, ...}. Raises ValueError naming the bad item."""
    out: dict = {}
    for item in (spec or "").split(","):
        item = item.strip()
        if not item:
            continue
        if "=" not in item:
            if item not in FIDELITY_PRESETS:
                raise ValueError(f"fidelity {item!r}: not a preset ({', '.join(FIDELITY_PRESETS)}) or KEY=VALUE")
            out = {"preset": item}
            continue
        key, _, text = item.partition("=")
        key, _, joint = key.strip().partition(".")
        if key not in FIDELITY_KEYS:
            raise ValueError(f"fidelity {item!r}: unknown option {key!r} (options: {', '.join(FIDELITY_KEYS)})")
        try:
            value = float(text)
        except ValueError:
            raise ValueError(f"fidelity {item!r}: {text!r} is not a number") from None
        out[f"{key}.{joint}" if joint else key] = value
    return out


ARM_KEYS = (
    "upper_arm_mass_kg",
    "upper_arm_com_m",
    "upper_arm_inertia_kg_m2",
    "forearm_mass_kg",
    "forearm_com_m",
    "forearm_inertia_kg_m2",
    "wrist_mass_kg",
    "wrist_com_m",
    "wrist_inertia_kg_m2",
    "base_inertia_kg_m2",
    "payload_kg",
)
_ARM_POSITIVE = {"upper_arm_mass_kg", "forearm_mass_kg", "wrist_mass_kg", "base_inertia_kg_m2"}


def _number(path, table: Mapping[str, Any], where: str, key: str, *, positive=False, lo=None, hi=None) -> float:
    name = f"{where}.{key}" if where else key
    if key not in table:
        raise ParamsError(path, name, "missing")
    v = table[key]
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise ParamsError(path, name, f"expected a number, got {type(v).__name__} {v!r}")
    v = float(v)
    if not math.isfinite(v):
        raise ParamsError(path, name, f"must be finite, got {v}")
    if positive and v <= 0.0:
        raise ParamsError(path, name, f"must be > 0 (non-physical), got {v:g}")
    if lo is not None and v < lo:
        raise ParamsError(path, name, f"must be >= {lo:g} (non-physical), got {v:g}")
    if hi is not None and v > hi:
        raise ParamsError(path, name, f"must be <= {hi:g}, got {v:g}")
    return v


def _table(path, data: Mapping[str, Any], key: str) -> Mapping[str, Any]:
    t = data.get(key)
    if not isinstance(t, dict):
        raise ParamsError(path, key, "missing table" if t is None else "expected a table")
    return t


def load_params(path=DEFAULT_PARAMS, joint_names=None) -> PlantParams:
    """Read and validate a plant parameter file. `joint_names` (from the robot config)
    checks that every joint named in the file exists."""
    path = pathlib.Path(path)
    try:
        with open(path, "rb") as fh:
            data = tomllib.load(fh)
    except FileNotFoundError:
        raise ParamsError(path, "file", "not found") from None
    except tomllib.TOMLDecodeError as exc:
        raise ParamsError(path, "file", f"not valid TOML ({exc})") from None
    except OSError as exc:
        raise ParamsError(path, "file", exc.strerror or str(exc)) from None
    return parse_params(data, path, joint_names)


def parse_params(data: Mapping[str, Any], path="<params>", joint_names=None) -> PlantParams:
    schema = data.get("schema")
    if schema != SCHEMA_VERSION:
        raise ParamsError(path, "schema", f"expected {SCHEMA_VERSION}, got {schema!r}")
    env = _table(path, data, "environment")
    gravity = _number(path, env, "environment", "gravity_m_s2", lo=0.0)
    drive = _table(path, data, "drive")
    drop = _number(path, drive, "drive", "bridge_drop_v", lo=0.0)
    motor = _table(path, data, "motor")
    defaults = {}
    for key in MOTOR_KEYS:
        defaults[key] = _number(
            path, motor, "motor", key, positive=key in _POSITIVE, lo=None if key in _POSITIVE else 0.0
        )
    for key in ("load_coulomb_coeff", "load_stiction_coeff"):
        if defaults[key] > 5.0:
            raise ParamsError(path, f"motor.{key}", f"must be <= 5, got {defaults[key]:g}")
    unknown = set(motor) - set(MOTOR_KEYS)
    if unknown:
        raise ParamsError(path, f"motor.{sorted(unknown)[0]}", "unknown key")

    arm_t = _table(path, data, "arm")
    arm = {}
    for key in ARM_KEYS:
        arm[key] = _number(path, arm_t, "arm", key, positive=key in _ARM_POSITIVE, lo=0.0)
    if arm["payload_kg"] > 10.0:
        raise ParamsError(path, "arm.payload_kg", f"must be <= 10 kg, got {arm['payload_kg']:g}")
    unknown = set(arm_t) - set(ARM_KEYS)
    if unknown:
        raise ParamsError(path, f"arm.{sorted(unknown)[0]}", "unknown key")

    roles_t = _table(path, data, "joints")
    roles = {}
    for role in ROLES:
        v = roles_t.get(role)
        if not isinstance(v, str):
            raise ParamsError(path, f"joints.{role}", "missing (name of the config joint with this role)")
        roles[role] = v
    if len(set(roles.values())) != len(roles):
        raise ParamsError(path, "joints", "each role needs a different joint")
    unknown = set(roles_t) - set(ROLES)
    if unknown:
        raise ParamsError(path, f"joints.{sorted(unknown)[0]}", f"unknown role (roles: {', '.join(ROLES)})")

    per_joint_t = data.get("joint", {})
    if not isinstance(per_joint_t, dict):
        raise ParamsError(path, "joint", "expected tables [joint.<name>]")
    names = list(joint_names) if joint_names is not None else sorted(set(roles.values()) | set(per_joint_t))
    if joint_names is not None:
        for role, name in roles.items():
            if name not in names:
                raise ParamsError(path, f"joints.{role}", f"no joint named {name!r} in the robot config")
        for name in per_joint_t:
            if name not in names:
                raise ParamsError(path, f"joint.{name}", "no joint of that name in the robot config")
    fid_t = data.get("fidelity", {})
    if not isinstance(fid_t, dict):
        raise ParamsError(path, "fidelity", "expected a table")
    unknown = set(fid_t) - set(FIDELITY_KEYS)
    if unknown:
        raise ParamsError(path, f"fidelity.{sorted(unknown)[0]}", f"unknown key (keys: {', '.join(FIDELITY_KEYS)})")
    fidelity = Fidelity(**{k: _fidelity_value(path, f"fidelity.{k}", k, v) for k, v in fid_t.items()})
    joint_fidelity = {}
    joints = {}
    for name in names:
        over = per_joint_t.get(name, {})
        if not isinstance(over, dict):
            raise ParamsError(path, f"joint.{name}", "expected a table")
        unknown = set(over) - set(JOINT_KEYS)
        if unknown:
            raise ParamsError(path, f"joint.{name}.{sorted(unknown)[0]}", "unknown key")
        vals = dict(defaults)
        fid_over = {k: _fidelity_value(path, f"joint.{name}.{k}", k, over[k]) for k in over if k in JOINT_FIDELITY_KEYS}
        if fid_over:
            joint_fidelity[name] = replace(fidelity, **fid_over)
        for key in over:
            if key in JOINT_FIDELITY_KEYS:
                continue
            vals[key] = _number(
                path, over, f"joint.{name}", key, positive=key in _POSITIVE, lo=None if key in _POSITIVE else 0.0
            )
        vals.setdefault("joint_inertia", 0.0)
        if vals["stiction_nm"] < vals["coulomb_nm"]:
            raise ParamsError(
                path,
                f"joint.{name}.stiction_nm",
                f"must be >= coulomb_nm ({vals['coulomb_nm']:g}), got {vals['stiction_nm']:g}",
            )
        if vals["load_stiction_coeff"] < vals["load_coulomb_coeff"]:
            raise ParamsError(path, f"joint.{name}.load_stiction_coeff", "must be >= load_coulomb_coeff")
        joints[name] = JointPlant(**vals)

    travel = _table(path, data, "travel")
    margin = _number(path, travel, "travel", "hard_stop_margin_counts", positive=True)
    hyst = _number(path, travel, "travel", "switch_hysteresis_counts", lo=0.0)
    start = _number(path, travel, "travel", "start_fraction", lo=0.0, hi=1.0)
    integ = _table(path, data, "integration")
    substeps = _number(path, integ, "integration", "substeps", positive=True, hi=64)
    if substeps != int(substeps):
        raise ParamsError(path, "integration.substeps", f"must be an integer, got {substeps:g}")
    stuck = _number(path, integ, "integration", "stuck_speed_cps", positive=True)
    link = _table(path, data, "link")
    usb = _number(path, link, "link", "usb_bytes_per_frame", positive=True, hi=1 << 16)
    hostbuf = _number(path, link, "link", "host_buffer_bytes", positive=True, hi=1 << 24)
    # optional (older parameter files): the host's output buffer towards the board
    hostwrite = _number(
        path, {"host_write_buffer_bytes": 4096, **link}, "link", "host_write_buffer_bytes", positive=True, hi=1 << 24
    )
    boot = _table(path, data, "boot")
    dwell = _number(path, boot, "boot", "bootloader_dwell_s", lo=0.0, hi=60.0)
    return PlantParams(
        path=pathlib.Path(path),
        gravity_m_s2=gravity,
        bridge_drop_v=drop,
        arm=arm,
        roles=roles,
        joints=joints,
        hard_stop_margin_counts=margin,
        switch_hysteresis_counts=hyst,
        start_fraction=start,
        substeps=int(substeps),
        stuck_speed_cps=stuck,
        usb_bytes_per_frame=int(usb),
        host_buffer_bytes=int(hostbuf),
        bootloader_dwell_s=dwell,
        host_write_buffer_bytes=int(hostwrite),
        fidelity=fidelity,
        joint_fidelity=joint_fidelity,
        raw=data,
    )
