"""`edarm-sim bench`'s fast host paths produce and accept exactly what the protocol module does."""

import pytest

import edarm_protocol as P
from hil_sim.bench import QFrameEncoder, decode_compact_telemetry, decode_telemetry
from hil_sim.emulator import SimError


def test_sim_bench_q_frames_are_byte_identical_to_encode_frame():
    names = ["base", "shoulder", "elbow", "wrist_pitch", "wrist_roll", "gripper"]
    enc = QFrameEncoder(names)
    for seq, targets in (
        (1, [0] * 6),
        (9999, [7500, -3, 1700, 2250, 3115, 750]),
        (123, [15000, 3700, 0, 1, 6230, 1500]),
    ):
        assert enc(seq, targets) == P.encode_frame(seq, "q", 20, **dict(zip(names, targets)))


def test_sim_bench_decodes_telemetry_in_bulk_and_checks_the_crc():
    body = (
        b"t tick=5 bf=0 ovr=0 qf=60 qd=4 qa=0 fa=0 crc=0 seqe=0 dup=0 long=0 rdrop=0 tskip=0 "
        b"base:100,120,97,0.100,0.10,adrc,homed,0,3 elbow:-5,0,2,0.000,0.00,adrc,homed,0,1"
    )
    line = P.with_crc(body)
    assert P.parse_line(line + b"\n").queue_waiting == 4
    assert decode_telemetry([line, line]) == (7, 4)  # |-5 - 2| = 7; qd = 4
    bad = line[:-1] + (b"0" if line[-1:] != b"0" else b"1")
    with pytest.raises(SimError, match="bad CRC"):
        decode_telemetry([line, bad])


def test_sim_bench_decodes_compact_telemetry_in_bulk_and_checks_the_crc():
    import base64
    import struct

    def line(tick, pos, ref, qd, skipped):
        rec = struct.pack("<IHHHBB", tick, 0, 0, skipped, qd, 2)
        rec += struct.pack("<iihhHBB", pos, ref, 0, 0, 0, 1, 1 | 5 << 3) + struct.pack("<iihhHBB", 0, 3, 0, 0, 0, 1, 1)
        return P.with_crc(b"T " + base64.b64encode(rec))

    lines = [line(5, 100, 97, 4, 0), line(10, 100, 100, 6, 0), line(20, 100, 100, 6, 2)]
    r = decode_compact_telemetry(lines, ["base", "elbow"])
    assert r == {"lines": 3, "max_error": 3, "max_waiting": 6, "skipped": 2, "tick_gaps": 1}
    bad = lines[0][:-1] + (b"0" if lines[0][-1:] != b"0" else b"1")
    with pytest.raises(SimError, match="bad CRC"):
        decode_compact_telemetry([lines[1], bad])
