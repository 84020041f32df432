"""Serial endpoints for an out-of-process host: a pseudo-terminal or a TCP socket, with
the emulator paced in real time (or a multiple of it, or as fast as possible).

On a pty the host's open/close is seen as the slave side appearing/hanging up, and the
termios speed the host set is visible from the master: closing the port at 1200 baud is
the Due's reset-to-boot-loader touch. TCP has no baud rate, so no touch over TCP.
"""

from __future__ import annotations

import errno
import fcntl
import ipaddress
import os
import select
import signal
import socket
import struct
import termios
import time
import tty

from .emulator import Emulator, SimError

CHUNK_S = 0.002  # real-time pacing granularity (wall seconds)
FREE_RUN_CHUNK_S = 0.01  # virtual seconds per loop turn when running as fast as possible
MAX_CATCH_UP_TICKS = 50  # periods run in one turn when behind the wall clock


REOPEN_GRACE_S = 0.05  # an open's own input flush arrives within this (wall) time of the open
BACKLOG_LIMIT = 4096  # bytes waiting for the host before the board's output is held back


class Endpoint:
    """Moves bytes between the emulator and a host. Output the host does not take yet
    waits in `backlog`; while it is full the emulator's host buffer fills and the board's
    writes wait, like USB flow control (nothing is dropped while the port is open)."""

    url = ""

    def __init__(self):
        self.backlog = bytearray()

    def fds(self):
        return []

    def poll(self, emu: Emulator) -> None:
        """Move host bytes into the emulator; track the host's open/close."""

    def _write(self, data: bytes) -> int:
        """Write what the host side takes now; return the count."""
        return len(data)

    def send(self, data: bytes) -> None:
        self.backlog += data
        if not self.backlog:
            return
        try:
            n = self._write(bytes(self.backlog))
        except (BlockingIOError, InterruptedError):
            n = 0
        except OSError:
            n = len(self.backlog)  # the host went away; poll() notices the close
        del self.backlog[:n]

    def room(self) -> int:
        return max(0, BACKLOG_LIMIT - len(self.backlog))

    def close(self) -> None:
        pass


class PtyEndpoint(Endpoint):
    def __init__(self):
        super().__init__()
        try:
            self.master, slave = os.openpty()
            self.path = os.ttyname(slave)
            tty.setraw(slave)
            os.close(slave)  # keep no slave fd: a hang-up then means "the host closed the port"
        except OSError as exc:
            raise SimError(f"--pty: cannot create a pseudo-terminal: {exc.strerror or exc}") from None
        os.set_blocking(self.master, False)
        # Packet mode: the master also reads "the slave flushed its input" as a status
        # byte. A host that opens the port flushes it (pyserial does, at every open), so a
        # close + reopen quicker than one poll is still seen as a new host (the Due sees
        # DTR drop and rise).
        try:
            fcntl.ioctl(self.master, termios.TIOCPKT, struct.pack("i", 1))
            self._packet = True
        except OSError:
            self._packet = False
        self.url = self.path
        self._poller = select.poll()
        self._poller.register(self.master, select.POLLIN | select.POLLHUP)
        self._open = False
        self._opened_at = 0.0
        self._fresh = False  # the open's own flush may still be pending

    def fds(self):
        # a hung-up master is always "readable": only wait on it while a host has it open
        return [self.master] if self._open else []

    def poll(self, emu: Emulator) -> None:
        events = dict(self._poller.poll(0))
        hung_up = bool(events.get(self.master, 0) & select.POLLHUP)
        if not hung_up:
            if not self._open:
                self._open = True
                self._fresh, self._opened_at = True, time.monotonic()
                emu.host_open()
            if self._fresh and time.monotonic() - self._opened_at > REOPEN_GRACE_S:
                self._fresh = False
            while True:
                room = emu.host_write_room
                if room <= 0:
                    break  # the host's output buffer is full: leave the rest in the pty (the writer blocks)
                try:
                    data = os.read(self.master, min(4096, room) + self._packet)
                except BlockingIOError:
                    break
                except OSError as exc:
                    if exc.errno == errno.EIO:
                        break
                    raise
                if not data:
                    break
                if self._packet:
                    if data[0] != termios.TIOCPKT_DATA:
                        if data[0] & termios.TIOCPKT_FLUSHREAD:
                            if not self._fresh:  # a new host opened the port since the last poll
                                self.backlog.clear()
                                emu.host_close()
                                emu.host_open()
                            self._fresh = False
                        continue
                    data = data[1:]
                self._fresh = False
                emu.host_write(data)
        else:
            # The slave keeps its termios after the last close, so a touch (open at 1200,
            # close) is seen even if it happened between two polls.
            try:
                attrs = termios.tcgetattr(self.master)
            except termios.error:
                attrs = None
            touched = attrs is not None and attrs[5] == termios.B1200
            if self._open:
                self._open = False
                self.backlog.clear()
                emu.host_close(baudrate=1200 if touched else None)
            elif touched:
                emu.enter_bootloader()
            if touched:
                attrs[4] = attrs[5] = termios.B115200  # handled: do not trigger again
                try:
                    termios.tcsetattr(self.master, termios.TCSANOW, attrs)
                except termios.error:
                    pass

    def _write(self, data: bytes) -> int:
        if not self._open:
            return len(data)  # nobody has the port open: dropped, as SerialUSB does
        return os.write(self.master, data)

    def close(self) -> None:
        try:
            os.close(self.master)
        except OSError:
            pass


def parse_host_port(text: str, allow_remote: bool) -> tuple[str, int]:
    host, sep, port_text = text.rpartition(":")
    if not sep:
        host, port_text = "127.0.0.1", text
    host = host.strip("[]") or "127.0.0.1"
    try:
        port = int(port_text)
    except ValueError:
        raise SimError(f"--tcp {text}: port {port_text!r} is not a number") from None
    if not 0 <= port <= 65535:
        raise SimError(f"--tcp {text}: port must be 0..65535")
    if host == "localhost":
        host = "127.0.0.1"
    try:
        addr = ipaddress.ip_address(host)
    except ValueError:
        raise SimError(f"--tcp {text}: {host!r} is not an IP address (use 127.0.0.1)") from None
    if not addr.is_loopback and not allow_remote:
        raise SimError(f"--tcp {text}: {host} is not a loopback address; add --allow-remote to listen on it")
    return host, port


class TcpEndpoint(Endpoint):
    """One host at a time; a connection is "port open", a disconnect is "port closed"."""

    def __init__(self, host: str, port: int):
        super().__init__()
        family = socket.AF_INET6 if ":" in host else socket.AF_INET
        self.listener = socket.socket(family, socket.SOCK_STREAM)
        self.listener.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            self.listener.bind((host, port))
            self.listener.listen(1)
        except OSError as exc:
            self.listener.close()
            raise SimError(f"--tcp {host}:{port}: cannot listen: {exc.strerror or exc}") from None
        self.listener.setblocking(False)
        h, p = self.listener.getsockname()[:2]
        self.url = f"socket://{h}:{p}" if family == socket.AF_INET else f"socket://[{h}]:{p}"
        self.client = None

    def fds(self):
        return [self.listener.fileno()] + ([self.client.fileno()] if self.client else [])

    def poll(self, emu: Emulator) -> None:
        try:
            conn, _ = self.listener.accept()
        except (BlockingIOError, InterruptedError):
            conn = None
        if conn is not None:
            if self.client is None:
                conn.setblocking(False)
                conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
                self.client = conn
                emu.host_open()
            else:
                conn.close()  # the port is busy, like a tty opened exclusively
        if self.client is None:
            return
        while True:
            room = emu.host_write_room
            if room <= 0:
                return  # the host's output buffer is full: the socket's own buffers back-pressure the client
            try:
                data = self.client.recv(min(4096, room))
            except (BlockingIOError, InterruptedError):
                return
            except OSError:
                data = b""
            if not data:
                self._drop(emu)
                return
            emu.host_write(data)

    def _drop(self, emu: Emulator) -> None:
        try:
            self.client.close()
        finally:
            self.client = None
            self.backlog.clear()
            emu.host_close()

    def _write(self, data: bytes) -> int:
        if self.client is None:
            return len(data)
        return self.client.send(data)

    def close(self) -> None:
        if self.client is not None:
            self.client.close()
        self.listener.close()


class _Stop:
    def __init__(self):
        self.requested = False

    def __call__(self, signum, frame):
        self.requested = True


def serve(emu: Emulator, endpoint: Endpoint, speed: float | None = 1.0, duration_s: float | None = None) -> int:
    """Run until SIGINT/SIGTERM or `duration_s` of virtual time. speed None = as fast as possible."""
    stop = _Stop()
    old = {s: signal.signal(s, stop) for s in (signal.SIGINT, signal.SIGTERM)}
    end_tick = None if duration_s is None else emu.tick + emu.ticks_for(duration_s)
    wall0 = time.monotonic()
    tick0 = emu.tick
    try:
        while not stop.requested:
            endpoint.poll(emu)
            if end_tick is not None and emu.tick >= end_tick:
                break
            if speed is None:
                due = emu.ticks_for(FREE_RUN_CHUNK_S)
            else:
                target = tick0 + int((time.monotonic() - wall0) * speed / emu.dt)
                due = target - emu.tick
                if due > MAX_CATCH_UP_TICKS:
                    # the machine cannot keep up: run late rather than in one huge burst
                    wall0 += (due - MAX_CATCH_UP_TICKS) * emu.dt / speed
                    due = MAX_CATCH_UP_TICKS
            if end_tick is not None:
                due = min(due, end_tick - emu.tick)
            if due > 0:
                emu.run(due)
                endpoint.send(emu.host_read(endpoint.room()))
                continue
            if endpoint.backlog:
                endpoint.send(emu.host_read(endpoint.room()))
            wait = (1 - due) * emu.dt / speed if speed else 0.0
            fds = endpoint.fds()
            try:
                select.select(fds, [], [], min(max(wait, 0.0), CHUNK_S))
            except InterruptedError:
                pass
    finally:
        for s, h in old.items():
            signal.signal(s, h)
    return 0
