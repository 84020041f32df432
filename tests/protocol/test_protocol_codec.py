"""The Python codec (edarm_protocol) against the golden vectors and the spec.

The C++ side runs the same vectors in firmware/tests/test_protocol.cpp; here every host
line of the vectors must be what encode_frame() produces, and every board line must parse
into the right typed object.
"""

from __future__ import annotations

import importlib.util
import pathlib
import random
import re
import subprocess
import sys

import pytest

import edarm_protocol as P

REPO = pathlib.Path(__file__).resolve().parents[2]
GOLDEN = REPO / "tests" / "golden" / "protocol_vectors.txt"
SPEC = REPO / "docs" / "protocol.md"


@pytest.fixture(scope="module")
def golden() -> P.GoldenFile:
    return P.load_golden_file(GOLDEN)


def bitwise_crc(data: bytes) -> int:
    """Straight from the definition (CRC-32/ISO-HDLC: reflected poly 0xEDB88320, LSB first,
    init 0xFFFFFFFF, final xor 0xFFFFFFFF)."""
    crc = 0xFFFFFFFF
    for b in data:
        crc ^= b
        for _ in range(8):
            crc = (crc >> 1) ^ 0xEDB88320 if crc & 1 else crc >> 1
    return crc ^ 0xFFFFFFFF


def board_lines(golden):
    for v in golden.vectors:
        yield from v.boot_lines
        for st in v.steps:
            yield from st.expect_lines


# ---- CRC and frames ---------------------------------------------------------------------


def test_crc_check_value_and_definition():
    assert P.crc32(b"123456789") == 0xCBF43926
    assert P.crc32(b"") == 0
    rng = random.Random(3)
    for n in range(0, 200, 7):
        data = bytes(rng.randrange(256) for _ in range(n))
        assert P.crc32(data) == bitwise_crc(data)
        assert P.crc32(data[n // 2 :], P.crc32(data[: n // 2])) == P.crc32(data)  # chainable
    assert P.with_crc(b"2 stop") == b"2 stop*%08X" % bitwise_crc(b"2 stop")
    assert P.CRC_DIGITS == 8 and P.PROTOCOL_VERSION == 2


def test_protocol_1_lines_carry_no_version_2_crc():
    # a version-1 line (4-digit CRC-16 suffix) carries no version-2 CRC
    assert isinstance(P.parse_line(b"ok 2*7291"), P.Unframed)
    assert P.split_crc(b"2 move base=1000*5B07") == (b"2 move base=1000*5B07", None)


def test_encode_frame_reproduces_every_intact_golden_frame(golden):
    checked = 0
    for v in golden.vectors:
        for st in v.steps:
            if st.kind != "send" or not st.data.endswith(b"\n"):
                continue
            line = st.data.rstrip(b"\r\n")
            body, crc = P.split_crc(line)
            if crc is None or crc != P.crc32(body) or len(line) > P.MAX_HOST_LINE or line[-8:] != line[-8:].upper():
                continue  # damaged, too long or lower-case hex (accepted, never written)
            tok = body.decode("ascii").split(" ")
            if not tok[0].isdigit() or not P.SEQ_MIN <= int(tok[0]) <= P.SEQ_MAX or len(tok) < 2:
                continue
            if body.decode("ascii") != " ".join(tok) or "" in tok:
                continue  # extra spaces: not what the encoder writes
            assert P.encode_frame(int(tok[0]), tok[1], *tok[2:]) == line + b"\n", v.name
            checked += 1
    assert checked > 100


def test_longest_frame_of_the_shipped_config_fits_the_line():
    """With 8 CRC digits, the longest command the host can send for the shipped joints (a
    six-joint `q` or `move`, highest seq and duration, every value -2147483648) still fits."""
    from edarm_config import load_config

    names = [j.name for j in load_config().joints]
    worst = {name: -(2**31) for name in names}
    for frame in (P.encode_frame(P.SEQ_MAX, "q", 65535, **worst), P.encode_frame(P.SEQ_MAX, "move", **worst)):
        assert len(frame) - 1 <= P.MAX_HOST_LINE, frame


def test_encode_frame_keyword_joints_and_numbers():
    assert P.encode_frame(2, "move", base=1000, shoulder=-5) == P.encode_frame(2, "move", "base=1000", "shoulder=-5")
    line = P.encode_frame(3, "pd", "base", 0.008, 0.015)
    assert line.startswith(b"3 pd base 0.008 0.015*")
    assert P.next_seq(65535) == 1 and P.next_seq(1) == 2


@pytest.mark.parametrize(
    "args",
    [
        (0, "stop"),
        (65536, "stop"),
        (1, "mo ve"),
        (1, "move", "base=1*"),
        (1, "move", ""),
        (1, "move", float("nan")),
        (1, "move", True),
        (1, "move", "x" * 200),
    ],
)
def test_encode_frame_refuses_what_the_board_would_refuse(args):
    with pytest.raises(P.ProtocolError):
        P.encode_frame(*args)


def test_encode_unframed_only_read_only_commands():
    assert P.encode_unframed("status") == b"status\n"
    with pytest.raises(P.ProtocolError):
        P.encode_unframed("move")


def test_longest_frame_accepted_is_159_bytes(golden):
    v = next(v for v in golden.vectors if v.name == "over_long_line")
    sends = [st for st in v.steps if st.kind == "send"]
    assert [len(st.data) - 1 for st in sends[-2:]] == [160, 159]
    assert P.parse_line(sends[-2].expect_lines[0]).code == "E_TOO_LONG"
    assert isinstance(P.parse_line(sends[-1].expect_lines[0]), P.Ok)


# ---- board lines -> typed objects --------------------------------------------------------


def test_every_golden_board_line_parses(golden):
    kinds = {
        "ok": P.Ok,
        "err": P.Err,
        "hello": P.Hello,
        "t": P.Telemetry,
        "T": P.CompactTelemetry,
        "fault": P.Fault,
        "event": P.Event,
    }
    n = 0
    for line in board_lines(golden):
        parsed = P.parse_line(line)
        word = line.split(b" ")[0].decode()
        assert isinstance(parsed, kinds[word]), (line, parsed)
        n += 1
    assert n > 150


def test_compact_telemetry_golden_lines_decode(golden):
    """The golden `T` lines (packed by hand from the record table) decode, one by one and
    vectorised, to the fake board's state: ticks 1, 6, 11; base and shoulder homed under
    adrc, the rest not homed; zeros elsewhere."""
    v = next(v for v in golden.vectors if v.name == "telemetry_compact")
    lines = [line for st in v.steps for line in st.expect_lines if line.startswith(b"T ")]
    assert len(lines) == 3
    names = [j.name for j in golden.fixture.joints]
    data = P.decode_compact(lines, names)
    assert data["tick"].tolist() == [1, 6, 11]
    assert data["telemetry_skipped"].tolist() == [0, 0, 0]
    assert data["base"]["homing"].tolist() == [P.HOMING_STATES.index("homed")] * 3
    assert data["elbow"]["homing"].tolist() == [0, 0, 0]
    assert data["shoulder"]["controller"].tolist() == [P.CONTROLLERS.index("adrc")] * 3
    assert data["base"]["flags"].tolist() == [1, 1, 1] and data["gripper"]["flags"].tolist() == [0, 0, 0]
    one = P.parse_line(lines[1])
    one.names = tuple(names)
    assert one.tick == 6
    assert [(j.name, j.homing, j.controller, j.flags) for j in one.joints][:3] == [
        ("base", "homed", "adrc", 1),
        ("shoulder", "homed", "adrc", 1),
        ("elbow", "not_homed", "adrc", 0),
    ]


def test_compact_telemetry_values_round_trip_and_refusals():
    """Negative and scaled values through a record packed here from the schema's table; a bad
    CRC, a truncated record and mixed lengths are refused with a message."""
    import base64
    import struct

    fmt = "<IHHHBB" + "iihhHBB" * 2
    rec = struct.pack(
        fmt,
        4_000_000_000,
        3,
        65535,
        7,
        200,
        2,
        -123456,
        -123450,
        -10000,
        32767,
        0x21,
        0x3F,
        3 | 6 << 3,
        2**31 - 1,
        -(2**31),
        1234,
        -5,
        0,
        2,
        2 | 1 << 3,
    )
    line = P.with_crc(b"T " + base64.b64encode(rec))
    d = P.decode_compact([line, line], ["a", "b"])
    assert d["tick"].tolist() == [4_000_000_000] * 2 and d["overruns"][0] == 65535
    assert d["queue_waiting"][0] == 200 and d["board_faults"][0] == 3
    a, b = d["a"], d["b"]
    assert a["position"][0] == -123456 and a["reference"][0] == -123450
    assert a["drive"][0] == -1.0 and a["current"][0] == pytest.approx(32.767)
    assert P.HOMING_STATES[a["homing"][0]] == "failed" and P.CONTROLLERS[a["controller"][0]] == "relay"
    assert b["position"][0] == 2**31 - 1 and b["reference"][0] == -(2**31)
    assert b["drive"][0] == pytest.approx(0.1234) and b["current"][0] == pytest.approx(-0.005)
    assert isinstance(P.parse_line(line), P.CompactTelemetry)
    bad = line[:-1] + (b"0" if line[-1:] != b"0" else b"1")
    assert isinstance(P.parse_line(bad), P.Corrupt)
    with pytest.raises(ValueError, match="bad CRC"):
        P.decode_compact([bad])
    short = P.with_crc(b"T " + base64.b64encode(rec[:-3]))
    with pytest.raises(ValueError, match="bytes"):
        P.decode_compact([short])
    with pytest.raises(ValueError, match="different lengths"):
        P.decode_compact([line, short])


def test_compact_telemetry_crc_checked_on_every_line_of_a_batch():
    """The batch CRC check (all lines at once) still names a bad line anywhere in the batch,
    and refuses a CRC written in lowercase hex (the protocol's is uppercase)."""
    import base64

    lines = [P.with_crc(b"T " + base64.b64encode(bytes([k, 7, 3, 1]) + bytes(8))) for k in range(40)]  # no joints
    assert P.decode_compact(lines)["tick"].size == 40
    for k in (0, 17, 39):
        bad = list(lines)
        bad[k] = bad[k][:-1] + (b"0" if bad[k][-1:] != b"0" else b"1")
        with pytest.raises(ValueError, match="bad CRC"):
            P.decode_compact(bad)
    k = next(i for i, x in enumerate(lines) if any(c in b"ABCDEF" for c in x[-8:]))
    lower = list(lines)
    lower[k] = lower[k][:-8] + lower[k][-8:].lower()
    with pytest.raises(ValueError, match="bad CRC"):
        P.decode_compact(lower)


def test_error_lines_use_known_codes(golden):
    seen = set()
    for line in board_lines(golden):
        p = P.parse_line(line)
        if isinstance(p, P.Err):
            assert p.code in P.ERROR_CODES, line
            assert p.meaning == P.ERROR_CODES[p.code]
            seen.add(p.code)
    # the vectors exercise the protocol's own codes and the board's refusals
    assert {
        "E_CRC",
        "E_SEQ",
        "E_TOO_LONG",
        "E_SYNTAX",
        "E_UNKNOWN",
        "E_JOINT",
        "E_RANGE",
        "E_NOT_HOMED",
        "E_FAULT",
        "E_ESTOP",
        "E_QUEUE_FULL",
        "E_VALUE",
    } <= seen


def test_hello_fields_match_fixture(golden):
    fx = golden.fixture
    hello = P.parse_line(golden.vectors[0].boot_lines[0])
    assert isinstance(hello, P.Hello) and hello.seq is None
    assert hello.firmware == fx.fields["fw"]
    assert hello.protocol == P.PROTOCOL_VERSION
    assert hello.boot_id == int(fx.fields["boot"], 16)
    assert hello.reset_cause == fx.fields["reset"] and hello.reset_cause in P.RESET_CAUSES
    assert hello.config_hash == fx.fields["config"]
    assert hello.sample_period_s == pytest.approx(int(fx.fields["period_us"]) * 1e-6)
    assert hello.telemetry_max_hz == int(fx.fields["tmax"])
    assert hello.queue_capacity == int(fx.fields["queue"])
    assert hello.joints == tuple(j.name for j in fx.joints)


def test_status_and_telemetry_decode(golden):
    v = next(v for v in golden.vectors if v.name == "status_after_move")
    ok = P.parse_line(v.steps[-1].expect_lines[0])
    st = ok.status()
    assert st.frames_applied == 1 and st.queue_free == 4 and st.board_faults == 0
    base = st.joint("base")
    assert (base.position, base.target, base.reference) == (0, 1000, 1000)
    assert base.controller == "adrc" and base.homing == "homed" and base.homed and not base.moving
    assert [j.name for j in st.joints] == [j.name for j in golden.fixture.joints]
    t = next(v for v in golden.vectors if v.name == "telemetry_rate")
    tel = P.parse_line(t.steps[2].expect_lines[0])
    assert isinstance(tel, P.Telemetry) and tel.tick == 1
    assert set(tel.link) == set(P.LINK_KEYS)
    dup = next(v for v in golden.vectors if v.name == "duplicate_status_is_answered_fresh")
    assert P.parse_line(dup.steps[-1].expect_lines[0]).status().link["dup"] == 1


def test_fault_and_event_lines(golden):
    lines = [P.parse_line(l) for l in board_lines(golden)]
    faults = {(f.scope, f.name) for f in lines if isinstance(f, P.Fault)}
    assert ("base", "STALL") in faults and ("board", "ESTOP") in faults
    assert all(name in P.JOINT_FAULTS.values() or name in P.BOARD_FAULTS.values() for _, name in faults)
    events = {(e.name,) + e.args for e in lines if isinstance(e, P.Event)}
    assert {
        ("home", "elbow", "done"),
        ("home", "gripper", "failed"),
        ("idle", "base"),
        ("watchdog", "hold"),
        ("watchdog", "resume"),
    } <= events


def test_any_single_byte_change_is_detected(golden):
    """CRC-32 catches every burst of up to 32 bits, so no damaged line parses as data."""
    rng = random.Random(11)
    samples = list(dict.fromkeys(board_lines(golden)))[:60]
    for line in samples:
        for i in range(len(line)):
            damaged = bytearray(line)
            damaged[i] ^= rng.randrange(1, 256)
            if bytes(damaged).upper() == line.upper() and i >= len(line) - P.CRC_DIGITS:
                continue  # a CRC digit in the other case: same value, accepted on purpose
            assert isinstance(P.parse_line(bytes(damaged)), (P.Corrupt, P.Unframed)), (line, i)


def test_parse_line_never_raises_on_noise():
    rng = random.Random(5)
    for _ in range(3000):
        n = rng.randrange(0, 120)
        data = bytes(rng.randrange(256) for _ in range(n))
        P.parse_line(data)
        # valid CRC around garbage must still not raise
        body = data.replace(b"\n", b"").replace(b"*", b"")
        P.parse_line(P.with_crc(body))


def test_unframed_and_corrupt():
    assert isinstance(P.parse_line(b"ok 1"), P.Unframed)
    good = P.encode_frame(1, "stop").rstrip(b"\n")
    assert isinstance(P.parse_line(good[:-1] + b"0" if good[-1:] != b"0" else good[:-1] + b"1"), P.Corrupt)


# ---- the spec is complete (the tables' agreement: test_protocol_tables.py) ---------------


def test_spec_is_complete():
    spec = SPEC.read_text()
    assert "DRAFT" not in spec
    for cmd in P.COMMANDS:
        assert re.search(rf"^### `{cmd}\b", spec, re.M), f"docs/protocol.md has no section for `{cmd}`"
    for key in P.STATUS_KEYS + P.LINK_KEYS:
        assert f"`{key}`" in spec, f"status field {key} undocumented"


def test_spec_examples_are_valid_frames():
    """Every frame the spec shows a person how to type carries the right CRC, except the
    ones the spec shows being refused with E_CRC; every board line it shows parses."""
    lines = SPEC.read_text().splitlines()
    frames = 0
    for i, line in enumerate(lines):
        m = re.fullmatch(r"> (\d+ [a-z][^*]*\*[0-9A-F]{8})", line)
        if not m:
            continue
        body, crc = P.split_crc(m.group(1).encode())
        refused = i + 1 < len(lines) and lines[i + 1].startswith("< err - E_CRC")
        assert (crc == P.crc32(body)) != refused, f"spec example {line!r}"
        frames += 1
    assert frames >= 15
    replies = [l[2:] for l in lines if re.fullmatch(r"< (ok|err|hello|t|fault|event) .*\*[0-9A-F]{8}", l)]
    assert len(replies) >= 15
    for r in replies:
        assert not isinstance(P.parse_line(r.encode()), (P.Corrupt, P.Unframed)), r


# ---- golden file hygiene -----------------------------------------------------------------


def test_golden_file_covers_the_required_cases(golden):
    names = [v.name for v in golden.vectors]
    assert len(names) == len(set(names))
    for required in (
        "crc_corrupted_body",
        "crc_corrupted_checksum",
        "wrong_sequence",
        "duplicate_frame_replied_not_reapplied",
        "over_long_line",
        "unknown_command",
        "out_of_range_setpoint",
        "random_burst",
        "move_happy",
    ):
        assert required in names


def test_golden_file_has_no_placeholders_left():
    spec = importlib.util.spec_from_file_location(
        "fill_golden_crcs", REPO / "tests" / "protocol" / "fill_golden_crcs.py"
    )
    fill = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(fill)
    text = GOLDEN.read_text(encoding="latin-1")
    assert fill.fill(text) == text


def test_cli_prints_a_frame():
    out = subprocess.run(
        [sys.executable, "-m", "edarm_protocol", "2", "move", "base=1000"], capture_output=True, text=True, check=True
    ).stdout
    assert out == P.encode_frame(2, "move", "base=1000").decode()
    bad = subprocess.run([sys.executable, "-m", "edarm_protocol", "0", "stop"], capture_output=True, text=True)
    assert bad.returncode == 2 and "sequence number" in bad.stderr
