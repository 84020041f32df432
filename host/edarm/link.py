"""The serial link to the board: framing via edarm_protocol, go-back-N retransmission,
telemetry demultiplexing, the hello handshake and reconnection.

Reliability model (docs/protocol.md): the board applies frames strictly in sequence order and
remembers the last 16 it applied (seq + frame CRC) with their replies, so a retransmitted frame
gets its original reply again and is never applied twice. The host therefore may keep up to
`window` (< 16) frames in flight and, on any loss, resend everything from the oldest frame
that is not known to be applied:

* an `ok`/`err` reply for seq s acknowledges s and, because of in-order application, every
  earlier frame in flight (cumulative acknowledgement; their own replies may have been lost);
* `err s E_SEQ expected=k` says frame k never arrived: resend from k ("go back"), unless k
  was already resent after the frame that drew this reply (replies come back in send order,
  so the host can tell which transmission a reply answers);
* `err - E_CRC` (no seq: the board could not trust the frame) answers the oldest
  unanswered transmission (the board answers lines in arrival order): resend from that frame
  at once, but only if that transmission is the frame's latest copy, so that one damaged
  line causes at most one resend burst (resending on every such error multiplies; the rule is
  docs/protocol.md section 4, measured by tests/protocol/bench_link_recovery.py);
* a corrupted board line (bad CRC) is dropped; if nothing answers the oldest frame within the
  retransmission timeout (adapted to the measured round trip, backed off while the board is
  silent), everything in flight is resent. The link is declared dead only when the board has
  said nothing for `dead_after` seconds.
* The number of frames in flight follows AIMD (halved on each loss, +1 per clean window):
  on a clean link it is `window`, on a noisy one each loss costs fewer resent frames.

Time comes from the port: `getattr(port, "clock", time.monotonic)`, so against the in-process
emulator every timeout runs in its virtual time (deterministic, faster than real time).
"""

from __future__ import annotations

import collections
import dataclasses
import time
import warnings
from collections.abc import Callable, Iterable

import edarm_protocol as proto
from edarm_config.errors import BoardRefused, LinkError, UsageError

DEFAULT_BAUD = 115200  # ignored by the Due's native USB port; 1200 is the reset touch
READ_POLL_S = 0.002  # one blocking read waits at most this long
DEFAULT_RTO_S = 0.1  # initial retransmission timeout (then adapted to the RTT)
MIN_RTO_S = 0.005  # floor of the adaptive timeout (USB full speed: ~1-3 ms RTT)
MAX_RTO_S = 1.0
LONG_REPLIES = ("status", "hello", "help")
LONG_REPLY_EXTRA_S = 0.03  # their replies are 150-480 bytes: allow for the transfer
# `err - CODE`: the board got a line it could not take a seq from (damaged in transit).
SEQLESS_DAMAGE_CODES = ("E_CRC", "E_SYNTAX", "E_TOO_LONG")
DEFAULT_WINDOW = 8  # frames in flight; must stay below the board's 16-entry history
MAX_TRIES = 25  # resends of the oldest frame in a row before the link is dead ...
DEAD_AFTER_S = 3.0  # ... and only if the board has not answered anything for this long
TELEMETRY_BUFFER = 1 << 17  # telemetry lines kept for record() (~11 min at 200 Hz)
MAX_PARTIAL_LINE = 2 * proto.MAX_BOARD_LINE


def open_serial(url: str, baudrate: int = DEFAULT_BAUD, timeout: float = READ_POLL_S):
    """pyserial's serial_for_url, with the emulator's sim:// scheme registered on demand.

    A device path is opened for exclusive use (pyserial's `exclusive=True`: an advisory
    flock that other edarm processes respect) and refused with "port busy (held by ...)"
    when another process has it open, flock or not (miniterm takes none): two programs
    on one port garble each other's lines.
    """
    import serial

    from .ports import busy_error, is_device_path

    if url.startswith("sim://"):
        try:
            import hil_sim.protocol_sim  # noqa: F401  (registers the sim:// handler)
        except ImportError as exc:
            raise LinkError(
                f"sim:// needs the emulator package hil_sim ({exc}); install the project with `make venv`"
            ) from exc
        if "hil_sim" not in serial.protocol_handler_packages:
            serial.protocol_handler_packages.append("hil_sim")
    options = {}
    if is_device_path(url):
        busy = busy_error(url)
        if busy:
            raise LinkError(busy)
        options["exclusive"] = True
    try:
        return serial.serial_for_url(url, baudrate=baudrate, timeout=timeout, write_timeout=2.0, **options)
    except ValueError as exc:  # a malformed URL or option (sim:// option errors are ValueErrors too)
        raise UsageError(f"bad port URL {url}: {exc}") from exc
    except OSError as exc:  # SerialException is an OSError: the port is missing or busy
        if options and "lock" in str(exc).lower():
            raise LinkError(busy_error(url, locked=True) or f"port busy: {url} is locked by another process") from exc
        raise LinkError(f"cannot open {url}: {exc}") from exc


@dataclasses.dataclass
class LinkStats:
    frames_sent: int = 0  # first transmissions
    retransmits: int = 0  # extra transmissions of frames already sent
    go_backs: int = 0  # E_SEQ-triggered resends
    timeouts: int = 0  # rto-triggered resends
    crc_resends: int = 0  # resends on the board's E_CRC report
    corrupt_lines: int = 0  # board lines with a bad CRC (dropped)
    other_lines: int = 0  # lines without a CRC or of unknown type
    telemetry_lines: int = 0
    reconnects: int = 0
    board_resets: int = 0  # boot id changed while connected

    def as_dict(self) -> dict:
        return dataclasses.asdict(self)


@dataclasses.dataclass
class _Frame:
    ordinal: int  # position in the host's send order (never wraps)
    seq: int
    data: bytes
    command: str
    tag: object = None  # caller's data (e.g. index of the setpoint)
    tries: int = 0  # transmissions
    head_tries: int = 0  # resends while it was the oldest unanswered frame
    first_sent: float = 0.0
    last_sent: float = 0.0
    last_tx: int = 0  # transmission id of the latest copy


class Link:
    """One open port to one board. Not thread-safe: one caller drives it (deterministic)."""

    def __init__(
        self,
        url: str,
        *,
        baudrate: int = DEFAULT_BAUD,
        rto: float = DEFAULT_RTO_S,
        window: int = DEFAULT_WINDOW,
        max_tries: int = MAX_TRIES,
        dead_after: float = DEAD_AFTER_S,
        reconnect_timeout: float = 10.0,
        warn: Callable[[str], None] | None = None,
        open_port: Callable = open_serial,
    ):
        if not 1 <= window < proto.SEQ_HISTORY:
            raise ValueError(f"window must be 1..{proto.SEQ_HISTORY - 1}")
        self.url = url
        self.baudrate = baudrate
        self.rto = rto
        self._last_reply_sent_at = 0.0
        self._srtt: float | None = None  # smoothed round-trip time (Jacobson/Karn)
        self._rttvar = 0.0
        self.window = window
        self.max_tries = max_tries
        self.dead_after = dead_after
        self._last_answer = 0.0  # port time of the latest framed reply
        self._silent_timeouts = 0  # timeouts in a row without any reply: backoff exponent
        self.reconnect_timeout = reconnect_timeout
        self.warn = warn or (lambda msg: warnings.warn(msg, stacklevel=3))
        self._open_port = open_port
        self.port = None
        self.clock: Callable[[], float] = time.monotonic
        self.stats = LinkStats()
        self.hello: proto.Hello | None = None  # the board's latest hello
        self.telemetry: collections.deque = collections.deque(maxlen=TELEMETRY_BUFFER)
        self.events: collections.deque = collections.deque(maxlen=1000)  # Fault / Event lines
        self.event_count = 0  # events ever received (self.events keeps the latest)
        self.on_async: Callable[[object], None] | None = None
        self._rx = bytearray()
        self._seq = 0  # last seq used
        self._ordinal = 0
        self._tx_id = 0
        self._sent_log: collections.deque = collections.deque()  # (seq, tx_id) in send order
        self._replies: collections.deque = collections.deque()  # framed replies not yet consumed
        self._unframed_hello: proto.Hello | None = None
        self.nonce: str | None = None  # nonce of the current session's hello
        self._restarted = False  # a hello with a new boot id arrived: resynchronise
        self._interrupted = False  # an exchange ended by an exception: frames of unknown fate

    # ------------------------------------------------------------------ open / close

    def open(self) -> None:
        self.port = self._open_port(self.url, baudrate=self.baudrate)
        self.clock = getattr(self.port, "clock", time.monotonic)
        self._rx.clear()

    def close(self) -> None:
        port, self.port = self.port, None
        if port is not None:
            try:
                port.close()
            except OSError:
                pass

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False

    # ------------------------------------------------------------------ bytes <-> lines

    def _write(self, data: bytes) -> None:
        try:
            self.port.write(data)
        except OSError as exc:  # port vanished (USB unplugged, board reset)
            self._reconnect(exc)
            self.port.write(data)

    def _read_some(self) -> bytes:
        try:
            n = self.port.in_waiting
            return self.port.read(n if n else 1)
        except OSError as exc:
            self._reconnect(exc)
            return b""

    def pump(self) -> int:
        """Read what the board sent (waiting at most one poll interval); returns lines seen."""
        data = self._read_some()
        if not data:
            return 0
        self._rx += data
        count = 0
        while True:
            nl = self._rx.find(b"\n")
            if nl < 0:
                if len(self._rx) > MAX_PARTIAL_LINE:  # garbage without a terminator
                    self._rx.clear()
                    self.stats.other_lines += 1
                break
            line = bytes(self._rx[:nl])
            del self._rx[: nl + 1]
            if line.strip():
                self._dispatch(proto.parse_line(line))
                count += 1
        return count

    def _dispatch(self, msg) -> None:
        if not isinstance(msg, proto.Corrupt):
            self._last_answer = self.clock()  # the board is alive: no backoff, not dead
            self._silent_timeouts = 0
        if isinstance(msg, proto.Telemetry):
            self.stats.telemetry_lines += 1
            self.telemetry.append(msg)
        elif isinstance(msg, proto.CompactTelemetry):
            # decoded later, in bulk (edarm.status.telemetry_arrays); the record carries no names
            msg.names = self.hello.joints if self.hello is not None else ()
            self.stats.telemetry_lines += 1
            self.telemetry.append(msg)
        elif isinstance(msg, (proto.Ok, proto.Err)):
            if msg.seq is None:
                # Unframed reply (to an unframed status), or E_CRC for a frame the board could
                # not trust: a hint that one of ours was corrupted (see _handle_reply).
                if isinstance(msg, proto.Ok) or msg.code in SEQLESS_DAMAGE_CODES:
                    self._replies.append(msg)
            else:
                self._replies.append(msg)
        elif isinstance(msg, proto.Hello):
            self._note_hello(msg)
            if msg.seq is not None:
                self._replies.append(msg)
            else:
                self._unframed_hello = msg
        elif isinstance(msg, (proto.Fault, proto.Event)):
            self.events.append(msg)
            self.event_count += 1
            if self.on_async:
                self.on_async(msg)
        elif isinstance(msg, proto.Corrupt):
            self.stats.corrupt_lines += 1
        else:
            self.stats.other_lines += 1

    def _note_hello(self, hello: proto.Hello) -> None:
        old = self.hello
        if old is not None and hello.boot_id != old.boot_id:
            self.stats.board_resets += 1
            self.warn(
                f"the board restarted (boot id {old.boot_id:08x} -> {hello.boot_id:08x}, "
                f"reset cause {hello.reset_cause}): position is lost, home again"
            )
            # Its sequence numbers started over: frames in flight are lost (the exchange in
            # progress fails) and the next exchange opens a new session with hello.
            self._restarted = True
        self.hello = hello

    def events_since(self, count: int) -> list:
        """Fault / Event lines received after `event_count` was `count`."""
        new = self.event_count - count
        return list(self.events)[-new:] if new > 0 else []

    def wait(self, duration: float) -> None:
        """Keep reading (telemetry, events) for `duration` seconds of port time."""
        end = self.clock() + duration
        while self.clock() < end:
            self.pump()

    # ------------------------------------------------------------------ sequence numbers

    def _next_frame(self, command: str, args: tuple, tag=None) -> _Frame:
        self._seq = proto.next_seq(self._seq)
        self._ordinal += 1
        data = proto.encode_frame(self._seq, command, *args)
        return _Frame(self._ordinal, self._seq, data, command, tag)

    def _transmit(self, frame: _Frame) -> None:
        self._tx_id += 1
        if frame.tries:
            self.stats.retransmits += 1
        else:
            self.stats.frames_sent += 1
        frame.tries += 1
        frame.last_tx = self._tx_id
        frame.last_sent = self.clock()
        if frame.tries == 1:
            frame.first_sent = frame.last_sent
        self._sent_log.append((frame.seq, self._tx_id, frame.last_sent))
        if len(self._sent_log) > 8 * proto.SEQ_HISTORY:
            self._sent_log.popleft()
        self._write(frame.data)

    def _tx_of_reply(self, seq: int) -> int:
        """Which transmission a reply for `seq` answers (replies come back in send order);
        also an RTT sample. If the reply to an earlier copy was lost this picks that earlier
        copy: conservative (a go-back may wait for the timeout instead)."""
        while self._sent_log:
            s, tx, sent_at = self._sent_log.popleft()
            if s == seq:
                self._last_reply_sent_at = sent_at
                return tx
        return 0  # older than anything remembered: a stale reply

    # ------------------------------------------------------------------ the exchange engine

    def exchange(
        self,
        source: Callable[[int], tuple | None] | Iterable,
        *,
        on_reply: Callable[[object, object], None] | None = None,
        window: int | None = None,
        timeout: float | None = None,
        resync: bool = True,
    ) -> None:
        """Send frames with go-back-N until `source` is exhausted and every frame is answered.

        source: an iterable of (command, args, tag) tuples, or a callable
        `source(in_flight) -> (command, args, tag) | None | StopIteration-sentinel` used for flow
        control: None means "nothing to send right now" (wait for replies), `Link.DONE` ends.
        on_reply(tag, reply) is called once per frame in order; reply is an Ok / Err / Hello,
        or None when a later reply acknowledged the frame but its own reply was lost.
        timeout: overall limit (port time) -> LinkError.
        """
        window = window or self.window
        self._window_limit = window
        if not callable(source):
            it = iter(source)

            def source(_n, _it=it):
                return next(_it, Link.DONE)

        if (self._restarted or self._interrupted) and resync:
            self.handshake()
        try:
            self._exchange(source, on_reply, window, timeout, resync)
        except BaseException:
            # Ctrl-C, a signal, a timeout: frames may be in flight whose fate is unknown and
            # the board's expected seq is unknown; the next exchange starts with a hello.
            self._interrupted = True
            raise

    def _exchange(self, source, on_reply, window, timeout, resync) -> None:
        pending: collections.deque[_Frame] = collections.deque()
        # Congestion window (AIMD): halve on every loss, grow by one frame per window of clean
        # replies. On a clean link it sits at `window`; on a noisy one go-back-N resends
        # fewer frames per loss (each loss costs the whole window in flight).
        self._cwnd = float(window)
        self._replies.clear()  # leftovers answer frames of an earlier exchange
        done = False
        started = self.clock()
        while True:
            while not done and len(pending) < max(1, int(self._cwnd)):
                item = source(len(pending))
                if item is Link.DONE:
                    done = True
                    break
                if item is None:
                    break
                command, args, tag = item
                frame = self._next_frame(command, tuple(args), tag)
                pending.append(frame)
                self._transmit(frame)
            if not pending:
                if done:
                    return
                self.pump()  # flow control is waiting for the board: keep reading
                if timeout is not None and self.clock() - started > timeout:
                    raise LinkError(f"timed out after {timeout:g} s waiting for the board")
                continue

            self.pump()
            if self._restarted and pending and resync:
                raise LinkError(
                    f"the board restarted while '{pending[0].command}' was in flight "
                    "(boot id changed): not known to be applied; home again"
                )
            while self._replies and pending:
                self._handle_reply(self._replies.popleft(), pending, on_reply)

            if pending:
                head = pending[0]
                now = self.clock()
                rto = self.rto + (LONG_REPLY_EXTRA_S if head.command in LONG_REPLIES else 0.0)
                # Exponential backoff while the board is silent (cable out, port closed, board
                # rebooting): keeps retrying for dead_after seconds without flooding the link.
                rto = min(MAX_RTO_S, rto * (2 ** min(self._silent_timeouts, 8)))
                if now - head.last_sent > rto:
                    silent_for = now - max(self._last_answer, head.first_sent)
                    if head.head_tries >= self.max_tries and silent_for >= self.dead_after:
                        raise LinkError(
                            f"no reply from the board to '{head.command}' after "
                            f"{head.tries} tries in {silent_for:.1f} s ({self.url})"
                        )
                    self.stats.timeouts += 1
                    self._silent_timeouts += 1
                    self._resend(pending)
                if timeout is not None and now - started > timeout:
                    raise LinkError(f"timed out after {timeout:g} s waiting for the board")

    DONE = object()

    def _handle_reply(self, msg, pending, on_reply) -> None:
        if msg.seq is None:
            if isinstance(msg, proto.Err) and msg.code in SEQLESS_DAMAGE_CODES and self._sent_log:
                # Replies come back in send order, so this one most likely answers the oldest
                # transmission not yet answered. If that is the latest copy of a frame in
                # flight, resend from it now instead of waiting for the timeout. A wrong guess
                # (an earlier reply was lost) costs one extra copy, never a double application.
                _seq, tx, _t = self._sent_log.popleft()
                for i, f in enumerate(pending):
                    if f.last_tx == tx:
                        self.stats.crc_resends += 1
                        self._resend(pending, start=i)
                        break
            return
        tx = self._tx_of_reply(msg.seq)
        by_seq = {f.seq: i for i, f in enumerate(pending)}
        if isinstance(msg, proto.Err) and msg.code == "E_SEQ":
            try:
                expected = int(msg.detail.get("expected", ""))
            except ValueError:
                return
            if expected in by_seq:
                # Frames before `expected` were applied (in-order board); acknowledge them.
                for _ in range(by_seq[expected]):
                    self._ack(pending.popleft(), None, on_reply)
                head = pending[0]
                if head.last_tx < tx:  # not resent since the frame that drew this
                    if head.head_tries >= self.max_tries:
                        raise LinkError(
                            f"the board keeps missing '{head.command}' after {head.tries} tries ({self.url})"
                        )
                    self.stats.go_backs += 1
                    self._resend(pending)
            elif expected == proto.next_seq(pending[-1].seq):
                while pending:  # everything in flight was applied
                    self._ack(pending.popleft(), None, on_reply)
            elif tx and msg.seq in by_seq:
                raise LinkError(
                    f"link out of sync: the board expects seq {expected}, the host is at "
                    f"{pending[0].seq} (was the board reset?)"
                )
            return
        if msg.seq not in by_seq:
            return  # a late duplicate of an acknowledged frame
        if tx and tx == pending[by_seq[msg.seq]].last_tx:  # answers the latest copy: a clean RTT sample
            self._rtt_sample(self.clock() - self._last_reply_sent_at)
        self._cwnd = min(float(self._window_limit), self._cwnd + 1.0 / self._cwnd)
        for _ in range(by_seq[msg.seq]):
            self._ack(pending.popleft(), None, on_reply)
        self._ack(pending.popleft(), msg, on_reply)

    def _resend(self, pending, start: int = 0) -> None:
        self._cwnd = max(1.0, self._cwnd / 2)
        pending[start].head_tries += 1
        for i in range(start, len(pending)):
            self._transmit(pending[i])

    def _ack(self, frame: _Frame, reply, on_reply) -> None:
        if on_reply is not None:
            on_reply(frame.tag, reply)

    def _rtt_sample(self, rtt: float) -> None:
        if self._srtt is None:
            self._srtt, self._rttvar = rtt, rtt / 2
        else:
            self._rttvar = 0.75 * self._rttvar + 0.25 * abs(self._srtt - rtt)
            self._srtt = 0.875 * self._srtt + 0.125 * rtt
        self.rto = min(MAX_RTO_S, max(MIN_RTO_S, self._srtt + 4 * self._rttvar))

    # ------------------------------------------------------------------ single requests

    def request(self, command: str, *args, check: bool = True, timeout: float | None = None):
        """Send one frame and return its reply (Ok / Hello); an Err raises BoardRefused when
        `check`. A reply lost but acknowledged cannot happen here (one frame in flight)."""
        result = []
        self.exchange(
            [(command, args, None)],
            on_reply=lambda _t, r: result.append(r),
            window=1,
            timeout=timeout,
            resync=command != "hello",
        )
        reply = result[0]
        if check and isinstance(reply, proto.Err):
            raise board_error(command, reply)
        return reply

    def handshake(self, timeout: float = 5.0) -> proto.Hello:
        """Framed hello with a fresh session nonce: resynchronises the board's sequence
        numbers (a new session). A retransmission of this hello (same seq, same nonce) is
        recognised by the board and does not resynchronise again (docs/protocol.md §4)."""
        self._restarted = False
        self._interrupted = False
        self.nonce = proto.new_nonce()
        started = self.clock()
        while True:
            try:
                reply = self.request("hello", self.nonce, timeout=max(self.rto * 3, timeout - (self.clock() - started)))
            except LinkError:
                if self.clock() - started >= timeout:
                    raise LinkError(
                        f"no hello from the board on {self.url} within {timeout:g} s (is the edarm firmware running?)"
                    ) from None
                continue
            if not isinstance(reply, proto.Hello):
                raise LinkError(f"unexpected reply to hello: {reply!r}")
            if reply.fields.get("nonce", self.nonce) != self.nonce:
                raise LinkError(
                    f"the hello reply carries nonce {reply.fields['nonce']}, not ours "
                    f"({self.nonce}): another host is talking to the board on {self.url}"
                )
            self._restarted = False
            self._interrupted = False
            return reply

    def unframed_hello(self, timeout: float = 2.0) -> proto.Hello:
        """Ask for hello without resynchronising (keeps the board's retransmission history)."""
        self._unframed_hello = None
        end = self.clock() + timeout
        next_ask = self.clock()
        while self.clock() < end:
            if self.clock() >= next_ask:
                self._write(proto.encode_unframed("hello"))
                next_ask = self.clock() + self.rto
            self.pump()
            if self._unframed_hello is not None:
                return self._unframed_hello
        raise LinkError(f"no hello from the board on {self.url} within {timeout:g} s")

    # ------------------------------------------------------------------ reconnection

    def _reconnect(self, exc: Exception) -> None:
        """The port vanished (USB re-enumeration, cable): reopen it and check the board.

        Same boot id: carry on (frames in flight are resent; the board's history dedups).
        New boot id: the board restarted and lost its state -> LinkError after a warning.
        """
        self.stats.reconnects += 1
        old_hello = self.hello
        self.close()
        deadline = time.monotonic() + self.reconnect_timeout
        last_error = exc
        while True:
            try:
                self.open()
                break
            except (LinkError, OSError) as again:
                last_error = again
                if time.monotonic() >= deadline:
                    raise LinkError(
                        f"lost {self.url} and it did not come back within {self.reconnect_timeout:g} s: {last_error}"
                    ) from None
                time.sleep(0.1)
        hello = self.unframed_hello(timeout=max(2.0, self.rto * 10))
        if old_hello is not None and hello.boot_id != old_hello.boot_id:
            raise LinkError(
                f"{self.url} came back but the board restarted (boot id "
                f"{old_hello.boot_id:08x} -> {hello.boot_id:08x}): commands in "
                "flight are lost; reconnect and home again"
            )


# The host only sends frames it built itself, so the board calling one malformed means it was
# damaged on the way in a way the CRC-32 missed (about 1 in 4.3e9 damaged frames): a link failure.
TRANSIT_DAMAGE_CODES = ("E_SYNTAX", "E_UNKNOWN")


def board_error(command: str, reply: proto.Err):
    detail = " ".join(f"{k}={v}" for k, v in reply.detail.items())
    if reply.code in TRANSIT_DAMAGE_CODES:
        return LinkError(
            f"'{command}' reached the board damaged ({reply.code}{' ' + detail if detail else ''}): "
            "corruption the CRC did not catch; nothing was applied for it"
        )
    return BoardRefused(
        f"board refused '{command}': {reply.code} ({reply.meaning})" + (f" {detail}" if detail else ""), code=reply.code
    )
