"""The link against the protocol's golden vectors (tests/golden/protocol_vectors.txt).

Each vector is replayed as far as the host itself would produce it: the link must write the
golden host frames byte for byte (same seq numbering from hello, same encoding) and route
every golden board line correctly (replies to the request that caused them, telemetry into
the buffer, fault / event lines into the event list, hello into the board identity).
"""

import re

import pytest

import edarm_protocol as proto
from edarm.link import Link
import pathlib

GOLDEN_VECTORS = pathlib.Path(__file__).resolve().parents[1] / "golden" / "protocol_vectors.txt"

GOLDEN = proto.load_golden_file(GOLDEN_VECTORS)
FRAME = re.compile(rb"^(\d+) (\S+)((?: \S+)*)\*[0-9A-F]{8}\n$")


class ScriptPort:
    """Answers each host write with the board lines the vector expects after that step."""

    def __init__(self):
        self.expected_writes = []  # [(bytes, [lines])]
        self.rx = bytearray()
        self.timeout = 0.001
        self.t = 0.0
        self.mismatch = None

    def clock(self):
        return self.t

    def write(self, data):
        if not self.expected_writes:
            self.mismatch = (data, None)
            return len(data)
        want, lines = self.expected_writes.pop(0)
        if data != want:
            self.mismatch = (data, want)
            return len(data)
        for line in lines:
            self.rx += line + b"\n"
        return len(data)

    @property
    def in_waiting(self):
        return len(self.rx)

    def read(self, n=1):
        if not self.rx:
            self.t += self.timeout
            return b""
        out = bytes(self.rx[:n])
        del self.rx[:n]
        return out

    def close(self):
        pass


def producible_prefix(vector):
    """Steps from the start that the link itself would send: framed, seq counting up from 1."""
    steps, seq = [], 1
    for step in vector.steps:
        if step.kind == "tick":
            steps.append(step)
            continue
        if step.kind != "send":
            break
        m = FRAME.match(step.data)
        if not m or int(m.group(1)) != seq:
            break
        try:
            ours = proto.encode_frame(seq, m.group(2).decode(), *m.group(3).decode().split())
        except proto.ProtocolError:
            break
        if ours != step.data:  # e.g. a deliberately corrupted frame: not what a host sends
            break
        steps.append(step)
        seq += 1
    return steps


VECTORS = [v for v in GOLDEN.vectors if producible_prefix(v)]


def test_some_vectors_are_replayable():
    assert len(VECTORS) >= 15


@pytest.mark.parametrize("vector", VECTORS, ids=[v.name for v in VECTORS])
def test_link_replays_golden_vector(vector):
    port = ScriptPort()
    link = Link("golden", open_port=lambda url, baudrate: port, rto=5.0)
    link.open()
    for line in vector.boot_lines:
        port.rx += line + b"\n"
    events_before = 0
    for step in producible_prefix(vector):
        if step.kind == "tick":
            for line in step.expect_lines:
                port.rx += line + b"\n"
            n_t, n_e = len(link.telemetry), len(link.events)
            while port.rx:
                link.pump()
            kinds = [line.split(b" ")[0] for line in step.expect_lines]
            assert len(link.telemetry) - n_t == kinds.count(b"t") + kinds.count(b"T")
            assert len(link.events) - n_e == kinds.count(b"fault") + kinds.count(b"event")
            continue
        m = FRAME.match(step.data)
        command = m.group(2).decode()
        args = m.group(3).decode().split()
        port.expected_writes.append((step.data, list(step.expect_lines)))
        reply = link.request(command, *args, check=False)
        assert port.mismatch is None, f"link wrote {port.mismatch[0]!r}, golden {port.mismatch[1]!r}"
        framed = [ln for ln in step.expect_lines if getattr(proto.parse_line(ln), "seq", None) == int(m.group(1))]
        assert reply is not None and reply.raw.rstrip(b"\r\n") == framed[-1]
        if isinstance(reply, proto.Hello):
            assert link.hello is not None and link.hello.seq == int(m.group(1))
        others = [ln for ln in step.expect_lines if ln not in framed]
        events_before += sum(1 for ln in others if ln.startswith((b"fault", b"event")))
    assert len(link.events) >= events_before
    assert link.stats.retransmits == 0 and link.stats.corrupt_lines == 0


def test_every_golden_board_line_is_understood():
    """No golden board line is dropped as corrupt or unknown by the link's demultiplexer."""
    link = Link("golden", open_port=lambda url, baudrate: ScriptPort())
    n = 0
    for v in GOLDEN.vectors:
        for line in list(v.boot_lines) + [ln for s in v.steps for ln in s.expect_lines]:
            msg = proto.parse_line(line)
            if isinstance(msg, proto.Unframed):
                continue  # replies to unframed commands a person typed carry no CRC
            link._dispatch(msg)
            n += 1
    assert n > 100
    assert link.stats.corrupt_lines == 0 and link.stats.other_lines == 0
