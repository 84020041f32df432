"""Benchmark (not a test): how many damaged host frames pass the integrity check, CRC-16
(protocol version 1, 4 hex digits) against CRC-32 (version 2, 8 digits).

    .venv/bin/python tests/protocol/bench_protocol_crc_noise.py [--frames N] [--seed S]
        [--corrupt P] [--drop P]

The noise is the emulator's (docs/emulator.md, faults `serial_corrupt` and `serial_drop`):
each byte independently gets one random bit flipped with probability P_corrupt and is lost
with probability P_drop (defaults 1 % and 0.5 %, the noisy-link test's figures). The frames
are the setpoint stream of tests/host/test_host_robustness.py (`<seq> q 3 base=… elbow=…`).
The damaged byte stream is cut into lines the way the board does (at every \\n and \\r) and
each line is checked the way the board checks it (last `*`, then exactly the version's number
of hex digits, then the CRC of everything before the `*`). A line that passes but whose body is not
one of the frames sent is an undetected corruption (a hex digit of the CRC that only changed
case is not: the board accepts either case); "would apply" counts those that also parse as
a valid `q` (seq and duration in range, known joints, integer counts), i.e. would move a motor.
Seeded: the same arguments print the same figures.
"""

from __future__ import annotations

import argparse
import binascii
import math
import re
import sys
import time
import zlib

import numpy as np

JOINTS = (b"base", b"elbow")
HEX = frozenset(b"0123456789ABCDEFabcdef")
BATCH = 200_000


def crc16(body: bytes) -> int:
    return binascii.crc_hqx(body, 0xFFFF)


def crc32(body: bytes) -> int:
    return zlib.crc32(body)


VERSIONS = {1: ("CRC-16/CCITT-FALSE", 4, crc16), 2: ("CRC-32/ISO-HDLC", 8, crc32)}


def frame_bodies(first: int, n: int) -> list[bytes]:
    """The robustness test's smooth two-joint path, one `q` body per setpoint."""
    out = []
    for i in range(first, first + n):
        seq = i % 65535 + 1
        base = int(7500 + 300 * math.sin(i / 200))
        elbow = int(1700 + 100 * math.sin(i / 100))
        out.append(b"%d q 3 base=%d elbow=%d" % (seq, base, elbow))
    return out


def would_apply(line: bytes) -> bool:
    tok = line.split(b"*")[0].split()
    if len(tok) < 4 or tok[1] != b"q" or not (tok[0].isdigit() and tok[2].isdigit()):
        return False
    if not (1 <= int(tok[0]) <= 65535 and 1 <= int(tok[2]) <= 65535):
        return False
    seen = set()
    for t in tok[3:]:
        name, eq, value = t.partition(b"=")
        if not eq or name not in JOINTS or name in seen or not re.fullmatch(rb"[+-]?\d{1,10}", value):
            return False
        seen.add(name)
    return all(0x20 <= c <= 0x7E for c in line)


def damage(data: bytes, rng: np.random.Generator, p_corrupt: float, p_drop: float) -> bytes:
    a = np.frombuffer(data, dtype=np.uint8).copy()
    hit = rng.random(a.size) < p_corrupt
    a[hit] ^= np.uint8(1) << rng.integers(0, 8, int(hit.sum()), dtype=np.uint8)
    keep = rng.random(a.size) >= p_drop
    return a[keep].tobytes()


def run(version: int, frames: int, seed: int, p_corrupt: float, p_drop: float) -> dict:
    _, digits, crc = VERSIONS[version]
    rng = np.random.default_rng(seed)
    counts = {"frames": frames, "lines": 0, "damaged": 0, "passed_damaged": 0, "would_apply": 0, "examples": []}
    for first in range(0, frames, BATCH):
        bodies = frame_bodies(first, min(BATCH, frames - first))
        sent_in_order = [b + b"*" + (b"%0*X" % (digits, crc(b))) for b in bodies]
        sent = set(sent_in_order)
        noisy = damage(b"".join(f + b"\n" for f in sent_in_order), rng, p_corrupt, p_drop)
        for line in re.split(rb"[\r\n]", noisy):
            if not line:
                continue
            counts["lines"] += 1
            star = line.rfind(b"*")
            well_formed = star >= 0 and len(line) - star == 1 + digits and all(c in HEX for c in line[star + 1 :])
            if well_formed and line[:star] + line[star:].upper() in sent:
                continue  # intact (a CRC digit that only changed case has the same value)
            counts["damaged"] += 1
            if not well_formed or int(line[star + 1 :], 16) != crc(line[:star]):
                continue  # detected: the board answers E_CRC
            counts["passed_damaged"] += 1
            if would_apply(line):
                counts["would_apply"] += 1
            if len(counts["examples"]) < 3:
                counts["examples"].append(line.decode("latin-1"))
    return counts


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--frames", type=int, default=2_000_000, help="setpoint frames per version (default 2,000,000)")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--corrupt", type=float, default=0.01, help="per-byte bit-flip probability")
    ap.add_argument("--drop", type=float, default=0.005, help="per-byte loss probability")
    a = ap.parse_args(argv)
    if a.frames < 1 or not (0 <= a.corrupt <= 1 and 0 <= a.drop <= 1):
        print("bench_protocol_crc_noise: --frames must be >= 1 and the rates within 0..1", file=sys.stderr)
        return 2
    print(f"{a.frames:,} q frames per version, {a.corrupt:.2%} of bytes bit-flipped, {a.drop:.2%} lost, seed {a.seed}")
    print(
        f"{'check':22s} {'damaged lines':>14s} {'passed CRC':>11s} {'would apply':>12s} {'per 10k-setpoint stream':>24s}"
    )
    for version, (name, _, _) in VERSIONS.items():
        t0 = time.perf_counter()
        c = run(version, a.frames, a.seed, a.corrupt, a.drop)
        per_stream = c["passed_damaged"] / a.frames * 10_000
        print(
            f"{name:22s} {c['damaged']:14,d} {c['passed_damaged']:11,d} {c['would_apply']:12,d} "
            f"{per_stream:24.4f}   ({time.perf_counter() - t0:.1f} s)"
        )
        for ex in c["examples"]:
            print(f"    e.g. {ex}")
    print(
        "(a stream resends damaged frames, so it carries more frames than setpoints: the per-stream "
        "figure is a lower bound)"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
