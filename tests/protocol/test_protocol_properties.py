"""Property tests of the host codec (edarm_protocol) with hypothesis: the encoder puts on
the wire only what the board reads as the same words, and the line parser never raises.

hypothesis is a dev dependency (pyproject): it searches inputs and shrinks a failure to a
minimal example, which hand-written random loops do not. Seeded by its database-free
derandomize mode so that every run sees the same examples (deterministic tests).
"""

from __future__ import annotations

import re

import pytest

hypothesis = pytest.importorskip("hypothesis", reason="pip install hypothesis (a dev dependency: make venv)")
from hypothesis import given, settings, strategies as st  # noqa: E402

import edarm_protocol as P  # noqa: E402

SETTINGS = settings(derandomize=True, max_examples=400, deadline=None, database=None)

# Words the board reads: printable ASCII without space and '*'.
WORD_ALPHABET = st.characters(min_codepoint=0x21, max_codepoint=0x7E, blacklist_characters="*")
ANY_TEXT = st.text(max_size=40)


# ---- the cases an independent client found -------------------------------------------


def test_parse_line_of_text_outside_latin1_does_not_raise():
    assert isinstance(P.parse_line("€"), P.Unframed)
    assert isinstance(P.parse_line("ok 1*00000000€"), P.Unframed)


@pytest.mark.parametrize("token", ["1_0", " 1", "١", "+1", "0x1", "1.0", "65536", "0"])
def test_only_plain_digits_in_range_are_a_seq(token):
    parsed = P.parse_line(P.with_crc(f"ok {token}".encode()))
    assert isinstance(parsed, P.Unframed), parsed


@pytest.mark.parametrize("field", ["tick=1_0", "qf=+4", "bf=1f", "qa=٣"])
def test_status_numbers_use_the_wire_grammar(field):
    good = P.parse_line(
        P.with_crc(b"ok 1 tick=0 bf=0 ovr=0 qf=4 qd=0 qa=0 fa=0 crc=0 seqe=0 dup=0 long=0 rdrop=0 tskip=0")
    )
    assert isinstance(good, P.Ok) and good.status().tick == 0
    key = field.split("=")[0]
    text = re.sub(rf"\b{key}=[^ ]+", field, good.raw.decode().rsplit("*", 1)[0])
    bad = P.parse_line(P.with_crc(text.encode("utf-8")))
    if not isinstance(bad, P.Unframed):  # non-ASCII is refused as a whole line already
        with pytest.raises(ValueError):
            bad.status()


@pytest.mark.parametrize("seq", [True, False, 1.0, "1", 0, 65536])
def test_encode_frame_refuses_a_seq_that_is_not_an_int_in_range(seq):
    with pytest.raises(P.ProtocolError):
        P.encode_frame(seq, "stop")


@pytest.mark.parametrize("word", ["st\x01op", "stop\x7f", "a\tb", "\x00", "caf\u00e9", "x*y", ""])
def test_encode_frame_refuses_control_bytes_and_non_ascii(word):
    with pytest.raises(P.ProtocolError):
        P.encode_frame(1, "move", word)


# ---- properties --------------------------------------------------------------------------


@SETTINGS
@given(st.binary(max_size=200))
def test_parse_line_never_raises_on_bytes(data):
    P.parse_line(data)
    P.parse_line(P.with_crc(data.replace(b"\n", b"").replace(b"*", b"")))


@SETTINGS
@given(ANY_TEXT)
def test_parse_line_never_raises_on_text(text):
    P.parse_line(text)
    P.parse_line(text + "*00000000")


@SETTINGS
@given(
    st.sampled_from(["ok", "err", "hello", "t", "fault", "event"]),
    st.lists(st.text(WORD_ALPHABET, min_size=1, max_size=12), max_size=8),
)
def test_parse_line_never_raises_on_intact_lines_of_any_words(kind, words):
    P.parse_line(P.with_crc(" ".join([kind] + words).encode("ascii")))


@SETTINGS
@given(
    st.one_of(st.integers(-5, 70000), st.booleans()),
    st.text(WORD_ALPHABET, min_size=1, max_size=10),
    st.lists(
        st.one_of(
            st.integers(-(2**31), 2**31 - 1), st.text(max_size=12), st.floats(allow_nan=True, allow_infinity=True)
        ),
        max_size=6,
    ),
)
def test_encode_frame_gives_a_frame_the_board_reads_back_or_refuses(seq, command, args):
    try:
        frame = P.encode_frame(seq, command, *args)
    except P.ProtocolError:
        return
    assert frame.endswith(b"\n") and len(frame) <= P.MAX_HOST_LINE + 1
    line = frame[:-1]
    assert all(0x20 <= b <= 0x7E for b in line), frame
    body, crc = P.split_crc(line)
    assert crc == P.crc32(body) and body.count(b"*") == 0
    words = body.decode("ascii").split(" ")
    assert all(words), "no empty word (the board splits on runs of spaces)"
    assert words[0] == str(seq) and re.fullmatch(r"[1-9][0-9]*", words[0]) and not isinstance(seq, bool)
    assert words[1] == command
    assert len(words) == 2 + len(args)
    for word, arg in zip(words[2:], args):
        if isinstance(arg, float):
            assert float(word) == pytest.approx(arg, rel=1e-6)
        else:
            assert word == str(arg)


@SETTINGS
@given(st.integers(0, 70000))
def test_seq_of_board_lines(n):
    parsed = P.parse_line(P.with_crc(f"ok {n}".encode()))
    if P.SEQ_MIN <= n <= P.SEQ_MAX:
        assert isinstance(parsed, P.Ok) and parsed.seq == n
    else:
        assert isinstance(parsed, P.Unframed)
