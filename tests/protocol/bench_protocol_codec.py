"""Benchmark of the host codec (not a test): frames encoded and board lines parsed per second.

    .venv/bin/python tests/protocol/bench_protocol_codec.py

Prints median figures over a few rounds; a 10,000-setpoint stream needs 10,000 encodes and
10,000 parses, so the figures say how much host CPU the codec takes of such a stream.
"""

from __future__ import annotations

import statistics
import time

import edarm_protocol as P
import pathlib

GOLDEN_VECTORS = pathlib.Path(__file__).resolve().parents[1] / "golden" / "protocol_vectors.txt"


def rate(fn, n: int, rounds: int = 5) -> float:
    times = []
    for _ in range(rounds):
        t0 = time.perf_counter()
        fn(n)
        times.append(time.perf_counter() - t0)
    return n / statistics.median(times)


def main() -> int:
    golden = P.load_golden_file(GOLDEN_VECTORS)
    status_line = next(
        l for v in golden.vectors for st in v.steps for l in st.expect_lines if l.startswith(b"ok 3 tick=")
    )
    ok_line = P.with_crc(b"ok 2")

    def encode(n):
        for i in range(n):
            P.encode_frame(i % 65535 + 1, "q", 20, base=7500 + i % 100, shoulder=1000)

    def parse_ok(n):
        for _ in range(n):
            P.parse_line(ok_line)

    def parse_status(n):
        for _ in range(n):
            P.parse_line(status_line).status()

    print(f"encode q frame:          {rate(encode, 20000):10.0f} frames/s")
    print(f"parse ok reply:          {rate(parse_ok, 20000):10.0f} lines/s")
    print(f"parse + decode status:   {rate(parse_status, 5000):10.0f} lines/s ({len(status_line)} bytes, 6 joints)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
