"""The SIL library from Python, the way the emulator uses it: the real firmware core on a
virtual clock. Checks the C ABI, the native-port behaviour (nothing sent before a host
listens), determinism, and a few supervisor paths end to end through the protocol."""

from __future__ import annotations

import ctypes
import re

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib  # type: ignore[no-redef]
import zlib

import pytest

ESTOP_AT = re.compile(rb"fault board ESTOP")
BRAKE, DRIVE, COAST = 2, 1, 0


def frame(seq: int, body: str) -> bytes:
    text = f"{seq} {body}"
    return f"{text}*{zlib.crc32(text.encode()):08X}\n".encode()


class Board:
    """One SIL instance with a plant-free sensor vector (encoders stay where we put them)."""

    def __init__(self, lib, fw, boot_id=0x1234ABCD, reset_cause=0):
        self.lib, self.fw = lib, fw
        self.handle = lib.edarm_sil_create(boot_id, reset_cause)
        assert self.handle
        self.sensors = fw.Sensors()
        self.act = fw.Actuators()
        self.sensors.host_connected = 1
        self.rx = bytearray()

    def close(self):
        self.lib.edarm_sil_destroy(self.handle)

    def send(self, data: bytes):
        assert self.lib.edarm_sil_receive(self.handle, data, len(data)) == len(data)

    def tick(self, n=1):
        buf = ctypes.create_string_buffer(4096)
        for _ in range(n):
            self.lib.edarm_sil_tick(self.handle, ctypes.byref(self.sensors), ctypes.byref(self.act))
            got = self.lib.edarm_sil_transmit(self.handle, buf, len(buf))
            self.rx += buf.raw[:got]

    def probe(self, joint):
        vals = (ctypes.c_float * 11)()
        n = self.lib.edarm_sil_probe(self.handle, joint, vals, 11)
        assert n == 11
        return list(vals)

    def lines(self):
        return self.rx.decode().splitlines()


@pytest.fixture
def board(sil_lib, fw):
    b = Board(sil_lib, fw)
    yield b
    b.close()


def test_firmware_sil_abi_and_build_identity(sil_lib, fw):
    assert sil_lib.edarm_sil_abi_version() == 1
    header = (fw.firmware / "core" / "generated" / "edarm_gains.h").read_text()
    want = re.search(r'#define EDARM_CONFIG_HASH "([0-9a-f]{8})"', header).group(1)
    assert sil_lib.edarm_sil_config_hash().decode() == want
    assert sil_lib.edarm_sil_sample_period() == pytest.approx(0.001)
    assert sil_lib.edarm_sil_probe(None, 0, None, 0) == -1


def test_firmware_sil_hello_only_when_a_host_listens(sil_lib, fw):
    b = Board(sil_lib, fw, boot_id=0xCAFE0001, reset_cause=1)
    try:
        b.sensors.host_connected = 0
        b.tick(50)
        assert b.rx == b""  # nothing before a host opens the port
        b.sensors.host_connected = 1
        b.tick(2)
        hello = [line for line in b.lines() if line.startswith("hello")]
        assert len(hello) == 1
        assert "boot=CAFE0001" in hello[0] and "reset=watchdog" in hello[0]
    finally:
        b.close()


def test_firmware_sil_is_deterministic(sil_lib, fw):
    def run():
        b = Board(sil_lib, fw, boot_id=7)
        try:
            b.send(frame(1, "hello") + frame(2, "telem 100") + frame(3, "ctl elbow pd") + b"garbage\n")
            for k in range(300):
                b.sensors.encoder_count[2] = (k * 7) % 50
                b.tick()
            return bytes(b.rx), list(b.act.duty)
        finally:
            b.close()

    assert run() == run()


def test_firmware_sil_refuses_moves_before_homing_and_nothing_moves(board):
    board.send(frame(1, "hello") + frame(2, "move base=1000") + frame(3, "step base=1000"))
    board.tick(5)
    text = board.rx.decode()
    assert re.search(r"^err 2 E_NOT_HOMED", text, re.M), text
    assert re.search(r"^err 3 E_NOT_HOMED", text, re.M), text
    assert board.probe(0)[1] == 0.0  # reference unchanged
    assert all(abs(d) < 1e-6 for d in board.act.duty)


def test_firmware_sil_estop_brakes_all_bridges_and_reports(board):
    board.send(frame(1, "hello") + frame(2, "estop"))
    board.tick(3)
    assert list(board.act.mode) == [BRAKE] * 6
    assert ESTOP_AT.search(board.rx), board.rx
    board.send(frame(3, "move base=1000"))
    board.tick(2)
    assert re.search(rb"^err 3 E_ESTOP", board.rx, re.M)
    board.send(frame(4, "clear"))
    board.tick(2)
    assert list(board.act.mode) != [BRAKE] * 6


def test_firmware_sil_overcurrent_coasts_within_bound(board, fw):
    sup = tomllib.loads((fw.repo / "config" / "ed7220c.toml").read_text())["joint"][4]["supervisor"]
    board.tick(5)
    board.sensors.current_a[4] = (sup["overcurrent_a"] + sup["peak_current_a"]) / 2
    ticks = 0
    while board.probe(4)[6] == 0 and ticks < 1000:
        board.tick()
        ticks += 1
    assert int(board.probe(4)[6]) & (1 << 3)  # kFaultOvercurrent
    assert ticks == sup["overcurrent_ms"]  # 1 kHz ticks: the documented bound
    assert board.act.mode[4] == COAST


class PlantBoard(Board):
    """Board + a tiny double-integrator plant per joint (test oracle only, not the emulator):
    drive -> acceleration b0*u, viscous friction, braking, limit switch below -100 counts."""

    def __init__(self, lib, fw, b0=50000.0):
        super().__init__(lib, fw)
        self.pos = [0.0] * 6
        self.vel = [0.0] * 6
        self.b0 = b0

    def tick(self, n=1):
        for _ in range(n):
            for j in range(6):
                self.sensors.encoder_count[j] = int(self.pos[j] // 1)
                self.sensors.limit_switch[j] = 1 if self.pos[j] <= -100.0 else 0
            super().tick()
            for j in range(6):
                acc = -5.0 * self.vel[j]
                if self.act.mode[j] == DRIVE:
                    acc += self.b0 * self.act.duty[j]
                self.vel[j] += acc * 0.001
                if self.act.mode[j] == BRAKE:
                    self.vel[j] *= 0.8
                self.pos[j] += self.vel[j] * 0.001


def test_firmware_sil_homes_refuses_out_of_range_and_moves(sil_lib, fw):
    cfg = tomllib.loads((fw.repo / "config" / "ed7220c.toml").read_text())["joint"][5]  # gripper
    b = PlantBoard(sil_lib, fw)
    try:
        b.pos[5] = 300.0
        b.send(frame(1, "hello") + frame(2, "home gripper"))
        seq = 2
        for _ in range(100):  # a host polls (else the host watchdog stops it)
            b.tick(500)
            if b"event home gripper done" in b.rx:
                break
            seq += 1
            b.send(frame(seq, "status"))
        assert b"event home gripper done" in b.rx, b.rx[-400:]
        # The count was set at the switch edge (plant -100 -> switch_counts).
        assert abs((b.probe(5)[0] - b.pos[5]) - (cfg["homing"]["switch_counts"] + 100)) <= 2
        soft_max = cfg["soft_limits"][1]
        b.send(frame(seq + 1, f"move gripper={soft_max + 1}"))
        b.tick(2)
        assert re.search(rb"^err %d E_RANGE joint=gripper" % (seq + 1), b.rx, re.M)
        target = cfg["homing"]["park_counts"] + 300
        b.send(frame(seq + 2, f"move gripper={target}"))
        b.tick(2000)
        assert re.search(rb"^ok %d" % (seq + 2), b.rx, re.M)
        assert abs(b.probe(5)[0] - target) <= 2
        assert int(b.probe(5)[6]) == 0  # no fault on the way
    finally:
        b.close()


def test_firmware_sil_instances_are_bounded_and_reusable(sil_lib):
    handles = []
    try:
        while len(handles) < 16:
            h = sil_lib.edarm_sil_create(len(handles), 0)
            if not h:
                break
            handles.append(h)
        # Static storage, no heap: at most 8 per process (other tests may hold some).
        assert 1 <= len(handles) <= 8 and len(handles) < 16
        assert not sil_lib.edarm_sil_create(1, 4)  # reset cause out of range
        sil_lib.edarm_sil_destroy(handles.pop())
        again = sil_lib.edarm_sil_create(99, 0)
        assert again
        handles.append(again)
    finally:
        for h in handles:
            sil_lib.edarm_sil_destroy(h)
