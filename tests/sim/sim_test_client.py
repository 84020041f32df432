"""A minimal protocol client for the emulator tests: frames via edarm_protocol, time via the
port's virtual clock. Tests observe the board only through these bytes."""

from __future__ import annotations

import edarm_protocol as P


class LinkClient:
    def __init__(self, port):
        self.port = port
        self.seq = 0
        self.lines = []  # every parsed board line, in order
        self.async_lines = []
        self.keepalive_s = 0.25  # under the board's host timeout: a framed status this often
        self._last_sent = 0.0

    def clock(self) -> float:
        return self.port.clock()

    def _send(self, command, *args, **joints):
        self.seq = P.next_seq(self.seq)
        self.port.write(P.encode_frame(self.seq, command, *args, **joints))
        self._last_sent = self.clock()
        return self.seq

    def _keepalive(self):
        if self.keepalive_s and self.clock() - self._last_sent >= self.keepalive_s:
            self._send("status")

    def _read_line(self):
        self._keepalive()
        raw = self.port.readline()
        if not raw:
            return None
        parsed = P.parse_line(raw)
        self.lines.append(parsed)
        return parsed

    def request(self, command, *args, timeout=2.0, **joints):
        """Send one framed command, return its Ok/Err (async lines are kept aside)."""
        seq = self._send(command, *args, **joints)
        deadline = self.clock() + timeout
        while self.clock() < deadline:
            line = self._read_line()
            if line is None:
                continue
            if isinstance(line, (P.Ok, P.Err)) and line.seq == seq:
                return line
            self.async_lines.append(line)
        raise TimeoutError(f"no reply to {command} within {timeout} s")

    def hello(self, timeout=1.0):
        self._send("hello")
        deadline = self.clock() + timeout
        while self.clock() < deadline:
            line = self._read_line()
            if isinstance(line, P.Hello) and line.seq == self.seq:
                return line
            if line is not None:
                self.async_lines.append(line)
        raise TimeoutError("no hello reply")

    def status(self):
        reply = self.request("status")
        assert isinstance(reply, P.Ok), reply
        return reply.status()

    def wait_async(self, predicate, timeout):
        """Wait for an async line (fault / event / hello) matching predicate."""
        for line in self.async_lines:
            if predicate(line):
                self.async_lines.remove(line)
                return line
        deadline = self.clock() + timeout
        while self.clock() < deadline:
            line = self._read_line()
            if line is None:
                continue
            if predicate(line):
                return line
            self.async_lines.append(line)
        return None

    def home(self, *joints, timeout=60.0):
        reply = self.request("home", *joints)
        assert isinstance(reply, P.Ok), reply
        names = set(joints)
        done = set()
        deadline = self.clock() + timeout
        while names - done:
            left = deadline - self.clock()
            ev = self.wait_async(lambda l: isinstance(l, P.Event) and l.name == "home", max(left, 0))
            assert ev is not None, f"homing of {sorted(names - done)} did not finish"
            assert ev.args[1] == "done", ev
            done.add(ev.args[0])

    def settle(self, seconds):
        """Let virtual time pass (with keepalives), keeping what the board says."""
        end = self.clock() + seconds
        while self.clock() < end:
            self.port.sleep(min(self.keepalive_s or seconds, end - self.clock()))
            while self.port.emulator.in_waiting:
                line = self._read_line()
                if line is not None and not isinstance(line, (P.Ok, P.Err)):
                    self.async_lines.append(line)
            self._keepalive()
