"""protocol/protocol.toml is the one source of the protocol's facts: the generated C++ header,
the generated Python tables and the spec's tables are fresh, agree with each other and with
the golden vectors, and the joint limit reaches the SIL ABI and the config loader only
through generated files."""

from __future__ import annotations

import pathlib
import re
import subprocess
import sys

import pytest

import edarm_protocol as P
from edarm_protocol import tables as T
from edarm_codegen import protocol_tables as G

GOLDEN_VECTORS = pathlib.Path(__file__).resolve().parents[1] / "golden" / "protocol_vectors.txt"

REPO = pathlib.Path(__file__).resolve().parents[2]
HEADER = REPO / "firmware" / "core" / "generated" / "protocol_tables.h"


@pytest.fixture(scope="module")
def schema():
    return G.load()


@pytest.fixture(scope="module")
def golden():
    return P.load_golden_file(GOLDEN_VECTORS)


# ---- freshness ----------------------------------------------------------------------------


def test_generated_files_are_fresh():
    """Stale header, Python tables or spec tables = fail (like the gains header)."""
    assert G.stale() == [], "run: make protocol"


def test_check_command_reports_fresh():
    res = subprocess.run(
        [sys.executable, "-m", "edarm_codegen.cli", "protocol", "--check"], capture_output=True, text=True, cwd=REPO
    )
    assert res.returncode == 0, res.stdout + res.stderr
    assert "fresh" in res.stdout


def test_same_schema_same_bytes(schema):
    doc = G.DOC.read_text(encoding="utf-8")
    assert G.outputs(schema, doc) == G.outputs(G.load(), doc)


# ---- a bad schema is refused with a message naming the problem, and nothing is written ----

BAD_SCHEMAS = [
    (lambda s: s.replace('name = "E_SEQ"', 'name = "E_CRC"'), "error 'E_CRC' appears twice"),
    (
        lambda s: s.replace('bit = 5, name = "CURRENT_LIMITED"', 'bit = 0, name = "CURRENT_LIMITED"'),
        "bits.joint_flags: bit 0 appears twice",
    ),
    (lambda s: s.replace("max_joints = 6", "max_joints = 9"), "joint masks are 8 bits"),
    (lambda s: s.replace('name = "qclear"', 'name = "q clear"'), "must be a lower-case word"),
    (lambda s: s.replace("max_board_line = 800", 'max_board_line = "800"'), "limits.max_board_line: must be int"),
    (
        lambda s: s.replace('[[status_keys]]\nkey = "tick"', '[[status_keys]]\nkeys = "tick"'),
        "status_keys[0]: unknown key(s) keys",
    ),
    (
        lambda s: s + '\n[[commands]]\nname = "x"\nargs = ""\nmin_args = 0\nunframed = true\nsummary = ""\n',
        "only a read-only command may be accepted unframed",
    ),
]


@pytest.mark.parametrize("edit,message", BAD_SCHEMAS, ids=[m for _, m in BAD_SCHEMAS])
def test_bad_schema_is_refused_naming_the_problem(tmp_path, edit, message):
    bad = tmp_path / "protocol.toml"
    bad.write_text(edit(G.SCHEMA.read_text(encoding="utf-8")), encoding="utf-8")
    before = {p: p.read_bytes() for p in G.outputs(G.load(), G.DOC.read_text(encoding="utf-8"))}
    with pytest.raises(G.SchemaError, match=re.escape(message)):
        G.run(schema_path=bad)
    assert {p: p.read_bytes() for p in before} == before, "a bad schema wrote a file"
    res = subprocess.run(
        [sys.executable, "-m", "edarm_codegen.protocol_tables", "--schema", str(bad)],
        capture_output=True,
        text=True,
        cwd=REPO,
    )
    assert res.returncode == 2 and message in res.stderr


# ---- the generated C++ agrees with the generated Python ----------------------------------


def _cxx_strings(header: str, array: str) -> list:
    body = re.search(rf"{array}\[[^\]]*\] = \{{(.*?)\}};", header, re.S).group(1)
    return re.findall(r'"([^"]*)"|\b0\b', body)


def test_cxx_error_enum_and_names_match_python():
    header = HEADER.read_text()
    enum = header[header.index("enum class ErrorCode") :]
    enum = enum[: enum.index("};")]
    assert re.findall(r"//\s*(E_[A-Z_]+)", enum) == list(T.ERROR_CODES)
    assert _cxx_strings(header, "kErrorNames")[1:] == list(T.ERROR_CODES)


def test_cxx_enums_bits_and_commands_match_python():
    header = HEADER.read_text()
    assert _cxx_strings(header, "kControllerKindNames") == list(T.CONTROLLERS)
    assert _cxx_strings(header, "kHomingStateNames") == list(T.HOMING_STATES)
    assert _cxx_strings(header, "kResetCauseNames") == list(T.RESET_CAUSES)
    for array, table in (
        ("kJointFaultNames", T.JOINT_FAULTS),
        ("kBoardFaultNames", T.BOARD_FAULTS),
        ("kJointFlagNames", T.JOINT_FLAGS),
    ):
        names = _cxx_strings(header, array)
        assert len(names) == 16
        assert {1 << i: n for i, n in enumerate(names) if n} == table, array
    specs = re.findall(r'\{"([a-z_]+)", (\d+), (\w+), ([\w |]+)\},', header)
    assert [s[0] for s in specs] == list(T.COMMANDS)
    for name, lo, hi, flags in specs:
        assert T.COMMAND_ARGS[name] == (int(lo), None if hi == "kAnyArgs" else int(hi))
        assert ("kCommandReadOnly" in flags) == (name in T.READ_ONLY_COMMANDS)
        assert ("kCommandUnframed" in flags) == (name in T.UNFRAMED_COMMANDS)
    keys = re.findall(r'\{" ?([a-z]+)=", ([01])\}', header)
    assert [k for k, _ in keys] == list(T.STATUS_KEYS + T.LINK_KEYS)
    assert tuple(k for k, h in keys if h == "1") == T.HEX_STATUS_KEYS
    for name in ("kMaxJoints", "kMaxHostLine", "kMaxBoardLine", "kSeqHistory", "kNonceDigits"):
        py = {
            "kMaxJoints": T.MAX_JOINTS,
            "kMaxHostLine": T.MAX_HOST_LINE,
            "kMaxBoardLine": T.MAX_BOARD_LINE,
            "kSeqHistory": T.SEQ_HISTORY,
            "kNonceDigits": T.NONCE_DIGITS,
        }[name]
        assert re.search(rf"\b{name} = (\d+);", header).group(1) == str(py)


# ---- ... and with what the board actually writes (golden vectors, run by the C++ tests) ---


def test_help_lists_the_schema_commands(golden):
    helps = [
        line for v in golden.vectors for st in v.steps for line in st.expect_lines if line.startswith(b"ok - commands=")
    ]
    assert helps, "a golden vector shows the help reply"
    for line in helps:
        assert P.parse_line(line).fields["commands"].split(",") == list(T.COMMANDS)


def test_status_lines_carry_the_schema_keys_in_order(golden):
    seen = 0
    for v in golden.vectors:
        for st in v.steps:
            for line in st.expect_lines:
                parsed = P.parse_line(line)
                if isinstance(parsed, (P.Ok, P.Telemetry)) and "tick" in getattr(parsed, "fields", {"tick": 0}):
                    body = line.rsplit(b"*", 1)[0].decode().split(" ")
                    keys = [w.split("=")[0] for w in body if "=" in w]
                    assert keys == list(T.STATUS_KEYS + T.LINK_KEYS), line
                    groups = [w for w in body if ":" in w]
                    assert all(len(g.split(":")[1].split(",")) == len(T.JOINT_FIELDS) for g in groups)
                    seen += 1
    assert seen >= 5


def test_error_lines_use_schema_codes_and_board_names(golden):
    for v in golden.vectors:
        for st in v.steps:
            for line in st.expect_lines:
                parsed = P.parse_line(line)
                if isinstance(parsed, P.Err):
                    assert parsed.code in T.ERROR_CODES, line
                if isinstance(parsed, P.Fault):
                    table = T.BOARD_FAULTS if parsed.scope == "board" else T.JOINT_FAULTS
                    assert parsed.name in table.values(), line


# ---- the joint limit has one source: protocol.toml, and every copy is generated ----------


def test_every_holder_of_the_joint_limit_takes_the_generated_value():
    """The C ABI, the emulator's ctypes binding and the config loader read the generated
    number; none states it by hand."""
    limits_h = G.C_LIMITS.read_text(encoding="utf-8")
    assert re.search(r"#define EDARM_MAX_JOINTS (\d+)", limits_h).group(1) == str(T.MAX_JOINTS)
    sil = (REPO / "firmware" / "sil" / "edarm_sil.h").read_text(encoding="utf-8")
    assert '#include "../core/generated/board_limits.h"' in sil
    assert "#define EDARM_SIL_MAX_JOINTS EDARM_MAX_JOINTS" in sil
    from edarm_config import schema as config_schema
    from hil_sim import sil_abi

    assert config_schema.MAX_JOINTS == sil_abi.MAX_JOINTS == T.MAX_JOINTS


# Where a hand-written board joint limit would look like one: the names the board's limit goes
# by (MAX_JOINTS, EDARM_MAX_JOINTS, EDARM_SIL_MAX_JOINTS, kMaxJoints) given a literal number.
_HAND_LIMIT = re.compile(
    r"^\s*(?:#define\s+(?:EDARM_(?:SIL_)?)?MAX_JOINTS\s+\d|MAX_JOINTS\s*(?::[^=]*)?=\s*\d"
    r"|static const \w+ kMaxJoints\s*=\s*\d)",
    re.M,
)
_GENERATED = {G.HEADER, G.C_LIMITS, G.PYTHON, G.CONFIG_LIMITS}
# edarm.robots (the other manipulators) has chains of its own length: not the board's fact.
_OTHER_FACTS = (REPO / "host" / "edarm" / "robots",)


def _tree_sources():
    for folder in ("config", "protocol", "firmware", "hil_sim", "host", "tools", "tests", "benchmarks"):
        for path in (REPO / folder).rglob("*"):
            if (
                path.suffix in (".py", ".h", ".c", ".cpp", ".ino")
                and "build" not in path.parts
                and not any(root in path.parents for root in _OTHER_FACTS)
            ):
                yield path


def test_no_file_states_the_joint_limit_by_hand():
    hand = [
        str(p.relative_to(REPO))
        for p in _tree_sources()
        if p not in _GENERATED and _HAND_LIMIT.search(p.read_text(encoding="utf-8", errors="replace"))
    ]
    assert not hand, f"joint limit written by hand (take it from the generated tables): {hand}"


def test_the_hand_limit_scan_can_fail():
    assert _HAND_LIMIT.search("MAX_JOINTS = 6  # one bridge each")
    assert _HAND_LIMIT.search("#define EDARM_SIL_MAX_JOINTS 6")
    assert _HAND_LIMIT.search("static const uint8_t kMaxJoints = 6;")
    assert not _HAND_LIMIT.search("#define EDARM_SIL_MAX_JOINTS EDARM_MAX_JOINTS")
    assert not _HAND_LIMIT.search("#define KIN_MAX_JOINTS 8")
    assert any(_HAND_LIMIT.search(p.read_text(encoding="utf-8")) for p in _GENERATED if p.suffix != ".md")


def test_sil_reset_causes_number_like_the_schema():
    sil = (REPO / "firmware" / "sil" / "edarm_sil.h").read_text()
    enum = re.search(r"enum edarm_reset_cause \{(.*?)\}", sil, re.S).group(1)
    numbered = {name.lower(): int(v) for name, v in re.findall(r"EDARM_RESET_(\w+) = (\d+)", enum)}
    assert numbered == {name: i for i, name in enumerate(T.RESET_CAUSES)}


def test_spec_tables_list_every_code_and_key():
    spec = G.DOC.read_text(encoding="utf-8")
    table = re.findall(r"^\|\s*`(E_[A-Z_]+)`\s*\|", spec, re.M)
    assert table == list(T.ERROR_CODES)
    for cmd in T.COMMANDS:
        assert re.search(rf"^### `{cmd}`", spec, re.M), f"docs/protocol.md has no section for `{cmd}`"


def test_generator_outside_a_checkout_refuses_and_writes_nothing(monkeypatch, tmp_path):
    """From an installed wheel the generated files' folders do not exist: a clear refusal."""
    monkeypatch.setattr(G, "DOC", tmp_path / "docs" / "protocol.md")
    with pytest.raises(G.SchemaError, match="source checkout"):
        G.run(check=False)
    assert not (tmp_path / "docs").exists()
