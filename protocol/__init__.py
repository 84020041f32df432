"""Host side of the edarm wire protocol (docs/protocol.md is the specification).

Public API (stable; the link is built on it):

    crc32(data: bytes, crc: int = 0) -> int       CRC-32/ISO-HDLC (= zlib.crc32), chainable
    with_crc(body: bytes) -> bytes                   b"body*1A2B3C4D" (CRC_DIGITS upper-case hex)
    encode_frame(seq: int, command: str, *args, **joint_values) -> bytes
        b"12 move base=1000*1A2B3C4D\\n"; joint_values become name=value pairs after *args.
    encode_unframed(command: str) -> bytes          b"status\\n" (hello / status / help only)
    next_seq(seq: int) -> int                        1..65535, wraps to 1
    parse_line(line: bytes | str) -> Ok | Err | Hello | Telemetry | CompactTelemetry | Fault | Event
                                      | Unframed | Corrupt
        never raises on board output; a bad CRC gives Corrupt, a line without CRC Unframed.
    decode_compact(lines, names=()) -> dict      compact `T` telemetry, vectorised (numpy)
    Ok.status() -> Status                            for the reply to `status`
    ERROR_CODES: dict[str, str]                      wire name -> meaning
    JOINT_FAULTS, BOARD_FAULTS, JOINT_FLAGS: dict[int, str]   bit -> name
    load_golden_vectors(path) -> list[GoldenVector]   (the vectors live in tests/golden/)
    load_golden_file(path) -> GoldenFile              fixture + vectors
    ProtocolError(ValueError)                        bad arguments to the encoder

Run `python -m edarm_protocol 5 move base=1000` to print a frame you can paste into a
serial monitor (the CRC is computed for you).
"""

from __future__ import annotations

import binascii
import pathlib
import re
import struct
import secrets
import zlib
import sys
from dataclasses import dataclass, field
from collections.abc import Iterable

# The protocol's facts (limits, error codes, fault / flag bits, enums, commands, status keys)
# are generated from protocol/protocol.toml, like the firmware's (make protocol).
from .tables import (  # noqa: F401  (re-exported: the codec's public tables)
    BOARD_FAULTS,
    COMMAND_ARGS,
    COMMANDS,
    COMPACT_HEADER,
    COMPACT_JOINT,
    CONTROLLERS,
    CRC_DIGITS,
    ERROR_CODES,
    HEX_STATUS_KEYS,
    HOMING_STATES,
    JOINT_FAULTS,
    JOINT_FIELDS,
    JOINT_FLAGS,
    LINK_KEYS,
    MAX_BOARD_LINE,
    MAX_HOST_LINE,
    MAX_JOINT_NAME,
    MAX_JOINTS,
    NONCE_DIGITS,
    PROTOCOL_VERSION,
    READ_ONLY_COMMANDS,
    RESET_CAUSES,
    SEQ_HISTORY,
    SEQ_MAX,
    SEQ_MIN,
    STATUS_KEYS,
    UNFRAMED_COMMANDS,
)


class ProtocolError(ValueError):
    """An argument that cannot be put on the wire (the frame would be refused)."""


def crc32(data: bytes, crc: int = 0) -> int:
    """CRC-32/ISO-HDLC (reflected poly 0xEDB88320, init and final xor 0xFFFFFFFF): zlib.crc32.

    `crc` chains a previous result (crc32(b, crc32(a)) == crc32(a + b)), as in zlib."""
    return zlib.crc32(bytes(data), crc) & 0xFFFFFFFF


def with_crc(body: bytes) -> bytes:
    """body + b'*' + its CRC as CRC_DIGITS upper-case hex digits (no terminator)."""
    body = bytes(body)
    return body + b"*%08X" % crc32(body)


def new_nonce() -> str:
    """A session nonce for a framed hello: 8 upper-case hex digits, fresh per session, so
    that the board tells a retransmitted hello from a new session's (docs/protocol.md §4).
    Drawn from the OS (secrets): two host processes must not pick the same one."""
    return "%08X" % secrets.randbits(32)


def next_seq(seq: int) -> int:
    return SEQ_MIN if seq >= SEQ_MAX else seq + 1


def _arg_text(value) -> str:
    """The wire form of one word: printable ASCII (0x21-0x7E) without '*', never empty."""
    if isinstance(value, bool):
        raise ProtocolError(f"boolean argument {value!r} has no wire form")
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if value != value or value in (float("inf"), float("-inf")):
            raise ProtocolError(f"argument {value!r} is not a finite number")
        return format(value, ".7g")
    text = str(value)
    if not text or any(not "!" <= c <= "~" or c == "*" for c in text):
        raise ProtocolError(f"argument {text!r} must be non-empty printable ASCII without spaces, control bytes or '*'")
    return text


def encode_frame(seq: int, command: str, *args, **joint_values) -> bytes:
    """One host frame, terminator included: b'<seq> <command> [args]*<CRC>\\n'."""
    if not isinstance(seq, int) or isinstance(seq, bool) or not SEQ_MIN <= seq <= SEQ_MAX:
        raise ProtocolError(f"sequence number {seq!r} outside {SEQ_MIN}..{SEQ_MAX}")
    parts = [str(seq), _arg_text(command)]
    parts += [_arg_text(a) for a in args]
    parts += [f"{_arg_text(name)}={_arg_text(v)}" for name, v in joint_values.items()]
    body = " ".join(parts).encode("ascii")
    line = with_crc(body)
    if len(line) > MAX_HOST_LINE:
        raise ProtocolError(f"frame is {len(line)} bytes, the board takes at most {MAX_HOST_LINE}")
    return line + b"\n"


def encode_unframed(command: str) -> bytes:
    """A read-only command as a person types it (no seq, no CRC)."""
    if command not in UNFRAMED_COMMANDS:
        raise ProtocolError(f"only {', '.join(UNFRAMED_COMMANDS)} may be sent without seq and CRC")
    return command.encode("ascii") + b"\n"


# ---------------------------------------------------------------------------------------
# Board lines -> typed objects


# Python's int() and float() accept more than the board writes ("1_0", " 7", "٣", "nan"):
# board lines are read with the wire's own grammar instead.
_INT_RE = re.compile(r"-?[0-9]+")
_HEX_RE = re.compile(r"[0-9A-F]+")
_DEC_RE = re.compile(r"-?[0-9]+(\.[0-9]+)?")


def _int(token: str) -> int:
    if not _INT_RE.fullmatch(token):
        raise ValueError(f"{token!r} is not a decimal integer")
    return int(token)


def _hex(token: str) -> int:
    if not _HEX_RE.fullmatch(token):
        raise ValueError(f"{token!r} is not upper-case hex")
    return int(token, 16)


def _dec(token: str) -> float:
    if not _DEC_RE.fullmatch(token):
        raise ValueError(f"{token!r} is not a decimal number")
    return float(token)


def _seq(token: str) -> int | None:
    if token == "-":
        return None
    seq = _int(token)
    if not SEQ_MIN <= seq <= SEQ_MAX:
        raise ValueError(f"seq {token} outside {SEQ_MIN}..{SEQ_MAX}")
    return seq


def _pairs(tokens: Iterable[str]) -> tuple[dict[str, str], dict[str, str]]:
    """key=value pairs and joint groups (name:v1,v2,...)."""
    fields: dict[str, str] = {}
    joints: dict[str, str] = {}
    for tok in tokens:
        if "=" in tok:
            k, v = tok.split("=", 1)
            fields[k] = v
        elif ":" in tok:
            k, v = tok.split(":", 1)
            joints[k] = v
        else:
            raise ValueError(f"token {tok!r} is neither key=value nor joint:values")
    return fields, joints


def bit_names(bits: int, table: dict[int, str]) -> list[str]:
    """Names of the set bits (unknown bits as BIT<n>)."""
    out = []
    for i in range(16):
        if bits & (1 << i):
            out.append(table.get(1 << i, f"BIT{i}"))
    return out


@dataclass(frozen=True)
class JointState:
    name: str
    position: int  # counts
    target: int  # final target of the current move (counts)
    reference: int  # reference this tick (counts, rounded)
    drive: float  # applied drive -1..1
    current_a: float
    controller: str  # off | adrc | pd | relay
    homing: str  # one of HOMING_STATES
    faults: int  # JOINT_FAULTS bits
    flags: int  # JOINT_FLAGS bits

    @property
    def homed(self) -> bool:
        return bool(self.flags & 1)

    @property
    def moving(self) -> bool:
        return bool(self.flags & 2)

    @property
    def fault_names(self) -> list[str]:
        return bit_names(self.faults, JOINT_FAULTS)


@dataclass(frozen=True)
class Status:
    tick: int
    board_faults: int
    overruns: int
    queue_free: int
    queue_waiting: int
    queue_applied: int
    frames_applied: int
    link: dict  # crc, seqe, dup, long, rdrop, tskip (board-side link counters)
    joints: tuple  # JointState, in board order
    raw: bytes = b""

    def joint(self, name: str) -> JointState:
        for j in self.joints:
            if j.name == name:
                return j
        raise KeyError(name)

    @property
    def board_fault_names(self) -> list[str]:
        return bit_names(self.board_faults, BOARD_FAULTS)


@dataclass(frozen=True)
class Telemetry(Status):
    """A periodic `t` line: the same fields as the reply to `status`."""


def _status_from(fields: dict[str, str], joints: dict[str, str], raw: bytes, cls=Status) -> Status:
    missing = [k for k in STATUS_KEYS + LINK_KEYS if k not in fields]
    if missing:
        raise ValueError(f"status is missing {', '.join(missing)}")
    js = []
    for name, text in joints.items():
        v = text.split(",")
        if len(v) != 9:
            raise ValueError(f"joint {name} has {len(v)} values, expected 9")
        js.append(
            JointState(
                name, _int(v[0]), _int(v[1]), _int(v[2]), _dec(v[3]), _dec(v[4]), v[5], v[6], _hex(v[7]), _hex(v[8])
            )
        )
    return cls(
        tick=_int(fields["tick"]),
        board_faults=_hex(fields["bf"]),
        overruns=_int(fields["ovr"]),
        queue_free=_int(fields["qf"]),
        queue_waiting=_int(fields["qd"]),
        queue_applied=_int(fields["qa"]),
        frames_applied=_int(fields["fa"]),
        link={k: _int(fields[k]) for k in LINK_KEYS},
        joints=tuple(js),
        raw=raw,
    )


def _compact_layout(njoints: int):
    """struct format of a compact record with njoints joint groups."""
    code = {"u1": "B", "<u2": "H", "<u4": "I", "<i2": "h", "<i4": "i"}
    fmt = (
        "<"
        + "".join(code[d] for _n, d, _s in COMPACT_HEADER)
        + "".join(code[d] for _n, d, _s in COMPACT_JOINT) * njoints
    )
    return fmt


COMPACT_HEADER_BYTES = sum(int(d[-1]) for _n, d, _s in COMPACT_HEADER)
COMPACT_JOINT_BYTES = sum(int(d[-1]) for _n, d, _s in COMPACT_JOINT)


def _compact_joint_state(rec: dict, name: str) -> JointState:
    state = rec["state"]
    ctl, homing = state & 7, state >> 3
    return JointState(
        name,
        rec["position"],
        None,
        rec["reference"],
        rec["drive"] / _SCALE["drive"],
        rec["current"] / _SCALE["current"],
        CONTROLLERS[ctl] if ctl < len(CONTROLLERS) else f"?{ctl}",
        HOMING_STATES[homing] if homing < len(HOMING_STATES) else f"?{homing}",
        rec["faults"],
        rec["flags"],
    )


_SCALE = {n: s for n, _d, s in COMPACT_JOINT}


@dataclass
class CompactTelemetry:
    """A compact `T` line (docs/protocol.md section 7, "Compact telemetry"), CRC checked,
    not yet decoded: decode_compact() turns many of them into arrays at once; tick / joints
    decode this one (joint names from `names`, which the link fills in from hello)."""

    payload: bytes  # the base64 text
    raw: bytes = b""
    names: tuple = ()

    def record(self) -> tuple[dict, list[dict]]:
        """(header fields, [joint fields]) of this line, wire integers (decoded once)."""
        cached = self.__dict__.get("_record")
        if cached is None:
            cached = self.__dict__["_record"] = self._decode()
        return cached

    def _decode(self) -> tuple[dict, list[dict]]:
        data = binascii.a2b_base64(self.payload)
        if len(data) < COMPACT_HEADER_BYTES or (len(data) - COMPACT_HEADER_BYTES) % COMPACT_JOINT_BYTES:
            raise ValueError(f"compact telemetry record of {len(data)} bytes")
        n = (len(data) - COMPACT_HEADER_BYTES) // COMPACT_JOINT_BYTES
        values = struct.unpack(_compact_layout(n), data)
        nh = len(COMPACT_HEADER)
        header = dict(zip((f for f, *_ in COMPACT_HEADER), values[:nh]))
        if header["joints"] != n:
            raise ValueError(f"compact telemetry says {header['joints']} joints, carries {n}")
        nj = len(COMPACT_JOINT)
        joints = [dict(zip((f for f, *_ in COMPACT_JOINT), values[nh + k * nj : nh + (k + 1) * nj])) for k in range(n)]
        return header, joints

    @property
    def tick(self) -> int:
        return self.record()[0]["tick"]

    @property
    def joints(self) -> tuple:
        """JointState per joint (target None: a compact line does not carry it)."""
        _h, joints = self.record()
        return tuple(
            _compact_joint_state(rec, self.names[k] if k < len(self.names) else f"joint{k}")
            for k, rec in enumerate(joints)
        )


def compact_dtype(njoints: int):
    """numpy dtype of one compact record with njoints groups (packed, little-endian)."""
    import numpy as np

    joint = np.dtype([(n, d) for n, d, _s in COMPACT_JOINT])
    return np.dtype([(n, d) for n, d, _s in COMPACT_HEADER] + [("joint", joint, (njoints,))])


def decode_compact(lines, names=()) -> dict:
    """Compact telemetry, vectorised: `lines` are CompactTelemetry objects or raw `T` lines
    (bytes, terminator optional; their CRC is checked, a bad one raises ValueError). Returns
    numpy arrays: "tick", "board_faults", "overruns", "telemetry_skipped", "queue_waiting",
    and per joint (names, else joint0...) {"position", "reference", "drive", "current",
    "faults", "flags", "controller", "homing"} (drive and current scaled to -1..1 and A;
    controller / homing as enum indices into CONTROLLERS / HOMING_STATES)."""
    import numpy as np

    lines = list(lines)
    if lines and not isinstance(lines[0], CompactTelemetry) and all(type(x) is bytes for x in lines):
        # raw lines: one pass of C-level operations per line (CRC, compare, slice)
        lines = [x.rstrip(b"\r\n") for x in lines] if any(x.endswith((b"\n", b"\r")) for x in lines) else lines
        crc = zlib.crc32
        # every CRC at once: the lines' hex digits joined against the computed ones (one bytes
        # compare instead of a %-format per line); a mismatch is then located line by line
        sums = np.fromiter((crc(x[:-9]) for x in lines), dtype=np.uint32, count=len(lines)).astype(">u4")
        framed = all(x[:2] == b"T " and x[-9:-8] == b"*" for x in lines)
        if framed and binascii.b2a_hex(sums.tobytes()).upper() == b"".join([x[-8:] for x in lines]):
            bad = []
        else:
            bad = [x for x in lines if x[:2] != b"T " or x[-9:-8] != b"*" or b"%08X" % crc(x[:-9]) != x[-8:]]
        if bad:
            x = bad[0]
            if x[:2] != b"T " or x[-9:-8] != b"*":
                raise ValueError(f"not a compact telemetry line: {x[:40]!r}")
            raise ValueError(f"compact telemetry line with a bad CRC: {x[:40]!r}")
        payloads = [x[2:-9] for x in lines]
    else:
        payloads = []
        for line in lines:
            if isinstance(line, CompactTelemetry):
                payloads.append(line.payload)
                continue
            body = bytes(line).rstrip(b"\r\n")
            star = len(body) - 1 - CRC_DIGITS
            if not body.startswith(b"T ") or star < 2 or body[star : star + 1] != b"*":
                raise ValueError(f"not a compact telemetry line: {body[:40]!r}")
            if b"%08X" % crc32(body[:star]) != body[star + 1 :]:
                raise ValueError(f"compact telemetry line with a bad CRC: {body[:40]!r}")
            payloads.append(body[2:star])
    if not payloads:
        return {"tick": np.zeros(0, dtype=np.int64)}
    size = len(payloads[0])
    if any(len(p) != size for p in payloads):
        raise ValueError("compact telemetry lines of different lengths (the joint count changed?)")
    if size % 4 == 0 and not payloads[0].endswith(b"="):
        blob = binascii.a2b_base64(b"".join(payloads))  # no padding inside: one call for all
    else:
        blob = b"".join(binascii.a2b_base64(p) for p in payloads)
    per = len(blob) // len(payloads)
    n = (per - COMPACT_HEADER_BYTES) // COMPACT_JOINT_BYTES
    if per != COMPACT_HEADER_BYTES + n * COMPACT_JOINT_BYTES or n < 0:
        raise ValueError(f"compact telemetry record of {per} bytes")
    rec = np.frombuffer(blob, dtype=compact_dtype(n))
    if n and np.any(rec["joints"] != n):
        raise ValueError("compact telemetry header's joint count differs from its length")
    out: dict = {f: rec[f].astype(np.int64) for f, *_ in COMPACT_HEADER if f != "joints"}
    for k in range(n):
        g = rec["joint"][:, k]
        name = names[k] if k < len(names) else f"joint{k}"
        out[name] = {
            "position": g["position"].astype(np.int64),
            "reference": g["reference"].astype(np.int64),
            "drive": g["drive"] / float(_SCALE["drive"]),
            "current": g["current"] / float(_SCALE["current"]),
            "faults": g["faults"].astype(np.int64),
            "flags": g["flags"].astype(np.int64),
            "controller": (g["state"] & 7).astype(np.int64),
            "homing": (g["state"] >> 3).astype(np.int64),
        }
    return out


@dataclass(frozen=True)
class Ok:
    seq: int | None  # None for a reply to an unframed command
    fields: dict = field(default_factory=dict)
    joints: dict = field(default_factory=dict)  # raw joint groups (status reply only)
    raw: bytes = b""

    def status(self) -> Status:
        return _status_from(self.fields, self.joints, self.raw)


@dataclass(frozen=True)
class Err:
    seq: int | None  # None when the board could not trust the seq (E_CRC, E_TOO_LONG, ...)
    code: str
    detail: dict = field(default_factory=dict)
    raw: bytes = b""

    @property
    def meaning(self) -> str:
        return ERROR_CODES.get(self.code, "unknown error code")

    def __str__(self) -> str:
        extra = " ".join(f"{k}={v}" for k, v in self.detail.items())
        return f"{self.code} ({self.meaning}){' ' + extra if extra else ''}"


@dataclass(frozen=True)
class Hello:
    seq: int | None  # None for a spontaneous hello (boot, port opened)
    firmware: str
    protocol: int
    boot_id: int
    reset_cause: str
    config_hash: str
    sample_period_s: float
    telemetry_max_hz: int
    queue_capacity: int
    joints: tuple  # joint names, board order
    fields: dict = field(default_factory=dict)
    raw: bytes = b""


@dataclass(frozen=True)
class Fault:
    scope: str  # joint name or "board"
    name: str  # JOINT_FAULTS / BOARD_FAULTS name
    raw: bytes = b""


@dataclass(frozen=True)
class Event:
    name: str  # home | idle | watchdog | cleared
    args: tuple = ()
    raw: bytes = b""


@dataclass(frozen=True)
class Unframed:
    """A line without a CRC suffix, or with a CRC but an unknown first word."""

    text: str
    reason: str = "no CRC"
    raw: bytes = b""


@dataclass(frozen=True)
class Corrupt:
    """A line whose CRC does not match: discard it (the host retransmits on its own timeout)."""

    reason: str
    raw: bytes = b""


Parsed = Ok | Err | Hello | Telemetry | CompactTelemetry | Fault | Event | Unframed | Corrupt


def split_crc(line: bytes) -> tuple[bytes, int | None]:
    """(body, crc) for b'body*1A2B3C4D'; crc None if the suffix is absent or malformed."""
    star = line.rfind(b"*")
    if star < 0 or len(line) - star != 1 + CRC_DIGITS:
        return line, None
    digits = line[star + 1 :]
    if not all(c in b"0123456789ABCDEFabcdef" for c in digits):
        return line, None
    return line[:star], int(digits, 16)


def parse_line(line: bytes | str) -> Parsed:
    """One board line (terminator optional) -> typed object. Never raises."""
    if isinstance(line, str):
        try:
            raw = line.encode("latin-1")
        except UnicodeEncodeError:  # not a board line ("€"): no byte of it can carry a CRC
            raw = line.encode("utf-8", "replace")
    else:
        raw = bytes(line)
    text_line = raw.rstrip(b"\r\n")
    body, crc = split_crc(text_line)
    if crc is None:
        return Unframed(text_line.decode("latin-1"), "no CRC", raw)
    want = crc32(body)
    if want != crc:
        return Corrupt(f"CRC {crc:08X} != computed {want:08X}", raw)
    try:
        text = body.decode("ascii")
        tok = text.split(" ")
        kind = tok[0]
        if kind == "ok":
            fields, joints = _pairs(tok[2:])
            return Ok(_seq(tok[1]), fields, joints, raw)
        if kind == "err":
            fields, _ = _pairs(tok[3:])
            return Err(_seq(tok[1]), tok[2], fields, raw)
        if kind == "hello":
            f, _ = _pairs(tok[2:])
            names = tuple(f["names"].split(",")) if f.get("names") else ()
            if _int(f["joints"]) != len(names):
                raise ValueError("hello joints= does not match names=")
            return Hello(
                _seq(tok[1]),
                f["fw"],
                _int(f["proto"]),
                _hex(f["boot"]),
                f["reset"],
                f["config"],
                _int(f["period_us"]) * 1e-6,
                _int(f["tmax"]),
                _int(f["queue"]),
                names,
                f,
                raw,
            )
        if kind == "T":
            if len(tok) != 2 or not tok[1]:
                raise ValueError("compact telemetry needs one base64 word")
            return CompactTelemetry(tok[1].encode("ascii"), raw)
        if kind == "t":
            fields, joints = _pairs(tok[1:])
            return _status_from(fields, joints, raw, Telemetry)
        if kind == "fault":
            if len(tok) != 3:
                raise ValueError("fault line needs scope and name")
            return Fault(tok[1], tok[2], raw)
        if kind == "event":
            return Event(tok[1], tuple(tok[2:]), raw)
    except (ValueError, KeyError, IndexError, UnicodeDecodeError) as exc:
        return Unframed(text_line.decode("latin-1"), f"malformed: {exc}", raw)
    return Unframed(text_line.decode("latin-1"), "unknown line type", raw)


# ---------------------------------------------------------------------------------------
# Golden vectors (format: header of tests/golden/protocol_vectors.txt)


@dataclass(frozen=True)
class Step:
    kind: str  # "send" | "tick" | "set" | "connect" | "disconnect"
    data: bytes = b""  # send: bytes fed to the board
    args: tuple = ()  # tick: (n,); set: (scope, field, value)
    expect_lines: tuple = ()  # board lines (bytes, no terminator) expected after this step, in order
    expect_calls: tuple = ()  # BoardControl calls expected after this step, in order


@dataclass(frozen=True)
class GoldenVector:
    name: str
    tags: tuple
    boot_lines: tuple  # expected lines right after construction (empty = not checked)
    steps: tuple
    fixture: GoldenFixture


@dataclass(frozen=True)
class GoldenJoint:
    name: str
    soft_min: int
    soft_max: int
    homed: bool


@dataclass(frozen=True)
class GoldenFixture:
    fields: dict  # fw, config, boot, reset, period_us, tmax, queue
    joints: tuple  # GoldenJoint


@dataclass(frozen=True)
class GoldenFile:
    fixture: GoldenFixture
    vectors: tuple


def load_golden_file(path: str | pathlib.Path) -> GoldenFile:
    path = pathlib.Path(path)
    fixture_fields: dict = {}
    joints: list = []
    vectors: list = []
    cur = None  # [name, tags, boot_lines, steps]

    def close():
        if cur is not None:
            vectors.append(cur)

    for lineno, raw in enumerate(path.read_bytes().split(b"\n"), 1):
        line = raw.rstrip(b"\r")
        if not line or line.startswith(b"#"):
            continue
        where = f"{path.name}:{lineno}"
        if line.startswith(b"fixture "):
            for tok in line.decode("ascii").split()[1:]:
                k, v = tok.split("=", 1)
                fixture_fields[k] = v
        elif line.startswith(b"joint "):
            _, name, lo, hi, homed = line.decode("ascii").split()
            if homed not in ("homed", "not_homed"):
                raise ValueError(f"{where}: joint state must be homed or not_homed")
            joints.append(GoldenJoint(name, int(lo), int(hi), homed == "homed"))
        elif line.startswith(b"vector "):
            close()
            words = line.decode("ascii").split()
            cur = [words[1], tuple(words[2:]), [], []]
        elif cur is None:
            raise ValueError(f"{where}: directive outside a vector")
        elif line.startswith(b">hex "):
            cur[3].append(["send", bytes.fromhex(line[5:].decode("ascii")), (), [], []])
        elif line.startswith(b"> "):
            cur[3].append(["send", line[2:] + b"\n", (), [], []])
        elif line.startswith(b"! "):
            words = line[2:].decode("ascii").split()
            if words[0] == "tick":
                cur[3].append(["tick", b"", (int(words[1]),), [], []])
            elif words[0] == "set":
                k, v = words[2].split("=", 1)
                cur[3].append(["set", b"", (words[1], k, v), [], []])
            elif words[0] in ("connect", "disconnect"):
                cur[3].append([words[0], b"", (), [], []])
            else:
                raise ValueError(f"{where}: unknown action {words[0]!r}")
        elif line.startswith(b"< "):
            (cur[3][-1][3] if cur[3] else cur[2]).append(line[2:])
        elif line.startswith(b"= "):
            if not cur[3]:
                raise ValueError(f"{where}: expected call before any step")
            cur[3][-1][4].append(line[2:].decode("ascii"))
        else:
            raise ValueError(f"{where}: cannot read {line[:40]!r}")
    close()
    fixture = GoldenFixture(fixture_fields, tuple(joints))
    out = []
    for name, tags, boot, steps in vectors:
        out.append(
            GoldenVector(
                name,
                tags,
                tuple(boot),
                tuple(Step(k, d, a, tuple(el), tuple(ec)) for k, d, a, el, ec in steps),
                fixture,
            )
        )
    return GoldenFile(fixture, tuple(out))


def load_golden_vectors(path: str | pathlib.Path) -> list[GoldenVector]:
    return list(load_golden_file(path).vectors)


def main(argv: list[str] | None = None) -> int:
    """python -m edarm_protocol SEQ COMMAND [ARGS...]  -> prints the frame to paste."""
    argv = sys.argv[1:] if argv is None else argv
    if len(argv) < 2 or not re.fullmatch(r"[0-9]+", argv[0]):
        print("usage: python -m edarm_protocol SEQ COMMAND [ARG...]   e.g. 2 move base=1000", file=sys.stderr)
        return 2
    try:
        sys.stdout.write(encode_frame(int(argv[0]), argv[1], *argv[2:]).decode("ascii"))
    except ProtocolError as exc:
        print(f"edarm_protocol: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
