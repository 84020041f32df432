"""Protocol tables from protocol/protocol.toml, the one place the wire protocol's facts live.

Writes (byte-identical for the same schema, each atomically, nothing at all if the schema
is invalid):

* firmware/core/generated/protocol_tables.h  C++ enums, wire names, command table, limits
* firmware/core/generated/board_limits.h      the joint limit as a C macro, for the SIL ABI
                                             header and the emulator's C plant
* protocol/tables.py                          the same tables for the host codec (edarm_protocol)
* config/board_limits.py                      the joint limit for the config loader (edarm_config,
                                             a leaf package that imports no other)
* docs/protocol.md                           the tables between `<!-- BEGIN GENERATED: x -->`
                                             and `<!-- END GENERATED: x -->` markers

Run `edarm-design protocol` (or `make protocol`); `--check` writes nothing and exits 1 when a
file is stale (tests/protocol/test_protocol_tables.py does the same).
"""

from __future__ import annotations

import dataclasses
import os
import pathlib
import re
import sys
import tempfile

try:
    import tomllib as _toml
except ModuleNotFoundError:  # Python 3.10
    import tomli as _toml  # type: ignore[no-redef]

REPO = pathlib.Path(__file__).resolve().parents[3]
SCHEMA = REPO / "protocol" / "protocol.toml"
HEADER = REPO / "firmware" / "core" / "generated" / "protocol_tables.h"
PYTHON = REPO / "protocol" / "tables.py"
C_LIMITS = REPO / "firmware" / "core" / "generated" / "board_limits.h"
CONFIG_LIMITS = REPO / "config" / "board_limits.py"
DOC = REPO / "docs" / "protocol.md"

GENERATOR = "edarm-design protocol (tools/codegen/edarm_codegen/protocol_tables.py)"
_IDENT = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")
_WIRE_WORD = re.compile(r"[a-z][a-z0-9_]*")
_ERROR_NAME = re.compile(r"E_[A-Z][A-Z_]*")
_UPPER = re.compile(r"[A-Z][A-Z0-9_]*")
LIMIT_KEYS = (
    "max_joints",
    "max_host_line",
    "max_board_line",
    "max_joint_name",
    "seq_history",
    "nonce_digits",
    "seq_min",
    "seq_max",
    "crc_digits",
)
# C++ constant name and type of each limit.
LIMIT_CXX = {
    "max_joints": ("kMaxJoints", "uint8_t"),
    "max_host_line": ("kMaxHostLine", "uint16_t"),
    "max_board_line": ("kMaxBoardLine", "uint16_t"),
    "max_joint_name": ("kMaxJointName", "uint8_t"),
    "seq_history": ("kSeqHistory", "uint8_t"),
    "nonce_digits": ("kNonceDigits", "uint8_t"),
    "seq_min": ("kSeqMin", "uint16_t"),
    "seq_max": ("kSeqMax", "uint16_t"),
    "crc_digits": ("kCrcDigits", "uint8_t"),
}


# Compact telemetry field types: bytes, numpy dtype (little-endian), C++ type.
COMPACT_TYPES = {
    "u8": (1, "u1", "uint8_t"),
    "u16": (2, "<u2", "uint16_t"),
    "u32": (4, "<u4", "uint32_t"),
    "i16": (2, "<i2", "int16_t"),
    "i32": (4, "<i4", "int32_t"),
}


class SchemaError(ValueError):
    """protocol.toml is invalid: '<file>: <where>: <problem>'."""


@dataclasses.dataclass(frozen=True)
class Command:
    name: str
    args: str
    min_args: int
    max_args: int | None  # None: as many as a line holds
    read_only: bool
    unframed: bool
    summary: str

    @property
    def handler(self) -> str:
        return "cmd" + "".join(part.capitalize() for part in self.name.split("_"))

    @property
    def cxx(self) -> str:
        return "".join(part.capitalize() for part in self.name.split("_"))


@dataclasses.dataclass(frozen=True)
class Schema:
    version: int
    limits: dict
    commands: tuple
    errors: tuple  # dicts: name, cxx, meaning, reply_seq, advances
    enums: dict  # key -> {"cxx", "doc", "values": [(name, cxx)]}
    bits: dict  # key -> {"cxx", "doc", "values": [(bit, name, cxx, doc)]}
    status_keys: tuple  # dicts: key, cxx, group, hex, meaning
    joint_fields: tuple  # dicts: name, meaning, enum?, bits?
    compact_header: tuple = ()  # dicts: name, type, scale, wraps, bits?, meaning, offset
    compact_joint: tuple = ()  # the same, offsets within one joint group

    @property
    def compact_header_bytes(self) -> int:
        return sum(COMPACT_TYPES[f["type"]][0] for f in self.compact_header)

    @property
    def compact_joint_bytes(self) -> int:
        return sum(COMPACT_TYPES[f["type"]][0] for f in self.compact_joint)


def _fail(where: str, problem: str) -> SchemaError:
    return SchemaError(f"{SCHEMA.name}: {where}: {problem}")


def _unique(items, what: str, where: str) -> None:
    seen = set()
    for item in items:
        if item in seen:
            raise _fail(where, f"{what} {item!r} appears twice")
        seen.add(item)


def _get(table: dict, key: str, kind, where: str, default=dataclasses.MISSING):
    if key not in table:
        if default is not dataclasses.MISSING:
            return default
        raise _fail(where, f"missing `{key}`")
    value = table[key]
    if kind is int and isinstance(value, bool) or not isinstance(value, kind):
        raise _fail(f"{where}.{key}", f"must be {kind.__name__}, got {value!r}")
    return value


def _check_keys(table: dict, allowed: set, where: str) -> None:
    extra = sorted(set(table) - allowed)
    if extra:
        raise _fail(where, f"unknown key(s) {', '.join(extra)} (allowed: {', '.join(sorted(allowed))})")


def parse(text: str) -> Schema:
    """The schema from TOML text, validated (SchemaError names the first problem)."""
    try:
        data = _toml.loads(text)
    except _toml.TOMLDecodeError as exc:
        raise _fail("TOML", str(exc)) from None
    _check_keys(
        data,
        {
            "version",
            "limits",
            "commands",
            "errors",
            "enums",
            "bits",
            "status_keys",
            "joint_fields",
            "compact_header",
            "compact_joint",
        },
        "top level",
    )
    version = _get(data, "version", int, "top level")

    limits_t = _get(data, "limits", dict, "top level")
    _check_keys(limits_t, set(LIMIT_KEYS), "limits")
    limits = {k: _get(limits_t, k, int, "limits") for k in LIMIT_KEYS}
    for k, v in limits.items():
        if v <= 0:
            raise _fail(f"limits.{k}", f"must be positive, got {v}")
    if limits["max_joints"] > 8:
        raise _fail("limits.max_joints", "joint masks are 8 bits: at most 8")
    if limits["seq_min"] >= limits["seq_max"] or limits["seq_max"] > 65535:
        raise _fail("limits.seq_max", "seq_min < seq_max <= 65535")

    commands = []
    for i, c in enumerate(_get(data, "commands", list, "top level")):
        where = f"commands[{i}]"
        _check_keys(c, {"name", "args", "min_args", "max_args", "read_only", "unframed", "summary"}, where)
        name = _get(c, "name", str, where)
        if not _WIRE_WORD.fullmatch(name):
            raise _fail(f"{where}.name", f"{name!r} must be a lower-case word")
        cmd = Command(
            name,
            _get(c, "args", str, where),
            _get(c, "min_args", int, where),
            _get(c, "max_args", int, where, None),
            _get(c, "read_only", bool, where, False),
            _get(c, "unframed", bool, where, False),
            _get(c, "summary", str, where),
        )
        if cmd.max_args is not None and cmd.max_args < cmd.min_args:
            raise _fail(where, "max_args < min_args")
        if cmd.unframed and not cmd.read_only:
            raise _fail(where, "only a read-only command may be accepted unframed")
        commands.append(cmd)
    if not commands:
        raise _fail("commands", "no command")
    _unique([c.name for c in commands], "command", "commands")

    errors = []
    for i, e in enumerate(_get(data, "errors", list, "top level")):
        where = f"errors[{i}]"
        _check_keys(e, {"name", "cxx", "meaning", "reply_seq", "advances"}, where)
        item = {k: _get(e, k, str, where) for k in ("name", "cxx", "meaning", "reply_seq", "advances")}
        if not _ERROR_NAME.fullmatch(item["name"]):
            raise _fail(f"{where}.name", f"{item['name']!r} must look like E_NAME")
        if not _IDENT.fullmatch(item["cxx"]) or item["cxx"] in ("Ok", "Count_"):
            raise _fail(f"{where}.cxx", f"{item['cxx']!r} is not a usable C++ enumerator")
        errors.append(item)
    _unique([e["name"] for e in errors], "error", "errors")
    _unique([e["cxx"] for e in errors], "error enumerator", "errors")

    enums = {}
    for key, t in _get(data, "enums", dict, "top level").items():
        where = f"enums.{key}"
        _check_keys(t, {"cxx", "doc", "values"}, where)
        values = []
        for j, v in enumerate(_get(t, "values", list, where)):
            _check_keys(v, {"name", "cxx"}, f"{where}.values[{j}]")
            name, cxx = _get(v, "name", str, f"{where}.values[{j}]"), _get(v, "cxx", str, f"{where}.values[{j}]")
            if not _WIRE_WORD.fullmatch(name) or not _IDENT.fullmatch(cxx):
                raise _fail(f"{where}.values[{j}]", f"bad name {name!r} or cxx {cxx!r}")
            values.append((name, cxx))
        _unique([n for n, _ in values], "value", where)
        enums[key] = {"cxx": _get(t, "cxx", str, where), "doc": _get(t, "doc", str, where), "values": values}
    for need in ("controller", "homing", "reset_cause"):
        if need not in enums:
            raise _fail("enums", f"missing enums.{need}")

    bits = {}
    for key, t in _get(data, "bits", dict, "top level").items():
        where = f"bits.{key}"
        _check_keys(t, {"cxx", "doc", "values"}, where)
        values = []
        for j, v in enumerate(_get(t, "values", list, where)):
            w = f"{where}.values[{j}]"
            _check_keys(v, {"bit", "name", "cxx", "doc"}, w)
            bit = _get(v, "bit", int, w)
            if not 0 <= bit < 16:
                raise _fail(w, f"bit {bit} outside 0..15 (fields are 16 bits)")
            name, cxx = _get(v, "name", str, w), _get(v, "cxx", str, w)
            if not _UPPER.fullmatch(name) or not _IDENT.fullmatch(cxx):
                raise _fail(w, f"bad name {name!r} or cxx {cxx!r}")
            values.append((bit, name, cxx, _get(v, "doc", str, w, "")))
        _unique([b for b, *_ in values], "bit", where)
        _unique([n for _, n, *_ in values], "name", where)
        bits[key] = {"cxx": _get(t, "cxx", str, where), "doc": _get(t, "doc", str, where), "values": values}
    for need in ("joint_faults", "board_faults", "joint_flags"):
        if need not in bits:
            raise _fail("bits", f"missing bits.{need}")

    status_keys = []
    for i, s in enumerate(_get(data, "status_keys", list, "top level")):
        where = f"status_keys[{i}]"
        _check_keys(s, {"key", "cxx", "group", "hex", "meaning"}, where)
        item = {
            "key": _get(s, "key", str, where),
            "cxx": _get(s, "cxx", str, where),
            "group": _get(s, "group", str, where),
            "hex": _get(s, "hex", bool, where, False),
            "meaning": _get(s, "meaning", str, where),
        }
        if item["group"] not in ("board", "link"):
            raise _fail(f"{where}.group", "must be board or link")
        if not _WIRE_WORD.fullmatch(item["key"]) or not _IDENT.fullmatch(item["cxx"]):
            raise _fail(where, f"bad key {item['key']!r} or cxx {item['cxx']!r}")
        status_keys.append(item)
    _unique([s["key"] for s in status_keys], "status key", "status_keys")

    joint_fields = []
    for i, f in enumerate(_get(data, "joint_fields", list, "top level")):
        where = f"joint_fields[{i}]"
        _check_keys(f, {"name", "meaning", "enum", "bits"}, where)
        item = {
            "name": _get(f, "name", str, where),
            "meaning": _get(f, "meaning", str, where),
            "enum": _get(f, "enum", str, where, None),
            "bits": _get(f, "bits", str, where, None),
        }
        if item["enum"] and item["enum"] not in enums:
            raise _fail(f"{where}.enum", f"no enums.{item['enum']}")
        if item["bits"] and item["bits"] not in bits:
            raise _fail(f"{where}.bits", f"no bits.{item['bits']}")
        joint_fields.append(item)
    _unique([f["name"] for f in joint_fields], "joint field", "joint_fields")

    compact = {}
    for group in ("compact_header", "compact_joint"):
        fields, offset = [], 0
        for i, f in enumerate(_get(data, group, list, "top level")):
            where = f"{group}[{i}]"
            _check_keys(f, {"name", "type", "scale", "wraps", "bits", "meaning"}, where)
            item = {
                "name": _get(f, "name", str, where),
                "type": _get(f, "type", str, where),
                "scale": _get(f, "scale", int, where, 1),
                "wraps": _get(f, "wraps", bool, where, False),
                "bits": _get(f, "bits", str, where, None),
                "meaning": _get(f, "meaning", str, where),
                "offset": offset,
            }
            if item["type"] not in COMPACT_TYPES:
                raise _fail(f"{where}.type", f"must be one of {', '.join(COMPACT_TYPES)}, got {item['type']!r}")
            if not _WIRE_WORD.fullmatch(item["name"]):
                raise _fail(f"{where}.name", f"bad name {item['name']!r}")
            if item["scale"] < 1:
                raise _fail(f"{where}.scale", "must be >= 1")
            if item["bits"]:
                if item["bits"] not in bits:
                    raise _fail(f"{where}.bits", f"no bits.{item['bits']}")
                width = 8 * COMPACT_TYPES[item["type"]][0]
                if any(b >= width for b, *_ in bits[item["bits"]]["values"]):
                    raise _fail(f"{where}.type", f"{item['type']} cannot hold every bit of bits.{item['bits']}")
            offset += COMPACT_TYPES[item["type"]][0]
            fields.append(item)
        _unique([f["name"] for f in fields], "compact field", group)
        compact[group] = tuple(fields)

    return Schema(
        version,
        limits,
        tuple(commands),
        tuple(errors),
        enums,
        bits,
        tuple(status_keys),
        tuple(joint_fields),
        compact["compact_header"],
        compact["compact_joint"],
    )


def load(path: str | pathlib.Path = SCHEMA) -> Schema:
    return parse(pathlib.Path(path).read_text(encoding="utf-8"))


# ---------------------------------------------------------------------------------------
# C++


def _c_string(text: str) -> str:
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"') + '"'


def help_text(schema: Schema) -> str:
    return "commands=" + ",".join(c.name for c in schema.commands)


def emit_header(schema: Schema) -> str:
    out = [
        f"// Generated by {GENERATOR}",
        "// from protocol/protocol.toml: edit that file and run `make protocol`, never this one.",
        "// Definitions of the tables are compiled once, where EDARM_PROTOCOL_TABLES_DEFINE is set",
        "// (protocol_wire.cpp).",
        "#ifndef EDARM_PROTOCOL_TABLES_H",
        "#define EDARM_PROTOCOL_TABLES_H",
        "",
        "#include <stdint.h>",
        "",
        "namespace edarm {",
        "",
        f"static const uint8_t kProtocolVersion = {schema.version};",
    ]
    for k in LIMIT_KEYS:
        name, ctype = LIMIT_CXX[k]
        out.append(f"static const {ctype} {name} = {schema.limits[k]};")
    out += [
        "",
        "// Error codes on the wire are the names (kErrorNames); numbers are for C++ only.",
        "enum class ErrorCode : uint8_t {",
        "    Ok = 0,",
    ]
    for e in schema.errors:
        out.append(f"    {e['cxx']},  // {e['name']}")
    out += ["    Count_", "};", ""]
    for _key, t in schema.enums.items():
        out.append(f"// {t['doc']}")
        members = ", ".join(f"{cxx} = {i}" for i, (_n, cxx) in enumerate(t["values"]))
        out += [
            f"enum class {t['cxx']} : uint8_t {{ {members} }};",
            f"static const uint8_t k{t['cxx']}Count = {len(t['values'])};",
            "",
        ]
    for _key, t in schema.bits.items():
        out.append(f"// {t['doc']}")
        out.append(f"enum {t['cxx']} : uint16_t {{")
        for bit, name, cxx, doc in t["values"]:
            out.append(f"    {cxx} = 1u << {bit},  // {name}{': ' + doc if doc else ''}")
        out += ["};", ""]
    out += ["// Commands, in the order of the schema (and of `help`).", "enum class Command : uint8_t {"]
    for c in schema.commands:
        out.append(f"    {c.cxx},")
    out += [
        "    Count_",
        "};",
        "",
        "static const uint8_t kCommandReadOnly = 1;   // a retransmission runs it again",
        "static const uint8_t kCommandUnframed = 2;   // accepted without seq and CRC",
        "static const uint8_t kAnyArgs = 0xFF;        // max_args: as many as a line holds",
        "struct CommandSpec {",
        "    const char *name;",
        "    uint8_t min_args;",
        "    uint8_t max_args;",
        "    uint8_t flags;",
        "};",
        "",
        "// Status / telemetry keys in the order the board writes them (section 7).",
        "enum class StatusKey : uint8_t {",
    ]
    for s in schema.status_keys:
        out.append(f"    {s['cxx']},  // {s['key']}")
    out += [
        "    Count_",
        "};",
        "struct StatusKeySpec {",
        '    const char *text;   // " key=" as written (the first without the space)',
        "    uint8_t hex;",
        "};",
        f"static const uint8_t kJointFieldCount = {len(schema.joint_fields)};",
        "",
        "// Compact telemetry record (section 7): byte offsets, little-endian; scale = wire",
        "// integer per unit of the value.",
        f"static const uint8_t kCompactHeaderBytes = {schema.compact_header_bytes};",
        f"static const uint8_t kCompactJointBytes = {schema.compact_joint_bytes};",
    ]
    for group, prefix in ((schema.compact_header, "kCompactHeader"), (schema.compact_joint, "kCompactJoint")):
        for f in group:
            cx = "".join(part.capitalize() for part in f["name"].split("_"))
            out.append(f"static const uint8_t {prefix}{cx} = {f['offset']};   // {f['type']}")
            if f["scale"] != 1:
                out.append(f"static const uint16_t {prefix}{cx}Scale = {f['scale']};")
    out += ["", "namespace tables {", "extern const char *const kErrorNames[static_cast<unsigned>(ErrorCode::Count_)];"]
    for _key, t in schema.enums.items():
        out.append(f"extern const char *const k{t['cxx']}Names[k{t['cxx']}Count];")
    for _key, t in schema.bits.items():
        out.append(f"extern const char *const k{t['cxx']}Names[16];   // by bit; 0 = unnamed bit")
    out += [
        "extern const CommandSpec kCommands[static_cast<unsigned>(Command::Count_)];",
        "extern const StatusKeySpec kStatusKeys[static_cast<unsigned>(StatusKey::Count_)];",
        "extern const char kHelp[];",
        "} // namespace tables",
        "",
        "#ifdef EDARM_PROTOCOL_TABLES_DEFINE",
        "namespace tables {",
        "const char *const kErrorNames[static_cast<unsigned>(ErrorCode::Count_)] = {",
        '    "OK",',
    ]
    for e in schema.errors:
        out.append(f"    {_c_string(e['name'])},")
    out.append("};")
    for _key, t in schema.enums.items():
        names = ", ".join(_c_string(n) for n, _c in t["values"])
        out.append(f"const char *const k{t['cxx']}Names[k{t['cxx']}Count] = {{{names}}};")
    for _key, t in schema.bits.items():
        by_bit = {bit: name for bit, name, *_ in t["values"]}
        names = ", ".join(_c_string(by_bit[b]) if b in by_bit else "0" for b in range(16))
        out.append(f"const char *const k{t['cxx']}Names[16] = {{{names}}};")
    out.append("const CommandSpec kCommands[static_cast<unsigned>(Command::Count_)] = {")
    for c in schema.commands:
        flags = (
            " | ".join(f for f, on in (("kCommandReadOnly", c.read_only), ("kCommandUnframed", c.unframed)) if on)
            or "0"
        )
        mx = "kAnyArgs" if c.max_args is None else str(c.max_args)
        out.append(f"    {{{_c_string(c.name)}, {c.min_args}, {mx}, {flags}}},")
    out.append("};")
    out.append("const StatusKeySpec kStatusKeys[static_cast<unsigned>(StatusKey::Count_)] = {")
    for i, s in enumerate(schema.status_keys):
        text = ("" if i == 0 else " ") + s["key"] + "="
        out.append(f"    {{{_c_string(text)}, {1 if s['hex'] else 0}}},")
    out += [
        "};",
        f"const char kHelp[] = {_c_string(help_text(schema))};",
        "} // namespace tables",
        "#endif",
        "",
        "// The command handlers of class Protocol (protocol_commands.cpp): one per command,",
        "// declared inside the class, and the dispatch table in Command order.",
        "#define EDARM_PROTOCOL_HANDLER_DECLS \\",
    ]
    for c in schema.commands:
        out.append(f"    void {c.handler}(Request &rq, LineWriter &w); \\")
    out += ["    /* end */", "#define EDARM_PROTOCOL_HANDLER_TABLE \\"]
    for c in schema.commands:
        out.append(f"    &Protocol::{c.handler}, \\")
    out += ["    /* end */", "", "} // namespace edarm", "#endif", ""]
    return "\n".join(out)


# ---------------------------------------------------------------------------------------
# Python


def emit_python(schema: Schema) -> str:
    def bits_dict(key):
        items = ", ".join(f"1 << {bit}: {name!r}" for bit, name, *_ in schema.bits[key]["values"])
        return "{" + items + "}"

    board = tuple(s["key"] for s in schema.status_keys if s["group"] == "board")
    link = tuple(s["key"] for s in schema.status_keys if s["group"] == "link")
    args = ", ".join(f"{c.name!r}: ({c.min_args}, {c.max_args})" for c in schema.commands)
    out = [
        f'"""Generated by {GENERATOR}',
        "from protocol/protocol.toml: edit that file and run `make protocol`, never this one.",
        "edarm_protocol re-exports these names; import them from there.",
        '"""',
        "",
        f"PROTOCOL_VERSION = {schema.version}",
    ]
    for k in LIMIT_KEYS:
        out.append(f"{k.upper()} = {schema.limits[k]}")
    out += [
        "",
        "# Wire name -> meaning, in ErrorCode order (firmware/core/generated/protocol_tables.h).",
        "ERROR_CODES: dict[str, str] = {",
    ]
    for e in schema.errors:
        out.append(f"    {e['name']!r}: {_plain(e['meaning'])!r},")
    out += [
        "}",
        f"JOINT_FAULTS: dict[int, str] = {bits_dict('joint_faults')}",
        f"BOARD_FAULTS: dict[int, str] = {bits_dict('board_faults')}",
        f"JOINT_FLAGS: dict[int, str] = {bits_dict('joint_flags')}",
    ]
    for key, py in (("controller", "CONTROLLERS"), ("homing", "HOMING_STATES"), ("reset_cause", "RESET_CAUSES")):
        out.append(f"{py} = {tuple(n for n, _ in schema.enums[key]['values'])!r}")
    out += [
        f"COMMANDS = {tuple(c.name for c in schema.commands)!r}",
        f"READ_ONLY_COMMANDS = {tuple(c.name for c in schema.commands if c.read_only)!r}",
        f"UNFRAMED_COMMANDS = {tuple(c.name for c in schema.commands if c.unframed)!r}",
        "# command -> (min, max) argument words; max None: as many as a line holds",
        f"COMMAND_ARGS: dict[str, tuple] = {{{args}}}",
        f"STATUS_KEYS = {board!r}",
        f"LINK_KEYS = {link!r}",
        f"HEX_STATUS_KEYS = {tuple(s['key'] for s in schema.status_keys if s['hex'])!r}",
        f"JOINT_FIELDS = {tuple(f['name'] for f in schema.joint_fields)!r}",
        "# Compact telemetry record: (name, numpy dtype, scale) in wire order, header then one",
        "# group per joint; the value is the wire integer / scale.",
        "COMPACT_HEADER = "
        + repr(tuple((f["name"], COMPACT_TYPES[f["type"]][1], f["scale"]) for f in schema.compact_header)),
        "COMPACT_JOINT = "
        + repr(tuple((f["name"], COMPACT_TYPES[f["type"]][1], f["scale"]) for f in schema.compact_joint)),
        "",
    ]
    return "\n".join(out)


def emit_c_limits(schema: Schema) -> str:
    """Plain C, so that C (the emulator's plant) and C++ (the SIL ABI, the core) read one number."""
    return "\n".join(
        [
            f"/* Generated by {GENERATOR}",
            " * from protocol/protocol.toml: edit that file and run `make protocol`, never this one.",
            " * Plain C: the SIL ABI header (firmware/sil/edarm_sil.h) and the emulator's C plant",
            " * size their per-joint arrays with it; C++ code uses edarm::kMaxJoints (protocol_tables.h). */",
            "#ifndef EDARM_BOARD_LIMITS_H",
            "#define EDARM_BOARD_LIMITS_H",
            "",
            f"#define EDARM_MAX_JOINTS {schema.limits['max_joints']}   /* joints a board may have */",
            "",
            "#endif",
            "",
        ]
    )


def emit_config_limits(schema: Schema) -> str:
    return "\n".join(
        [
            f'"""Generated by {GENERATOR}',
            "from protocol/protocol.toml: edit that file and run `make protocol`, never this one.",
            "The board's joint limit, for the config loader: edarm_config is the leaf package and",
            "imports no other, so it gets its own generated copy rather than importing edarm_protocol.",
            '"""',
            "",
            f"MAX_JOINTS = {schema.limits['max_joints']}  # joints a board may have (one L298 bridge each)",
            "",
        ]
    )


def _plain(markdown: str) -> str:
    return markdown.replace("`", "")


# ---------------------------------------------------------------------------------------
# docs/protocol.md


def _md(text: str) -> str:
    return text.replace("|", "\\|")


def doc_tables(schema: Schema) -> dict:
    lim = schema.limits
    limits = [
        "| limit | value |",
        "|---|---|",
        f"| joints per board | {lim['max_joints']} |",
        f"| host line, before its terminator | {lim['max_host_line']} bytes |",
        f"| board line, terminator and CRC included | {lim['max_board_line']} bytes |",
        f"| joint name | {lim['max_joint_name']} characters |",
        f"| retransmission history | {lim['seq_history']} accepted frames |",
        f"| seq | {lim['seq_min']}–{lim['seq_max']} |",
        f"| CRC | {lim['crc_digits']} hex digits |",
        f"| hello nonce | {lim['nonce_digits']} hex digits |",
    ]
    commands = ["| command | arguments | read-only | unframed | what it does |", "|---|---|---|---|---|"]
    for c in schema.commands:
        commands.append(
            f"| [`{c.name}`](#{c.name}) | {('`' + _md(c.args) + '`') if c.args else '—'} | "
            f"{'yes' if c.read_only else ''} | {'yes' if c.unframed else ''} | {_md(c.summary)} |"
        )
    status = ["| key | meaning |", "|---|---|"]
    for s in schema.status_keys:
        meaning = s["meaning"]
        if s["key"] == "bf":
            meaning += ": " + ", ".join(
                f"bit {b} `{n}`" + (f" ({d})" if d else "") for b, n, _c, d in schema.bits["board_faults"]["values"]
            )
        status.append(f"| `{s['key']}` | {_md(meaning)} |")
    names = ",".join(f["name"] for f in schema.joint_fields)
    joint = [f"Joint group `name:{names}`:", "", "| # | value | unit / values |", "|---|---|---|"]
    for i, f in enumerate(schema.joint_fields, 1):
        meaning = f["meaning"]
        if f["enum"]:
            meaning = ", ".join(f"`{n}`" for n, _ in schema.enums[f["enum"]]["values"])
        if f["bits"]:
            meaning += ": " + ", ".join(
                f"bit {b} `{n}`" + (f" ({d})" if d else "") for b, n, _c, d in schema.bits[f["bits"]]["values"]
            )
        joint.append(f"| {i} | {f['name']} | {_md(meaning)} |")
    errors = ["| code | meaning | reply seq | seq advances |", "|---|---|---|---|"]
    for e in schema.errors:
        errors.append(f"| `{e['name']}` | {_md(e['meaning'])} | {e['reply_seq']} | {e['advances']} |")
    compact = [
        f"Header ({schema.compact_header_bytes} bytes), then one group per joint "
        f"({schema.compact_joint_bytes} bytes each):",
        "",
        "| part | offset | field | type | scale | meaning |",
        "|---|---|---|---|---|---|",
    ]
    for part, group in (("header", schema.compact_header), ("joint", schema.compact_joint)):
        for f in group:
            meaning = f["meaning"] + ("; wraps" if f["wraps"] else "")
            if f["bits"]:
                meaning += ": " + ", ".join(f"bit {b} `{n}`" for b, n, _c, _d in schema.bits[f["bits"]]["values"])
            compact.append(
                f"| {part} | {f['offset']} | `{f['name']}` | {f['type']} | "
                f"{f['scale'] if f['scale'] != 1 else ''} | {_md(meaning)} |"
            )
    return {
        "limits": "\n".join(limits),
        "commands": "\n".join(commands),
        "status": "\n".join(status),
        "joint": "\n".join(joint),
        "errors": "\n".join(errors),
        "compact": "\n".join(compact),
    }


_BLOCK = re.compile(r"(<!-- BEGIN GENERATED: (\w+) [^>]*-->\n)(.*?)(<!-- END GENERATED: \2 -->)", re.S)


def emit_doc(schema: Schema, doc: str) -> str:
    """docs/protocol.md with every GENERATED block replaced (every table must have one)."""
    tables = doc_tables(schema)
    seen = []

    def repl(m):
        name = m.group(2)
        if name not in tables:
            raise _fail("docs", f"docs/protocol.md has a GENERATED block {name!r} the generator does not know")
        seen.append(name)
        return m.group(1) + tables[name] + "\n" + m.group(4)

    out = _BLOCK.sub(repl, doc)
    missing = [n for n in tables if n not in seen]
    if missing:
        raise _fail("docs", f"docs/protocol.md lacks the GENERATED block(s) {', '.join(missing)}")
    return out


# ---------------------------------------------------------------------------------------


def outputs(schema: Schema, doc_text: str) -> dict:
    return {
        HEADER: emit_header(schema),
        C_LIMITS: emit_c_limits(schema),
        PYTHON: emit_python(schema),
        CONFIG_LIMITS: emit_config_limits(schema),
        DOC: emit_doc(schema, doc_text),
    }


def _write_atomically(path: pathlib.Path, text: str) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.")
    try:
        with os.fdopen(fd, "w", encoding="utf-8", newline="\n") as f:
            f.write(text)
        os.replace(tmp, path)
    except BaseException:
        os.unlink(tmp)
        raise


def stale(schema_path=SCHEMA) -> list[pathlib.Path]:
    """Generated files that differ from what the schema gives (missing ones included)."""
    schema = load(schema_path)
    want = outputs(schema, DOC.read_text(encoding="utf-8"))
    return [p for p, text in want.items() if not p.exists() or p.read_text(encoding="utf-8") != text]


def run(check: bool = False, schema_path=SCHEMA, out=sys.stdout) -> int:
    missing = [p for p in (HEADER.parent, PYTHON.parent, CONFIG_LIMITS.parent, DOC) if not p.exists()]
    if missing:  # an installed wheel: the generated files belong to a checkout
        raise SchemaError(
            f"edarm-design protocol writes into a source checkout; {missing[0]} does not exist "
            f"here (run it from a clone of the repository)"
        )
    schema = load(schema_path)  # SchemaError before anything is written
    want = outputs(schema, DOC.read_text(encoding="utf-8"))
    changed = [p for p, text in want.items() if not p.exists() or p.read_text(encoding="utf-8") != text]
    rel = [str(p.relative_to(REPO)) for p in changed]
    if check:
        if changed:
            print(f"stale (run `make protocol`): {', '.join(rel)}", file=out)
            return 1
        print("protocol tables are fresh", file=out)
        return 0
    for p in changed:
        _write_atomically(p, want[p])
    print(f"wrote {', '.join(rel)}" if rel else "protocol tables already fresh", file=out)
    return 0


def main(argv: list[str] | None = None) -> int:
    import argparse

    p = argparse.ArgumentParser(prog="edarm-design protocol", description=__doc__.splitlines()[0])
    p.add_argument("--check", action="store_true", help="write nothing; exit 1 if a generated file is stale")
    p.add_argument("--schema", default=str(SCHEMA), help="schema TOML (default: %(default)s)")
    args = p.parse_args(argv)
    try:
        return run(args.check, args.schema)
    except SchemaError as exc:
        print(str(exc), file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
