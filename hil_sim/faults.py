"""Fault specifications: parsing (CLI `--fault SPEC`, sim:// `fault=`) and their effect.

Grammar (docs/emulator.md):

    SPEC  := KIND [":" JOINT] ["@" START_S] ("," KEY "=" VALUE)*
    KEY   := the kind's own keys (below), or "for" = seconds until the fault is removed

    encoder_stuck:J                 the counter stops changing
    encoder_glitch:J  rate=HZ counts=N    illegal-transition bursts, each gains/loses 1..N counts
    encoder_reversed:J              A/B swapped: counts run backwards
    open_circuit:J                  motor lead open: no current, no torque
    jam:J                           the joint locks mechanically where it is
    torque_step:J  nm=T             external torque at the joint (N·m; N for a linear joint)
    torque_sine:J  nm=A hz=F        external sinusoidal torque
    payload  kg=M                   mass held at the gripper tip
    supply_sag  v=V                 bridge supply drops to V volts
    serial_corrupt  rate=P dir=D    each byte flipped (one random bit) with probability P
    serial_drop  rate=P dir=D       each byte lost with probability P (D: rx, tx or both)
    port_close                      the host side closes the port (use for=S to reopen)
    estop_button                    the hardware e-stop input is pressed

Examples: `encoder_stuck:elbow@2.0`, `torque_sine:shoulder@1,nm=5,hz=2`,
`serial_drop@0.5,rate=0.01,dir=rx`, `port_close@3,for=0.5`.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field

# kind -> (needs a joint, {key: default or None when required})
KINDS: dict[str, tuple[bool, dict[str, float | str | None]]] = {
    "encoder_stuck": (True, {}),
    "encoder_glitch": (True, {"rate": 20.0, "counts": 2.0}),
    "encoder_reversed": (True, {}),
    "open_circuit": (True, {}),
    "jam": (True, {}),
    "torque_step": (True, {"nm": None}),
    "torque_sine": (True, {"nm": None, "hz": None}),
    "payload": (False, {"kg": None}),
    "supply_sag": (False, {"v": None}),
    "serial_corrupt": (False, {"rate": None, "dir": "both"}),
    "serial_drop": (False, {"rate": None, "dir": "both"}),
    "port_close": (False, {}),
    "estop_button": (False, {}),
}
DIRECTIONS = ("rx", "tx", "both")
_SPEC = re.compile(r"^(?P<kind>[a-z_]+)(?::(?P<joint>[A-Za-z0-9_]+))?(?:@(?P<start>[^,]+))?(?P<rest>(?:,.*)?)$")


class FaultSpecError(ValueError):
    """A fault spec that cannot be applied (message is one line naming the problem)."""


@dataclass(frozen=True)
class Fault:
    kind: str
    joint: str | None = None
    start_s: float = 0.0
    duration_s: float | None = None
    values: dict = field(default_factory=dict)
    text: str = ""

    def __str__(self) -> str:
        return self.text or self.kind


def _number(spec: str, key: str, text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise FaultSpecError(f"fault {spec!r}: {key}={text!r} is not a number") from None
    if not math.isfinite(v):
        raise FaultSpecError(f"fault {spec!r}: {key} must be finite")
    return v


def parse_fault(spec: str, joint_names=None) -> Fault:
    """Parse one SPEC. `joint_names` (from the robot config) validates the joint."""
    text = spec.strip()
    m = _SPEC.match(text)
    if not m:
        raise FaultSpecError(f"fault {spec!r}: expected KIND[:JOINT][@START_S][,KEY=VALUE...]")
    kind = m.group("kind")
    if kind not in KINDS:
        raise FaultSpecError(f"fault {spec!r}: unknown kind {kind!r} (kinds: {', '.join(KINDS)})")
    needs_joint, keys = KINDS[kind]
    joint = m.group("joint")
    if needs_joint and not joint:
        raise FaultSpecError(f"fault {spec!r}: {kind} needs a joint, e.g. {kind}:elbow")
    if not needs_joint and joint:
        raise FaultSpecError(f"fault {spec!r}: {kind} takes no joint")
    if joint and joint_names is not None and joint not in joint_names:
        raise FaultSpecError(f"fault {spec!r}: unknown joint {joint!r} (joints: {', '.join(joint_names)})")
    start = 0.0
    if m.group("start") is not None:
        start = _number(spec, "start", m.group("start"))
        if start < 0:
            raise FaultSpecError(f"fault {spec!r}: start time must be >= 0")
    values: dict = {}
    duration = None
    rest = m.group("rest")
    if rest:
        for item in rest[1:].split(","):
            if "=" not in item:
                raise FaultSpecError(f"fault {spec!r}: expected KEY=VALUE, got {item!r}")
            key, _, val = item.partition("=")
            key = key.strip()
            if key == "for":
                duration = _number(spec, key, val)
                if duration <= 0:
                    raise FaultSpecError(f"fault {spec!r}: for must be > 0")
                continue
            if key not in keys:
                allowed = ", ".join([*keys, "for"])
                raise FaultSpecError(f"fault {spec!r}: unknown key {key!r} for {kind} (keys: {allowed})")
            if key in values:
                raise FaultSpecError(f"fault {spec!r}: {key} given twice")
            values[key] = val.strip() if key == "dir" else _number(spec, key, val)
    for key, default in keys.items():
        if key not in values:
            if default is None:
                raise FaultSpecError(f"fault {spec!r}: {kind} needs {key}=VALUE")
            values[key] = default
    _check_values(spec, kind, values)
    return Fault(kind=kind, joint=joint, start_s=start, duration_s=duration, values=values, text=text)


def _check_values(spec: str, kind: str, v: dict) -> None:
    if "dir" in v and v["dir"] not in DIRECTIONS:
        raise FaultSpecError(f"fault {spec!r}: dir must be one of {', '.join(DIRECTIONS)}")
    if kind in ("serial_corrupt", "serial_drop") and not 0.0 <= v["rate"] <= 1.0:
        raise FaultSpecError(f"fault {spec!r}: rate is a probability per byte, 0..1")
    if kind == "encoder_glitch":
        if v["rate"] <= 0 or v["rate"] > 1000:
            raise FaultSpecError(f"fault {spec!r}: rate must be in (0, 1000] bursts per second")
        if v["counts"] < 1 or v["counts"] != int(v["counts"]) or v["counts"] > 10000:
            raise FaultSpecError(f"fault {spec!r}: counts must be an integer 1..10000")
    if kind == "torque_sine" and v["hz"] <= 0:
        raise FaultSpecError(f"fault {spec!r}: hz must be > 0")
    if kind == "payload" and not 0.0 <= v["kg"] <= 10.0:
        raise FaultSpecError(f"fault {spec!r}: kg must be within 0..10")
    if kind == "supply_sag" and v["v"] < 0:
        raise FaultSpecError(f"fault {spec!r}: v must be >= 0")


def parse_faults(specs, joint_names=None) -> list[Fault]:
    return [f if isinstance(f, Fault) else parse_fault(f, joint_names) for f in specs or ()]
