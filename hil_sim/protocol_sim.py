"""pyserial URL handler `sim://NAME?seed=N&fault=SPEC&params=FILE&config=FILE&log=FILE&homed=0|1&fidelity=SPEC`.

Plant fidelity options can also be given one by one: `sim://x?backlash_counts=8&backlash_counts.base=0`.

    import hil_sim.protocol_sim            # registers the scheme with pyserial
    port = serial.serial_for_url("sim://demo?seed=3", timeout=0.5)

The port is an in-process emulator in lockstep virtual time: time advances only while the
host waits (read / read_until / readline with a timeout, flush, sleep, or an in_waiting
poll that finds nothing, which lets one control period pass). `port.clock()` gives the
virtual seconds; `port.sleep(s)` waits in virtual time; `port.emulator` is the Emulator
(fault injection API, plant state). The same NAME within one process is the same board:
it survives close and reopen, so a 1200-baud touch followed by a reconnect works like the
Due's native port. Options only take effect when a NAME is first opened.
"""

from __future__ import annotations

import threading
import urllib.parse

import serial
from serial.serialutil import PortNotOpenError, SerialBase, SerialException, SerialTimeoutException

from .emulator import Emulator, SimError
from .params import FIDELITY_KEYS, parse_fidelity_spec

if "hil_sim" not in serial.protocol_handler_packages:
    serial.protocol_handler_packages.append("hil_sim")

# A read with timeout=None waits at most this long in virtual time (a board that never
# answers must not hang the host forever).
BLOCKING_READ_LIMIT_S = 60.0
MAX_IDLE_BOARDS = 4  # closed boards kept for reconnects before the oldest is dropped


class SimUrlError(SerialException, ValueError):
    """A malformed sim:// URL or option (a ValueError, so hosts can tell bad usage from a
    missing port)."""


_boards: dict[str, Emulator] = {}
_open_count: dict[str, int] = {}
_lock = threading.RLock()


def board(name: str) -> Emulator | None:
    """The emulator behind sim://NAME, if one exists in this process."""
    return _boards.get(name)


def discard(name: str) -> None:
    with _lock:
        emu = _boards.pop(name, None)
        _open_count.pop(name, None)
        if emu is not None:
            emu.close()


def discard_all() -> None:
    for name in list(_boards):
        discard(name)


def _parse_url(url: str):
    parts = urllib.parse.urlsplit(url)
    if parts.scheme != "sim":
        raise SimUrlError(f"expected a URL sim://NAME[?seed=N&fault=SPEC...], got {url!r}")
    name = (parts.netloc + parts.path).strip("/")
    # The unnamed board (plain `sim://`) is homed at start, so that one-shot commands such as
    # `edarm --port sim:// move base=1000 --wait` work; a named board boots un-homed, like the Due.
    opts = {"seed": None, "faults": [], "params": None, "config": None, "log": None, "homed": not name, "fidelity": {}}
    name = name or "default"
    for key, value in urllib.parse.parse_qsl(parts.query, keep_blank_values=True):
        if key == "seed":
            try:
                opts["seed"] = int(value)
            except ValueError:
                raise SimUrlError(f"{url}: seed={value!r} is not an integer") from None
        elif key == "fault":
            opts["faults"].append(value)
        elif key in ("params", "config", "log"):
            opts[key] = value or None
        elif key == "fidelity":
            try:
                opts["fidelity"].update(parse_fidelity_spec(value))
            except ValueError as exc:
                raise SimUrlError(f"{url}: {exc}") from None
        elif key.partition(".")[0] in FIDELITY_KEYS:
            try:
                opts["fidelity"][key] = float(value)
            except ValueError:
                raise SimUrlError(f"{url}: {key}={value!r} is not a number") from None
        elif key == "homed":
            if value not in ("0", "1"):
                raise SimUrlError(f"{url}: homed={value!r} must be 0 or 1")
            opts["homed"] = value == "1"
        else:
            raise SimUrlError(
                f"{url}: unknown option {key!r} (options: seed, fault, params, config, log, homed, "
                f"fidelity, or a fidelity option: {', '.join(FIDELITY_KEYS)})"
            )
    return name, opts


def _get_or_create(name: str, opts) -> Emulator:
    with _lock:
        emu = _boards.get(name)
        if emu is not None:
            return emu
        idle = [n for n in _boards if not _open_count.get(n)]
        while len(idle) >= MAX_IDLE_BOARDS:
            discard(idle.pop(0))
        try:
            emu = Emulator(
                opts["config"],
                opts["params"],
                seed=opts["seed"],
                faults=opts["faults"],
                log_path=opts["log"],
                fidelity=opts["fidelity"],
            )
            if opts["homed"]:
                emu.home_at_start()
        except SimError as exc:
            raise SerialException(f"sim://{name}: {exc}") from None
        _boards[name] = emu
        return emu


class Serial(SerialBase):
    """Serial port backed by an in-process emulated board (virtual time)."""

    def open(self):
        if self._port is None:
            raise SerialException("Port must be configured before it can be used.")
        if self.is_open:
            raise SerialException("Port is already open.")
        self.name, opts = _parse_url(self._port)
        self.emulator = _get_or_create(self.name, opts)
        with _lock:
            _open_count[self.name] = _open_count.get(self.name, 0) + 1
        self.is_open = True
        if self._dtr_state:
            self.emulator.host_open()

    def close(self):
        if not self.is_open:
            return
        self.is_open = False
        with _lock:
            _open_count[self.name] = max(0, _open_count.get(self.name, 1) - 1)
        self.emulator.host_close(baudrate=self._baudrate)

    def _reconfigure_port(self):
        pass  # baud rate matters only for the 1200-baud touch, checked when DTR drops

    # -- virtual time -----------------------------------------------------------------
    def clock(self) -> float:
        return self._emu().clock()

    def sleep(self, seconds: float) -> None:
        self._emu().advance(seconds)

    def _emu(self) -> Emulator:
        if not self.is_open:
            raise PortNotOpenError()
        return self.emulator

    def _timeout_s(self):
        return BLOCKING_READ_LIMIT_S if self._timeout is None else self._timeout

    # -- data -------------------------------------------------------------------------
    @property
    def in_waiting(self):
        emu = self._emu()
        if emu.in_waiting == 0:
            emu.run(1)  # a poll that finds nothing lets one control period pass
        return emu.in_waiting

    @property
    def out_waiting(self):
        return self._emu().pending_to_board

    def read(self, size=1):
        emu = self._emu()
        if size <= 0:
            return b""
        return emu.read(size, timeout_s=self._timeout_s())

    def read_until(self, expected=serial.LF, size=None):
        return self._emu().read_until(expected, size=size, timeout_s=self._timeout_s())

    def readline(self, size=-1):
        return self.read_until(serial.LF, None if size is None or size < 0 else size)

    def readlines(self, hint=-1):
        lines = []
        while True:
            line = self.readline()
            if not line:
                return lines
            lines.append(line)

    def write(self, data):
        """Like a blocking CDC write: while the host's output buffer is full, (virtual)
        time passes until the board takes bytes; write_timeout bounds the wait
        (SerialTimeoutException, as pyserial raises), write_timeout=0 returns what fit."""
        emu = self._emu()
        data = serial.to_bytes(data)
        if self._write_timeout == 0:
            return emu.host_write(data)
        n = emu.write_blocking(data, timeout_s=self._write_timeout)
        if n < len(data):
            raise SerialTimeoutException("Write timeout")
        return n

    def flush(self):
        """Wait (virtual time) until the board has taken every byte written."""
        emu = self._emu()
        limit = emu.tick + emu.ticks_for(self._write_timeout if self._write_timeout else 10.0)
        while emu.pending_to_board and emu.tick < limit and emu.state == "running":
            emu.run(1)

    def reset_input_buffer(self):
        self._emu().host_read()

    def reset_output_buffer(self):
        self._emu().discard_pending()

    def _update_dtr_state(self):
        if not self.is_open:
            return
        if self._dtr_state:
            self.emulator.host_open()
        else:
            self.emulator.host_close(baudrate=self._baudrate)

    def _update_rts_state(self):
        pass

    def _update_break_state(self):
        pass

    @property
    def cts(self):
        return True

    @property
    def dsr(self):
        return True

    @property
    def ri(self):
        return False

    @property
    def cd(self):
        return True
