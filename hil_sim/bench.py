"""`edarm-sim bench`: lockstep real-time factor of the whole arm under ADRC.

The board is homed (not timed), then every joint follows a sinusoid at 70 % of its
configured speed limit, streamed as 20 ms timed setpoints (`q`) through the protocol while
the board sends compact telemetry (`T` lines, 50 Hz by default; up to the board's 200 Hz with
--telemetry-hz) that the in-process host collects and decodes. The figure is the simulated time of that phase over its wall time: firmware
core + plant + link + the host's protocol work (frame encoding, reply and telemetry
handling), all on one core. The host's trajectory (the setpoints' values) is planned before
the timed phase, as a streaming application plans its path before it streams it: the figure
is the emulator's and the link's, not a planner's.

Bulk, lazy host side: the host reads whatever arrived since the last call and does not
split it into lines; it counts the `ok` replies (they come in order) and reads the queue's
free slots from the last one, and keeps the raw bytes; telemetry is decoded once at the
end, vectorised (edarm_protocol.decode_compact), and every line's CRC is checked then.
"""

from __future__ import annotations

import binascii
import math
import re
import time
import zlib

import edarm_protocol as P

from .client import InProcessHost
from .emulator import Emulator, SimError

SEGMENT_MS = 20
SPEED_FRACTION = 0.7
AMPLITUDE_FRACTION = 0.3
TELEMETRY_HZ = 50  # as the bench always streamed; `--telemetry-hz 200` for the board maximum
TELEMETRY_FORMAT = "compact"
KEEP_QUEUED = 48  # setpoints kept ahead of the board (of the queue's 64)
REFILL_AT = 16  # top the queue up when this few are left (the board runs the rest meanwhile)
READ_EVERY_S = 0.1  # the host reads at least this often, and before its input buffer is half full

_TELEM_JOINT = re.compile(rb" [a-z_]+:(-?\d+),-?\d+,(-?\d+),")
_TELEM_QD = re.compile(rb" qd=(\d+)")
_LINE_T = re.compile(rb"^(T [^\n]*)\n", re.M)  # complete lines only
_LINE_TEXT_T = re.compile(rb"^(t [^\n]*)\n", re.M)
COMPACT_HEADER_CHARS = P.COMPACT_HEADER_BYTES // 3 * 4
_FIELDS = [f for f, *_ in P.COMPACT_HEADER]
QUEUE_WAITING_AT = sum(int(d[-1]) for _f, d, _s in P.COMPACT_HEADER[: _FIELDS.index("queue_waiting")])  # byte offset
assert P.COMPACT_HEADER_BYTES % 3 == 0, "the header must be whole base64 quads"
_LAST_FREE = re.compile(rb"\nok \d+ free=(\d+)")


def _field_int(line: bytes, key: bytes) -> int:
    i = line.index(key) + len(key)
    j = i
    while j < len(line) and 48 <= line[j] <= 57:
        j += 1
    return int(line[i:j])


class QFrameEncoder:
    """`q` frames for a fixed joint list, byte-identical to edarm_protocol.encode_frame(seq,
    "q", SEGMENT_MS, **targets) (tests/sim checks), without its per-word validation: the
    bench's own integers need none. One %-format and one CRC per frame."""

    def __init__(self, names):
        self.names = list(names)
        self._template = b"%d q " + str(SEGMENT_MS).encode() + b" " + b" ".join(n.encode() + b"=%d" for n in self.names)

    def __call__(self, seq: int, targets) -> bytes:
        body = self._template % (seq, *targets)  # %d refuses a non-integer
        return body + b"*%08X\n" % (zlib.crc32(body) & 0xFFFFFFFF)


def decode_telemetry(lines) -> tuple[int, int]:
    """Bulk decode of raw readable `t` telemetry lines: CRC checked, then (max |position -
    reference| over every joint and line, max setpoints waiting). A corrupt line is an error
    here: the emulated link does not corrupt unless a serial fault says so, and the bench
    injects none."""
    max_error = max_waiting = 0
    for line in lines:
        star = line.rfind(b"*")
        if star < 0 or b"%08X" % (zlib.crc32(line[:star]) & 0xFFFFFFFF) != line[star + 1 : star + 9]:
            raise SimError(f"bench: telemetry line with a bad CRC: {line[:60]!r}")
    blob = b"\n".join(lines)
    for pos, ref in _TELEM_JOINT.findall(blob):
        max_error = max(max_error, abs(int(pos) - int(ref)))
    for qd in _TELEM_QD.findall(blob):
        max_waiting = max(max_waiting, int(qd))
    return max_error, max_waiting


def decode_compact_telemetry(lines, names=()) -> dict:
    """Compact `T` lines -> the figures the bench reports, vectorised: lines, max |position -
    reference| over every joint and line, max setpoints waiting, skipped lines (the board's
    own count, and gaps in the tick sequence). A bad CRC is an error (SimError)."""
    try:
        data = P.decode_compact(lines, names)
    except ValueError as exc:
        raise SimError(f"bench: {exc}") from None
    tick = data["tick"]
    out = {"lines": int(tick.size), "max_error": 0, "max_waiting": 0, "skipped": 0, "tick_gaps": 0}
    if tick.size == 0:
        return out
    import numpy as np

    joints = [v for k, v in data.items() if isinstance(v, dict)]
    out["max_error"] = int(max(np.abs(j["position"] - j["reference"]).max() for j in joints)) if joints else 0
    out["max_waiting"] = int(data["queue_waiting"].max())
    out["skipped"] = int((data["telemetry_skipped"][-1] - data["telemetry_skipped"][0]) % 65536)
    steps = np.diff(tick)
    out["tick_gaps"] = int(np.count_nonzero(steps > steps.min())) if steps.size else 0
    return out


def run_bench(
    duration_s: float,
    *,
    seed: int = 0,
    params=None,
    config=None,
    log_path=None,
    faults=(),
    fidelity=None,
    telemetry_hz: int = TELEMETRY_HZ,
    telemetry_format: str = TELEMETRY_FORMAT,
) -> dict:
    if not duration_s > 0:
        raise SimError(f"bench --duration must be > 0, got {duration_s:g}")
    if telemetry_format not in ("compact", "text"):
        raise SimError(f"bench --telemetry-format must be compact or text, got {telemetry_format!r}")
    if not 0 < int(telemetry_hz) <= 1_000_000:
        raise SimError(
            f"bench --telemetry-hz must be > 0 (the host follows the queue by telemetry), got {telemetry_hz}"
        )
    emu = Emulator(config, params, seed=seed, log_path=log_path, faults=faults, fidelity=fidelity)
    try:
        return _run(emu, duration_s, int(telemetry_hz), telemetry_format)
    finally:
        emu.close()


def _plan(emu: Emulator, start: dict, count: int) -> list:
    """`count` setpoints (one target per joint each) chasing a sinusoid per joint around the
    middle of its soft limits, within the firmware's speed and acceleration rules for streamed
    segments (the first segments start from rest at the park pose)."""
    cfg = emu.config
    plan = []
    for k, j in enumerate(cfg.joints):
        lo, hi = j.soft_limits
        amp = AMPLITUDE_FRACTION * (hi - lo)
        omega = SPEED_FRACTION * j.motion.max_speed_cps / amp
        plan.append((j.name, 0.5 * (lo + hi), amp, omega, 2 * math.pi * k / len(cfg.joints)))
    seg = SEGMENT_MS / 1000.0
    last = dict(start)
    speed = {j.name: 0.0 for j in cfg.joints}  # of the last segment sent, counts/s
    vmax = {j.name: 0.95 * j.motion.max_speed_cps for j in cfg.joints}
    dv_max = {j.name: 0.9 * j.motion.max_accel_cps2 * seg for j in cfg.joints}

    def target(name, center, amp, omega, phase, t):
        want = center + amp * math.sin(omega * t + phase)
        v = max(-vmax[name], min(vmax[name], (want - last[name]) / seg))
        # from rest the board allows half the change (its previous "segment" has no duration)
        dv = dv_max[name] if t > seg * 1.5 else 0.5 * dv_max[name]
        v = max(speed[name] - dv, min(speed[name] + dv, v))
        new = int(round(last[name] + v * seg))
        speed[name] = (new - last[name]) / seg
        last[name] = new
        return new

    out = []
    for i in range(1, count + 1):
        t = i * seg
        out.append(tuple(target(name, c, a, w, ph, t) for name, c, a, w, ph in plan))
    return [name for name, *_ in plan], out


def _run(emu: Emulator, duration_s: float, telemetry_hz: int, telemetry_format: str) -> dict:
    host = InProcessHost(emu)
    emu.host_open()
    hello = host.request("hello")
    if not isinstance(hello, P.Hello):
        raise SimError("bench: the board did not answer hello")
    depth = hello.queue_capacity
    keep = min(KEEP_QUEUED, depth)
    refill = min(REFILL_AT, keep // 2)
    names = emu.names
    wall = time.perf_counter()
    try:
        host.home()
    except SimError as exc:
        raise SimError(f"bench: {exc}") from None
    homing_wall = time.perf_counter() - wall
    homing_sim = emu.clock()
    compact = telemetry_format == "compact"
    reply = host.request("telem", telemetry_hz, telemetry_format)
    if not isinstance(reply, P.Ok):
        raise SimError(f"bench: telem {telemetry_hz} {telemetry_format} refused: {reply}")
    status = host.request("status").status()
    start = {js.name: js.reference for js in status.joints}
    seg_ticks = emu.ticks_for(SEGMENT_MS / 1000.0)
    # what the board sends per second: telemetry lines plus one acknowledgement per setpoint
    line_bytes = (
        4 * -(-(P.COMPACT_HEADER_BYTES + len(names) * P.COMPACT_JOINT_BYTES) // 3) + 12
        if compact
        else 100 + 60 * len(names)
    )
    per_s = telemetry_hz * line_bytes + 24 * 1000.0 / SEGMENT_MS
    read_ticks = max(1, emu.ticks_for(min(READ_EVERY_S, 0.5 * emu.params.host_buffer_bytes / per_s)))
    joint_names, plan = _plan(emu, start, int(math.ceil(duration_s * 1000.0 / SEGMENT_MS)) + keep + 2)

    t0_sim = emu.clock()
    wall = time.perf_counter()
    cpu = time.process_time()
    native0 = emu.native_wall_s
    frame = QFrameEncoder(joint_names)
    queued = 0
    sent = 0
    acked = 0
    chunks = []  # every byte the board sent, kept raw (lazy: decoded after the run)
    partial = b""  # the start of a line whose end has not arrived yet
    while emu.clock() - t0_sim < duration_s:
        in_flight = sent - acked
        if queued + in_flight <= refill:
            batch = []
            while queued + (sent - acked) < keep:
                host.seq = P.next_seq(host.seq)
                batch.append(frame(host.seq, plan[sent]))
                sent += 1
            emu.write_blocking(b"".join(batch))
        # run while the board still has more than `refill` segments ahead, in one native call
        ahead = queued + (sent - acked)
        emu.run(max(1, min((ahead - refill) * seg_ticks - 1, read_ticks)))
        data = emu.host_read()
        if not data:
            if sent - acked:
                raise SimError("bench: the board stopped answering")
            continue
        chunks.append(data)
        # complete lines only (a line cut by the read waits for its end); replies come in
        # order, one per q frame: count them. The setpoints still waiting come from the newer
        # of the last reply's free slots and the last telemetry line's count (the only line
        # decoded now).
        view = partial + data
        cut = view.rfind(b"\n") + 1
        view, partial = b"\n" + view[:cut], view[cut:]
        n_ok = view.count(b"\nok ")
        acked += n_ok
        last_ok = view.rfind(b"\nok ") if n_ok else -1
        last_t = view.rfind(b"\nT " if compact else b"\nt ")
        if last_t > last_ok:
            line = view[last_t + 1 : view.index(b"\n", last_t + 1)]
            if compact:
                # the header is the first 12 bytes = 16 base64 characters (CRC checked later)
                queued = binascii.a2b_base64(line[2 : 2 + COMPACT_HEADER_CHARS])[QUEUE_WAITING_AT]
            else:
                queued = _field_int(line, b" qd=")
        elif last_ok >= 0:
            m = _LAST_FREE.match(view, last_ok)
            if m is not None:
                queued = depth - int(m.group(1))
        if b"\nerr " in view or b"\nfault " in view:
            for line in view.split(b"\n"):
                parsed = P.parse_line(line + b"\n") if line.startswith((b"err ", b"fault ")) else None
                if isinstance(parsed, P.Err):
                    raise SimError(f"bench: setpoint refused: {parsed}")
                if isinstance(parsed, P.Fault):
                    host.faults.append(f"{parsed.scope} {parsed.name}")
    blob = b"\n" + b"".join(chunks)
    if telemetry_format == "compact":
        lines = _LINE_T.findall(blob, 1)
        tel = decode_compact_telemetry(lines, names)
    else:
        lines = _LINE_TEXT_T.findall(blob, 1)
        max_error, max_waiting = decode_telemetry(lines)
        tel = {
            "lines": len(lines),
            "max_error": max_error,
            "max_waiting": max_waiting,
            "skipped": None,
            "tick_gaps": None,
        }
    cpu_s = time.process_time() - cpu
    wall_s = time.perf_counter() - wall
    host.telemetry += tel["lines"]
    native_s = emu.native_wall_s - native0
    sim_s = emu.clock() - t0_sim
    final = host.request("status").status()
    return {
        "simulated_s": round(sim_s, 6),
        "wall_s": round(wall_s, 6),
        "realtime_factor": round(sim_s / wall_s, 1) if wall_s > 0 else float("inf"),
        # the same by this process's CPU time: less sensitive to other load on the machine
        "cpu_s": round(cpu_s, 6),
        "realtime_factor_cpu": round(sim_s / cpu_s, 1) if cpu_s > 0 else float("inf"),
        # the same phase counting only the native runner (firmware core + plant + link):
        # the rest of wall_s is the in-process host's Python protocol handling
        "board_only_realtime_factor": round(sim_s / native_s, 1) if native_s > 0 else float("inf"),
        "native_wall_s": round(native_s, 6),
        "joints": len(names),
        "sample_period_s": emu.dt,
        "ticks": int(round(sim_s / emu.dt)),
        "setpoints_sent": sent,
        "telemetry_hz": telemetry_hz,
        "telemetry_format": telemetry_format,
        "telemetry_lines": host.telemetry,
        # lines the board skipped for lack of TX room during the timed phase (its tskip
        # counter); gaps: lines whose tick distance to the previous one is longer than the rest
        "telemetry_skipped": tel["skipped"] if tel["skipped"] is not None else final.link.get("tskip"),
        "telemetry_tick_gaps": tel["tick_gaps"],
        "max_tracking_error_counts": tel["max_error"],
        # setpoints waiting on the board as telemetry saw them (the host keeps `keep_queued` ahead)
        "max_queue_waiting": tel["max_waiting"],
        "keep_queued": keep,
        "faults": host.faults + [f"{js.name} {n}" for js in final.joints for n in js.fault_names],
        "homing_simulated_s": round(homing_sim, 3),
        "homing_wall_s": round(homing_wall, 6),
        "overruns": final.overruns,
    }


def reply_latency(emu: Emulator, host: InProcessHost, frames: int = 100) -> dict:
    """Acknowledgement latency of `q` frames sent one per segment (what a streaming host does),
    in virtual milliseconds from the host's write to the reply's last byte in the host's
    buffer, with whatever telemetry is on. The board must be homed and at rest; each frame
    holds every joint where its reference is (no motion). Returns {"p50_ms", "max_ms",
    "frames"}."""
    names = emu.names
    status = host.request("status").status()
    hold = [js.reference for js in status.joints]
    frame = QFrameEncoder(names)
    seg_ticks = emu.ticks_for(SEGMENT_MS / 1000.0)
    waits = []
    for _ in range(frames):
        emu.host_read()  # drained: the reply is the frame's own
        host.seq = P.next_seq(host.seq)
        want = b"ok %d " % host.seq
        t0 = emu.tick
        emu.write_blocking(frame(host.seq, hold))
        while True:
            line = emu.read_until(b"\n", timeout_s=1.0)
            if not line:
                raise SimError("bench: no reply to a q frame within 1 s")
            if line.startswith(want):
                break
            if line.startswith(b"err "):
                raise SimError(f"bench: q refused: {line!r}")
        waits.append(emu.tick - t0)
        emu.run(max(1, t0 + seg_ticks - emu.tick))
    waits.sort()
    ms = emu.dt * 1000.0
    return {"p50_ms": round(waits[len(waits) // 2] * ms, 3), "max_ms": round(waits[-1] * ms, 3), "frames": frames}


def link_figures(
    telemetry_hz: int | None = None, frames: int = 100, seconds: float = 2.0, seed: int = 0, config=None, params=None
) -> dict:
    """The link at `telemetry_hz` (default: the board's maximum, hello's tmax) for each
    telemetry format, on a homed board at rest: `q`
    acknowledgement latency (telemetry off, compact, text), and the telemetry lines, the
    board's skipped count and the tick gaps over `seconds` of virtual time with the host
    reading every 10 ms."""
    emu = Emulator(config, params, seed=seed)
    try:
        host = InProcessHost(emu)
        emu.host_open()
        hello = host.request("hello")
        telemetry_hz = int(telemetry_hz or hello.telemetry_max_hz)
        host.home()
        out = {"telemetry_hz": telemetry_hz, "off": {"latency": reply_latency(emu, host, frames)}}
        for fmt in ("compact", "text"):
            emu.host_read()
            host.request("telem", telemetry_hz, fmt)
            skipped0 = int(host.request("status").status().link["tskip"])
            chunks, end = [], emu.clock() + seconds
            while emu.clock() < end:
                emu.run(emu.ticks_for(0.01))
                chunks.append(emu.host_read())
            skipped = int(host.request("status").status().link["tskip"]) - skipped0  # over the window
            latency = reply_latency(emu, host, frames)
            host.request("telem", 0)
            blob = b"\n" + b"".join(chunks)
            lines = (_LINE_T if fmt == "compact" else _LINE_TEXT_T).findall(blob, 1)
            ticks = (
                [int(d) for d in P.decode_compact(lines)["tick"]]
                if fmt == "compact"
                else [P.parse_line(line).tick for line in lines]
            )
            gaps = sum(1 for a, b in zip(ticks, ticks[1:]) if b - a > round(1.0 / (telemetry_hz * emu.dt)))
            out[fmt] = {
                "lines": len(lines),
                "line_bytes": len(lines[0]) + 1 if lines else 0,
                "skipped": skipped,
                "tick_gaps": gaps,
                "latency": latency,
            }
        return out
    finally:
        emu.close()
