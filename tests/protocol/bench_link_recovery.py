"""Benchmark: what the host's recovery costs on a noisy link (docs/protocol.md section 4).

Streams N frames through edarm.link (go-back-N, window 8) to the emulated board with bytes
corrupted on the wire, and prints how many frames the host transmitted per frame delivered,
next to the board's own counters. Every frame is a `qclear` (it reaches the board, so the
board's `fa` counts it: exactly-once is checked, not assumed).

    .venv/bin/python tests/protocol/bench_link_recovery.py [--frames N] [--seed S]

A recovery rule that amplifies (resend everything on every seq-less `err - E_CRC`) sends
several times N; the rule of section 4 stays within a small factor of N.
"""

from __future__ import annotations

import argparse
import sys

from edarm import link as L
import edarm_protocol as P

SCENARIOS = (
    ("1 % both ways", "serial_corrupt,rate=0.01,dir=both"),
    ("3 % host -> board", "serial_corrupt,rate=0.03,dir=rx"),
    ("3 % board -> host", "serial_corrupt,rate=0.03,dir=tx"),
    ("1 % lost both ways", "serial_drop,rate=0.01,dir=both"),
)


class LiteralRuleLink(L.Link):
    """The rule protocol version 2 first wrote down: on every seq-less `err - E_CRC`, resend
    from the oldest unacknowledged frame. Kept here only to show what it costs."""

    def _handle_reply(self, msg, pending, on_reply):
        if msg.seq is None and isinstance(msg, P.Err) and msg.code in L.SEQLESS_DAMAGE_CODES:
            if pending:
                self.stats.crc_resends += 1
                self._resend(pending)
            return
        super()._handle_reply(msg, pending, on_reply)


def run(frames: int, fault: str, seed: int, name: str, literal: bool = False) -> dict:
    from hil_sim import protocol_sim

    url = f"sim://{name}?seed={seed}"
    link = (LiteralRuleLink if literal else L.Link)(url, warn=lambda _m: None)
    link.open()
    try:
        link.handshake()
        before = link.request("status").status()
        emulator = protocol_sim.board(name)
        emulator.inject(fault)  # noise only while the stream runs
        sent0 = link.stats.frames_sent + link.stats.retransmits
        replies = []
        link.exchange(
            ((("qclear", (), i)) for i in range(frames)), on_reply=lambda tag, r: replies.append(r), timeout=600.0
        )
        sent = link.stats.frames_sent + link.stats.retransmits - sent0
        emulator.clear_faults()
        after = link.request("status").status()
    finally:
        link.close()
        protocol_sim.discard(name)
    applied = after.frames_applied - before.frames_applied
    s = link.stats
    return {
        "frames": frames,
        "sent": sent,
        "retransmits": s.retransmits,
        "crc_resends": s.crc_resends,
        "timeouts": s.timeouts,
        "go_backs": s.go_backs,
        "applied": applied,
        "board_dup": after.link["dup"] - before.link["dup"],
        "board_crc": after.link["crc"] - before.link["crc"],
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=2000)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument(
        "--literal", action="store_true", help="use the amplifying rule (resend on every seq-less E_CRC) for comparison"
    )
    args = ap.parse_args(argv)
    print(
        f"{'noise':<20} {'frames':>6} {'sent':>7} {'per frame':>9} {'crc resends':>11} "
        f"{'timeouts':>8} {'applied':>7} {'board dup':>9}"
    )
    ok = True
    for i, (label, fault) in enumerate(SCENARIOS):
        r = run(args.frames, fault, args.seed, f"recovery{i}", args.literal)
        print(
            f"{label:<20} {r['frames']:>6} {r['sent']:>7} {r['sent'] / r['frames']:>9.2f} "
            f"{r['crc_resends']:>11} {r['timeouts']:>8} {r['applied']:>7} {r['board_dup']:>9}"
        )
        ok &= r["applied"] == r["frames"]
    if not ok:
        print("FAIL: the board applied a different number of frames than were sent", file=sys.stderr)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
