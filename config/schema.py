"""The robot description (config/ed7220c.toml): load, validate, expose as frozen dataclasses.

One parser for every consumer (codegen, emulator, host). Field names are the TOML names;
docs/config.md documents each one. A bad file raises ConfigError whose str() is one line:
"<file>: <field path>: <reason>". Soft problems (legal but doubtful designs) are collected
in Config.warnings instead.

The config hash is sha256 over a canonical JSON dump of the validated TOML values (sorted
keys, ints as ints, floats as floats in shortest round-trip form), first 8 hex digits:
comments, whitespace and spelling of numbers (150.0 vs 1.5e2) do not change it.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import pathlib
import re
from dataclasses import dataclass
from typing import Any
from collections.abc import Callable, Mapping

try:  # Python >= 3.11
    import tomllib as _toml
except ModuleNotFoundError:  # pragma: no cover - Python 3.10
    import tomli as _toml  # type: ignore[no-redef]

import numpy as np

from .board_limits import MAX_JOINTS  # generated from protocol/protocol.toml (make protocol)

# The default robot description lives beside this module (package data in a wheel).
DEFAULT_CONFIG = pathlib.Path(__file__).resolve().parent / "ed7220c.toml"

SCHEMA_VERSION = 1

UNITS = ("deg", "mm")
CONTROLLERS = ("adrc", "pd", "off")
METHODS = ("tustin", "zoh_current")

# Soft-warning thresholds: ω0·T above this loses the discrete/continuous match
# (Betaflight's ADRC caps it here too); ω0/ωc below this lets the observer lag the loop.
WARN_OMEGA_O_T = 0.5
WARN_OMEGA_RATIO = 3.0


class ConfigError(ValueError):
    """A config file that cannot be used. str() = "<file>: <field>: <reason>"."""

    def __init__(self, path, field: str, reason: str):
        self.path = str(path)
        self.field = field
        self.reason = reason
        super().__init__(f"{self.path}: {field}: {reason}")


# --------------------------------------------------------------------------- dataclasses


@dataclass(frozen=True)
class BoardConfig:
    sample_period_s: float
    supply_voltage_v: float
    pwm_frequency_hz: int
    shunt_ohms: float
    host_timeout_ms: int
    telemetry_max_hz: int
    setpoint_queue_depth: int
    # Equal 1-tick samples before a limit switch or e-stop change counts (optional, default 3).
    input_debounce_samples: int = 3

    @property
    def sample_rate_hz(self) -> int:
        return int(round(1.0 / self.sample_period_s))


@dataclass(frozen=True)
class GeometryConfig:
    d1_mm: float
    a2_mm: float
    a3_mm: float
    d5_mm: float


@dataclass(frozen=True)
class WorkspaceConfig:
    """Host-side collision model ([workspace]; docs/kinematics.md "Workspace")."""

    table_z_mm: float
    clearance_mm: float
    base_radius_mm: float
    base_height_mm: float
    upper_arm_radius_mm: float
    forearm_radius_mm: float
    gripper_radius_mm: float


@dataclass(frozen=True)
class AdrcConfig:
    omega_o: float  # observer bandwidth ω0, rad/s
    omega_c: float  # closed-loop bandwidth ωc, rad/s
    b0: float  # input gain, counts/s² per unit drive
    hold_band_counts: float  # hold latch engages while |r - y| < this (at rest) ...
    hold_release_counts: float  # ... and releases once |r - y| > this (or r moves)
    hold_settle_ms: int  # the count must be unchanged this long before the latch engages
    hold_friction_drive: float  # kinetic friction (drive) the latch takes off the load estimate
    td_accel_cps2: float  # tracking differentiator for resting references: |r_ddot| <= this (0: off)
    td_speed_cps: float  # ... and |r_dot| <= this (0: no bound): the speed full drive reaches
    drive_limit: float  # |u| ≤ drive_limit (1 = full supply)
    method: str  # "tustin" | "zoh_current"


@dataclass(frozen=True)
class PdConfig:
    kp: float  # drive per count
    td: float  # derivative time, s
    ku: float | None = None  # Ziegler–Nichols ultimate gain, when kp/td are derived
    tu: float | None = None  # Ziegler–Nichols ultimate period, s


@dataclass(frozen=True)
class MotionConfig:
    max_speed_cps: float
    max_accel_cps2: float


@dataclass(frozen=True)
class SupervisorConfig:
    following_error_counts: int
    stall_drive: float
    stall_ms: int
    stall_min_counts: int
    encoder_jump_counts: int
    overcurrent_a: float
    overcurrent_ms: int
    peak_current_a: float
    peak_ms: int
    current_limit_a: float
    stall_error_counts: int  # stall only while |r - y| exceeds this (a hold is not a stall)
    fault_hold_drive: float  # > 0: gravity axis, a fault holds position with |u| <= this; 0: brake


@dataclass(frozen=True)
class HomingConfig:
    direction: int
    switch_counts: int
    seek_cps: float
    slow_cps: float
    backoff_counts: int
    park_counts: int
    timeout_s: float

    @property
    def timeout_ms(self) -> int:
        return int(round(self.timeout_s * 1000.0))


@dataclass(frozen=True)
class JointConfig:
    name: str
    motor: str
    unit: str
    encoder_range: tuple[int, int]
    motion_range: tuple[float, float]
    soft_limits: tuple[int, int]
    drive_polarity: int
    controller: str
    adrc: AdrcConfig
    pd: PdConfig
    motion: MotionConfig
    supervisor: SupervisorConfig
    homing: HomingConfig

    @property
    def counts_per_unit(self) -> float:
        """Encoder counts per degree (or per mm); negative if motion_range is descending."""
        (e0, e1), (m0, m1) = self.encoder_range, self.motion_range
        return (e1 - e0) / (m1 - m0)

    def to_counts(self, value):
        """Joint value in `unit` -> encoder counts (float). Works on scalars and arrays."""
        arr = np.asarray(value, dtype=float)
        out = self.encoder_range[0] + (arr - self.motion_range[0]) * self.counts_per_unit
        return float(out) if out.ndim == 0 else out

    def to_units(self, counts):
        """Encoder counts -> joint value in `unit` (float). Works on scalars and arrays."""
        arr = np.asarray(counts, dtype=float)
        out = self.motion_range[0] + (arr - self.encoder_range[0]) / self.counts_per_unit
        return float(out) if out.ndim == 0 else out


@dataclass(frozen=True)
class Config:
    path: pathlib.Path
    schema: int
    robot: str
    board: BoardConfig
    geometry: GeometryConfig
    joints: tuple[JointConfig, ...]
    config_hash: str
    warnings: tuple[str, ...] = ()
    workspace: WorkspaceConfig | None = None  # optional table; host planning only

    @property
    def joint_names(self) -> tuple[str, ...]:
        return tuple(j.name for j in self.joints)

    def joint(self, name: str) -> JointConfig:
        for j in self.joints:
            if j.name == name:
                return j
        raise KeyError(f"no joint named {name!r} (joints: {', '.join(self.joint_names)})")

    def joint_index(self, name: str) -> int:
        return self.joint_names.index(self.joint(name).name)


# --------------------------------------------------------------------------- validation


class _Reader:
    """Typed access to one TOML table, with field paths for error messages."""

    def __init__(self, path, table: Any, where: str):
        self.path = path
        self.where = where
        if not isinstance(table, dict):
            raise ConfigError(path, where or "<top>", f"expected a table, got {_kind(table)}")
        self.table = table
        self.used: set[str] = set()
        self.normalized: dict[str, Any] = {}

    def field(self, key: str) -> str:
        return f"{self.where}.{key}" if self.where else key

    def fail(self, key: str, reason: str):
        raise ConfigError(self.path, self.field(key), reason)

    def _get(self, key: str, optional: bool):
        self.used.add(key)
        if key not in self.table:
            if optional:
                return None
            self.fail(key, "missing field")
        return self.table[key]

    def integer(self, key, lo=None, hi=None, optional=False):
        v = self._get(key, optional)
        if v is None:
            return None
        if isinstance(v, bool) or not isinstance(v, int):
            self.fail(key, f"expected an integer, got {_kind(v)}")
        self._range(key, v, lo, hi)
        self.normalized[key] = v
        return v

    def number(self, key, lo=None, hi=None, positive=False, optional=False):
        v = self._get(key, optional)
        if v is None:
            return None
        v = self._as_float(key, v)
        if positive and not v > 0:
            self.fail(key, f"must be > 0, got {v:g}")
        self._range(key, v, lo, hi)
        self.normalized[key] = v
        return v

    def string(self, key, choices=None, pattern=None):
        v = self._get(key, False)
        if not isinstance(v, str):
            self.fail(key, f"expected a string, got {_kind(v)}")
        if choices is not None and v not in choices:
            self.fail(key, f"must be one of {', '.join(map(repr, choices))}, got {v!r}")
        if pattern is not None and not re.fullmatch(pattern, v):
            self.fail(key, f"{v!r} does not match {pattern}")
        self.normalized[key] = v
        return v

    def pair(self, key, integer: bool):
        v = self._get(key, False)
        if not isinstance(v, list) or len(v) != 2:
            self.fail(key, f"expected a list of two {'integers' if integer else 'numbers'}, got {_kind(v)}")
        if integer:
            for x in v:
                if isinstance(x, bool) or not isinstance(x, int):
                    self.fail(key, f"expected integers, got {_kind(x)}")
            out = (v[0], v[1])
        else:
            out = (self._as_float(key, v[0]), self._as_float(key, v[1]))
        self.normalized[key] = list(out)
        return out

    def table_at(self, key) -> _Reader:
        sub = _Reader(self.path, self._get(key, False), self.field(key))
        return sub

    def finish(self):
        unknown = sorted(set(self.table) - self.used)
        if unknown:
            self.fail(unknown[0], "unknown field")
        return self.normalized

    def _as_float(self, key, v) -> float:
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            self.fail(key, f"expected a number, got {_kind(v)}")
        v = float(v)
        if not math.isfinite(v):
            self.fail(key, f"must be finite, got {v}")
        return v

    def _range(self, key, v, lo, hi):
        if lo is not None and v < lo:
            self.fail(key, f"must be >= {lo:g}, got {v:g}")
        if hi is not None and v > hi:
            self.fail(key, f"must be <= {hi:g}, got {v:g}")


def _kind(v) -> str:
    if isinstance(v, bool):
        return f"boolean {str(v).lower()}"
    if isinstance(v, dict):
        return "a table"
    if isinstance(v, list):
        return f"a list of {len(v)}"
    if isinstance(v, str):
        return f"string {v!r}"
    return f"{type(v).__name__} {v!r}"


U16 = 65535


def _board(r: _Reader) -> BoardConfig:
    T = r.number("sample_period_s", positive=True, hi=0.1)
    rate = 1.0 / T
    if abs(rate - round(rate)) > 1e-6 * rate or round(rate) > U16:
        r.fail("sample_period_s", f"1/T must be a whole number of Hz up to {U16}, got {rate:.6g} Hz")
    debounce = r.integer("input_debounce_samples", lo=1, hi=50, optional=True)  # default: BoardConfig's
    b = BoardConfig(
        sample_period_s=T,
        supply_voltage_v=r.number("supply_voltage_v", positive=True, hi=60.0),
        pwm_frequency_hz=r.integer("pwm_frequency_hz", lo=1, hi=100000),
        shunt_ohms=r.number("shunt_ohms", positive=True),
        host_timeout_ms=r.integer("host_timeout_ms", lo=1, hi=U16),
        telemetry_max_hz=r.integer("telemetry_max_hz", lo=1, hi=U16),
        setpoint_queue_depth=r.integer("setpoint_queue_depth", lo=1, hi=U16),
        input_debounce_samples=BoardConfig.input_debounce_samples if debounce is None else debounce,
    )
    if b.telemetry_max_hz > b.sample_rate_hz:
        r.fail("telemetry_max_hz", f"must not exceed the sample rate {b.sample_rate_hz} Hz, got {b.telemetry_max_hz}")
    return b


def _geometry(r: _Reader) -> GeometryConfig:
    return GeometryConfig(**{k: r.number(k, positive=True) for k in ("d1_mm", "a2_mm", "a3_mm", "d5_mm")})


def _workspace(r: _Reader) -> WorkspaceConfig:
    w = WorkspaceConfig(
        table_z_mm=r.number("table_z_mm"),
        clearance_mm=r.number("clearance_mm", lo=0.0),
        base_radius_mm=r.number("base_radius_mm", lo=0.0),
        base_height_mm=r.number("base_height_mm", positive=True),
        upper_arm_radius_mm=r.number("upper_arm_radius_mm", lo=0.0),
        forearm_radius_mm=r.number("forearm_radius_mm", lo=0.0),
        gripper_radius_mm=r.number("gripper_radius_mm", lo=0.0),
    )
    if w.base_height_mm <= w.table_z_mm:
        r.fail("base_height_mm", f"must be above table_z_mm {w.table_z_mm:g}, got {w.base_height_mm:g}")
    return w


def _or_zero(v: float | None) -> float:
    return 0.0 if v is None else v


def _adrc(r: _Reader, T: float, warn: Callable[[str, str], None]) -> AdrcConfig:
    a = AdrcConfig(
        omega_o=r.number("omega_o", positive=True),
        omega_c=r.number("omega_c", positive=True),
        b0=r.number("b0", positive=True),
        hold_band_counts=r.number("hold_band_counts", lo=0.0),
        hold_release_counts=r.number("hold_release_counts", lo=0.0),
        hold_settle_ms=r.integer("hold_settle_ms", lo=1, hi=U16),
        hold_friction_drive=r.number("hold_friction_drive", lo=0.0, hi=1.0),
        td_accel_cps2=r.number("td_accel_cps2", lo=0.0),
        td_speed_cps=_or_zero(r.number("td_speed_cps", lo=0.0, optional=True)),
        drive_limit=r.number("drive_limit", positive=True, hi=1.0),
        method=r.string("method", METHODS),
    )
    if a.hold_release_counts < a.hold_band_counts:
        r.fail(
            "hold_release_counts",
            f"must be >= hold_band_counts ({a.hold_band_counts:g}), got {a.hold_release_counts:g}",
        )
    if not a.omega_o > a.omega_c:
        r.fail("omega_o", f"observer bandwidth must be above omega_c ({a.omega_c:g}), got {a.omega_o:g}")
    w0T = a.omega_o * T
    if a.method == "tustin" and w0T >= 2.0:
        # Tustin maps s = -ω0 to z = (1 - ω0T/2)/(1 + ω0T/2): <= 0 from ω0T = 2 on, a
        # sign-alternating (ringing) or dead-beat-degenerate observer.
        pole = (1 - w0T / 2) / (1 + w0T / 2)
        r.fail("omega_o", f"Tustin observer rings: omega_o*T = {w0T:g} >= 2 puts its pole at z = {pole:.4g} <= 0")
    wcT = a.omega_c * T
    if wcT >= 1.0:
        r.fail("omega_c", f"omega_c*T = {wcT:g} >= 1: the loop is too fast for the sample period")
    if w0T > WARN_OMEGA_O_T:
        warn("omega_o", f"omega_o*T = {w0T:g} > {WARN_OMEGA_O_T}: discrete observer departs from the continuous design")
    if a.omega_o / a.omega_c < WARN_OMEGA_RATIO:
        warn(
            "omega_o",
            f"omega_o/omega_c = {a.omega_o / a.omega_c:g} < {WARN_OMEGA_RATIO:g}: observer barely faster than the loop",
        )
    return a


def _pd(r: _Reader) -> PdConfig:
    has_zn = "ku" in r.table or "tu" in r.table
    has_direct = "kp" in r.table or "td" in r.table
    if has_zn and has_direct:
        r.fail("kp" if "kp" in r.table else "td", "give either ku and tu (Ziegler-Nichols) or kp and td, not both")
    if has_zn:
        ku = r.number("ku", positive=True)
        tu = r.number("tu", positive=True)
        kp, td = ziegler_nichols_pd(ku, tu)
        return PdConfig(kp=kp, td=td, ku=ku, tu=tu)
    return PdConfig(kp=r.number("kp", positive=True), td=r.number("td", lo=0.0))


def ziegler_nichols_pd(ku: float, tu: float) -> tuple[float, float]:
    """Ziegler–Nichols PD row (paper Table 4.1): Kp = 0.8 Ku, Td = Tu / 8."""
    return 0.8 * ku, tu / 8.0


def _motion(r: _Reader, T: float) -> MotionConfig:
    m = MotionConfig(
        max_speed_cps=r.number("max_speed_cps", positive=True), max_accel_cps2=r.number("max_accel_cps2", positive=True)
    )
    # The board's profile player holds half an acceleration step, a*T^2/2, as a Q32 fraction
    # of a count in an int32 (firmware/core/profile_track.h): a*T^2 must stay below 1 count.
    if m.max_accel_cps2 * T * T >= 1.0:
        r.fail(
            "max_accel_cps2",
            f"must be below 1 count per tick^2 = {1.0 / (T * T):.6g} counts/s^2 at this sample period, "
            f"got {m.max_accel_cps2:g}",
        )
    return m


def _supervisor(r: _Reader) -> SupervisorConfig:
    s = SupervisorConfig(
        following_error_counts=r.integer("following_error_counts", lo=1),
        stall_drive=r.number("stall_drive", positive=True, hi=1.0),
        stall_ms=r.integer("stall_ms", lo=1, hi=U16),
        stall_min_counts=r.integer("stall_min_counts", lo=0),
        encoder_jump_counts=r.integer("encoder_jump_counts", lo=1),
        overcurrent_a=r.number("overcurrent_a", positive=True),
        overcurrent_ms=r.integer("overcurrent_ms", lo=1, hi=U16),
        peak_current_a=r.number("peak_current_a", positive=True),
        peak_ms=r.integer("peak_ms", lo=1, hi=U16),
        current_limit_a=r.number("current_limit_a", positive=True),
        stall_error_counts=r.integer("stall_error_counts", lo=1),
        fault_hold_drive=r.number("fault_hold_drive", lo=0.0, hi=1.0),
    )
    if s.peak_current_a < s.overcurrent_a:
        r.fail("peak_current_a", f"must be >= overcurrent_a ({s.overcurrent_a:g}), got {s.peak_current_a:g}")
    if s.current_limit_a > s.overcurrent_a:
        r.fail("current_limit_a", f"must be <= overcurrent_a ({s.overcurrent_a:g}), got {s.current_limit_a:g}")
    return s


def _homing(r: _Reader, soft: tuple[int, int]) -> HomingConfig:
    h = HomingConfig(
        direction=r.integer("direction"),
        switch_counts=r.integer("switch_counts"),
        seek_cps=r.number("seek_cps", positive=True),
        slow_cps=r.number("slow_cps", positive=True),
        backoff_counts=r.integer("backoff_counts", lo=0),
        park_counts=r.integer("park_counts"),
        timeout_s=r.number("timeout_s", positive=True, hi=4.0e6),
    )
    if h.direction not in (-1, 1):
        r.fail("direction", f"must be -1 or 1, got {h.direction}")
    if h.slow_cps > h.seek_cps:
        r.fail("slow_cps", f"must not exceed seek_cps ({h.seek_cps:g}), got {h.slow_cps:g}")
    if not soft[0] <= h.park_counts <= soft[1]:
        r.fail("park_counts", f"{h.park_counts} is outside soft_limits [{soft[0]}, {soft[1]}]")
    return h


def _joint(r: _Reader, T: float, warn_at: Callable[[str, str], None]) -> tuple[JointConfig, dict]:
    name = r.string("name", pattern=r"[a-z][a-z0-9_]{0,15}")
    motor = r.string("motor", pattern=r"[A-Z]")
    unit = r.string("unit", UNITS)
    enc = r.pair("encoder_range", integer=True)
    if not enc[0] < enc[1]:
        r.fail("encoder_range", f"must be [low, high] with low < high, got [{enc[0]}, {enc[1]}]")
    mot = r.pair("motion_range", integer=False)
    if mot[0] == mot[1]:
        r.fail("motion_range", "the two ends must differ")
    soft = r.pair("soft_limits", integer=True)
    for v in soft:
        if not enc[0] <= v <= enc[1]:
            r.fail("soft_limits", f"{v} is outside encoder_range [{enc[0]}, {enc[1]}]")
    if not soft[0] < soft[1]:
        r.fail("soft_limits", f"must be [low, high] with low < high, got [{soft[0]}, {soft[1]}]")
    pol = r.integer("drive_polarity")
    if pol not in (-1, 1):
        r.fail("drive_polarity", f"must be -1 or 1, got {pol}")
    ctl = r.string("controller", CONTROLLERS)

    subs = {}

    def sub(key, fn, *args):
        sr = r.table_at(key)
        val = fn(sr, *args)
        subs[key] = sr.finish()
        return val

    adrc = sub("adrc", _adrc, T, lambda f, msg: warn_at(f"{r.where}.adrc.{f}", msg))
    pd = sub("pd", _pd)
    motion = sub("motion", _motion, T)
    supervisor = sub("supervisor", _supervisor)
    if supervisor.stall_drive > adrc.drive_limit:
        raise ConfigError(
            r.path,
            f"{r.where}.supervisor.stall_drive",
            f"{supervisor.stall_drive:g} can never be reached: drive_limit is {adrc.drive_limit:g}",
        )
    homing = sub("homing", _homing, soft)
    normalized = r.finish()
    normalized.update(subs)
    j = JointConfig(
        name=name,
        motor=motor,
        unit=unit,
        encoder_range=enc,
        motion_range=mot,
        soft_limits=soft,
        drive_polarity=pol,
        controller=ctl,
        adrc=adrc,
        pd=pd,
        motion=motion,
        supervisor=supervisor,
        homing=homing,
    )
    return j, normalized


def config_hash_of(normalized: Mapping[str, Any]) -> str:
    """First 8 hex digits of sha256 over the canonical JSON of the normalized config."""
    text = json.dumps(normalized, sort_keys=True, separators=(",", ":"), ensure_ascii=True, allow_nan=False)
    return hashlib.sha256(text.encode("ascii")).hexdigest()[:8]


def parse_config(data: Mapping[str, Any], path="<config>") -> Config:
    """Validate an already-parsed TOML mapping (tests build variants this way)."""
    warnings: list[str] = []

    def warn_at(field, msg):
        warnings.append(f"{path}: {field}: {msg}")

    top = _Reader(path, dict(data), "")
    schema = top.integer("schema")
    if schema != SCHEMA_VERSION:
        top.fail("schema", f"this tool reads schema {SCHEMA_VERSION}, got {schema}")
    robot = top.string("robot")
    br = top.table_at("board")
    board = _board(br)
    norm_board = br.finish()
    gr = top.table_at("geometry")
    geometry = _geometry(gr)
    norm_geometry = gr.finish()
    workspace = None
    if top._get("workspace", True) is not None:
        wr = top.table_at("workspace")
        workspace = _workspace(wr)
        wr.finish()  # host-side planning only: not part of the config hash (no firmware rebuild)

    raw_joints = top._get("joint", False)
    if not isinstance(raw_joints, list) or not raw_joints:
        top.fail("joint", f"expected one or more [[joint]] tables, got {_kind(raw_joints)}")
    if len(raw_joints) > MAX_JOINTS:
        top.fail("joint", f"at most {MAX_JOINTS} joints (one per bridge), got {len(raw_joints)}")
    joints, norm_joints = [], []
    for i, raw in enumerate(raw_joints):
        jr = _Reader(path, raw, f"joint[{i}]")
        j, norm = _joint(jr, board.sample_period_s, warn_at)
        for prev in joints:
            if prev.name == j.name:
                jr.fail("name", f"duplicate joint name {j.name!r}")
            if prev.motor == j.motor:
                jr.fail("motor", f"motor {j.motor!r} already drives joint {prev.name!r}")
        joints.append(j)
        norm_joints.append(norm)
    top.finish()

    normalized = {
        "schema": schema,
        "robot": robot,
        "board": norm_board,
        "geometry": norm_geometry,
        "joint": norm_joints,
    }
    cfg = Config(
        path=pathlib.Path(path),
        schema=schema,
        robot=robot,
        board=board,
        geometry=geometry,
        joints=tuple(joints),
        config_hash=config_hash_of(normalized),
        warnings=tuple(warnings),
        workspace=workspace,
    )
    return cfg


def load_config(path=DEFAULT_CONFIG) -> Config:
    """Read and validate a robot TOML. Raises ConfigError (one-line message) on any problem.
    The numeric check of the discretized design (it needs scipy/python-control) is
    edarm_codegen.design.check_discrete_designs; edarm-design always runs it."""
    p = pathlib.Path(path)
    try:
        raw = p.read_bytes()
    except OSError as exc:
        raise ConfigError(p, "<file>", f"cannot read: {exc.strerror or exc}") from None
    try:
        data = _toml.loads(raw.decode("utf-8"))
    except UnicodeDecodeError as exc:
        raise ConfigError(p, "<file>", f"not UTF-8 text ({exc.reason} at byte {exc.start})") from None
    except _toml.TOMLDecodeError as exc:
        raise ConfigError(p, "<toml>", str(exc).splitlines()[0]) from None
    return parse_config(data, p)


def replace(obj, **changes):
    """dataclasses.replace, re-exported for callers that tweak a loaded config in memory."""
    return dataclasses.replace(obj, **changes)
