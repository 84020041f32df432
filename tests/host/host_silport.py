"""Test fixture: the firmware's own protocol + board code (SIL library) behind a pyserial-like
port, with a virtual clock and seeded byte faults. No plant: encoders stay where the test puts
them. Used for link tests that must not wait for the full emulator (hil_sim); end-to-end tests
use the emulator's sim:// URL.
"""

from __future__ import annotations

import ctypes
import random

from hil_sim import sil_abi

BYTES_PER_TICK = 64  # like the emulator's native-USB model: one 64-byte packet per 1 ms

Sensors, Actuators = sil_abi.Sensors, sil_abi.Actuators


def load_sil():
    """The SIL library (make -C firmware sil), typed and layout-checked by hil_sim.sil_abi."""
    return sil_abi.load_sil()


class SilPort:
    """Just enough of serial.Serial for edarm.link: write, read, in_waiting, timeout, clock."""

    def __init__(self, lib, boot_id=0x1234ABCD, seed=1, corrupt=0.0, drop=0.0):
        self.lib = lib
        self.sil = lib.edarm_sil_create(boot_id, 0)
        assert self.sil, "no free SIL slot"
        self.period = float(lib.edarm_sil_sample_period())
        self.ticks = 0
        self.timeout = 0.002
        self.rng = random.Random(seed)
        self.corrupt = corrupt
        self.drop = drop
        self.to_board = bytearray()
        self.to_host = bytearray()
        self.sensors = Sensors()
        self.sensors.host_connected = 1
        self.actuators = Actuators()
        self.buf = ctypes.create_string_buffer(4096)
        self.is_open = True

    def reset(self, boot_id: int) -> None:
        """The board restarts (reset button): new boot id, sequence numbers start over."""
        self.lib.edarm_sil_destroy(self.sil)
        self.sil = self.lib.edarm_sil_create(boot_id, 3)
        assert self.sil, "no free SIL slot"
        self.to_board.clear()

    def clock(self) -> float:
        return self.ticks * self.period

    def _fault(self, data: bytes) -> bytes:
        if not (self.corrupt or self.drop):
            return data
        out = bytearray()
        for b in data:
            x = self.rng.random()
            if x < self.drop:
                continue
            if x < self.drop + self.corrupt:
                b ^= 1 << self.rng.randrange(8)
            out.append(b)
        return bytes(out)

    def tick(self) -> None:
        if self.to_board:
            chunk = bytes(self.to_board[:BYTES_PER_TICK])
            n = self.lib.edarm_sil_receive(self.sil, chunk, len(chunk))
            del self.to_board[:n]
        self.lib.edarm_sil_tick(self.sil, ctypes.byref(self.sensors), ctypes.byref(self.actuators))
        n = self.lib.edarm_sil_transmit(self.sil, self.buf, BYTES_PER_TICK)
        if n:
            self.to_host += self._fault(self.buf.raw[:n])
        self.ticks += 1

    # pyserial surface -------------------------------------------------------------------
    def write(self, data: bytes) -> int:
        self.to_board += self._fault(bytes(data))
        return len(data)

    @property
    def in_waiting(self) -> int:
        return len(self.to_host)

    def read(self, size: int = 1) -> bytes:
        waited = 0
        limit = max(1, int(round(self.timeout / self.period)))
        while len(self.to_host) < size and waited < limit:
            self.tick()
            waited += 1
        out = bytes(self.to_host[:size])
        del self.to_host[:size]
        return out

    def close(self) -> None:
        if self.is_open:
            self.lib.edarm_sil_destroy(self.sil)
            self.is_open = False
