"""Drivers of firmware/tests/q_replay.cpp for the fixed-point tests and `make bench`: the same
batch replay built natively (ctypes) and for the Cortex-M3 (Unicorn), fed from the golden run
(tests/golden/controller_run.csv) in the formats of edarm_codegen.fixed_point."""

from __future__ import annotations

import ctypes
import pathlib
import struct
import subprocess
import sys

from edarm_codegen import fixed_point as fp
from edarm_codegen import golden

REPO = pathlib.Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO / "tests"))
from m3_unicorn import M3Runner, firmware_arm_cflags  # noqa: E402

SOURCES = [REPO / "firmware" / "tests" / "q_replay.cpp", REPO / "firmware" / "core" / "controller_q.cpp"]
WARN = ["-Wall", "-Wextra", "-Werror", "-Wdouble-promotion"]
ARM_FLAGS = list(firmware_arm_cflags())  # the firmware's own Cortex-M3 flags (firmware/Makefile)
ARM_LINK = ["-nostartfiles", "--specs=nano.specs", "--specs=nosys.specs", "-Wl,--gc-sections", "-Wl,-e,q_entry"]
BATCH = 256
EVENTS = {"none": 0, "adrc": 1, "pd": 2, "off": 3, "reset": 4}
JOINT_SLOTS = 2


class QPredict(ctypes.Structure):
    _fields_ = [(n, ctypes.c_int32) for n in ("a01", "a02", "g0", "a12", "g1")] + [
        ("s0", ctypes.c_uint8),
        ("s1", ctypes.c_uint8),
    ]


class QEso(ctypes.Structure):
    _fields_ = [
        ("phi", (ctypes.c_int32 * 3) * 3),
        ("gamma_u", ctypes.c_int32 * 3),
        ("lc", ctypes.c_int32 * 3),
        ("shift", ctypes.c_uint8 * 3),
        ("lc_shift", ctypes.c_uint8 * 3),
        ("predict", QPredict),
    ]


class QAdrc(ctypes.Structure):
    _fields_ = [
        ("kp_u", ctypes.c_int32),
        ("kd_u", ctypes.c_int32),
        ("inv_b0_u", ctypes.c_int32),
        ("b0", ctypes.c_int32),
        ("drive_limit", ctypes.c_int32),
        ("hold_band", ctypes.c_int32),
        ("hold_release", ctypes.c_int32),
        ("hold_friction", ctypes.c_int32),
        ("td_d", ctypes.c_int32),
        ("td_done_velocity", ctypes.c_int32),
        ("td_speed", ctypes.c_int64),
        ("rate", ctypes.c_int32),
        ("rate2", ctypes.c_int32),
        ("inv_rate", ctypes.c_int32),
        ("hold_settle_ticks", ctypes.c_uint16),
        ("law_shift", ctypes.c_uint8),
        ("method", ctypes.c_uint8),
        ("eso", QEso),
    ]


class QPd(ctypes.Structure):
    _fields_ = [("kp", ctypes.c_int32), ("kd", ctypes.c_int32)]


class QJointGains(ctypes.Structure):
    _fields_ = [("adrc", QAdrc), ("pd", QPd)]


class QTickIn(ctypes.Structure):
    _fields_ = [(n, ctypes.c_int32) for n in ("joint", "event", "r", "y", "r_dot", "r_ddot")]


OUT_FIELDS = ("u", "z0", "z1", "z2", "z_base", "x0", "x1", "x2", "flags")


class QTickOut(ctypes.Structure):
    _fields_ = [(n, ctypes.c_int32) for n in OUT_FIELDS[:-1]] + [("flags", ctypes.c_uint32)]


def to_struct(g: fp.QGains) -> QJointGains:
    s = QJointGains()
    a = s.adrc
    a.kp_u, a.kd_u, a.inv_b0_u, a.b0 = g.kp_u, g.kd_u, g.inv_b0_u, g.b0
    a.drive_limit, a.law_shift, a.method = g.drive_limit, g.law_shift, g.method
    a.hold_band, a.hold_release, a.hold_settle_ticks = g.hold_band, g.hold_release, g.hold_settle_ticks
    a.hold_friction, a.td_d, a.td_done_velocity = g.hold_friction, g.td_d, g.td_done_velocity
    a.td_speed = g.td_speed
    a.rate, a.rate2, a.inv_rate = g.rate, g.rate2, g.inv_rate
    for i in range(3):
        for j in range(3):
            a.eso.phi[i][j] = g.phi[i][j]
        a.eso.gamma_u[i], a.eso.lc[i] = g.gamma_u[i], g.lc[i]
        a.eso.shift[i], a.eso.lc_shift[i] = g.shift[i], g.lc_shift[i]
    p = a.eso.predict
    p.a01, p.a02, p.g0, p.a12, p.g1, p.s0, p.s1 = g.predict
    s.pd.kp, s.pd.kd = g.pd_kp, g.pd_kd
    return s


# ---------------------------------------------------------------- inputs and the Python model


def golden_inputs() -> tuple[list[fp.QGains], list[tuple]]:
    """Quantized gains (slot order) and (slot, event, r, y, r_dot, r_ddot) ticks of the golden run."""
    gains = golden.load_gains(REPO / "tests" / "golden" / "controller_run_gains.txt")
    slots = sorted(gains)
    qg = [fp.quantize(gains[j]) for j in slots]
    ticks = []
    for _k, j, event, r, y, *_rest, r_dot, r_ddot in golden.load_run(REPO / "tests" / "golden" / "controller_run.csv"):
        ticks.append(
            (
                slots.index(j),
                EVENTS[event],
                fp.to_q(r, fp.POS_Q),
                int(y),
                fp.to_q(r_dot, fp.POS_Q),
                fp.to_q(r_ddot, fp.ACC_Q),
            )
        )
    return qg, ticks


def python_run(qg, ticks) -> list[tuple]:
    ctl = [fp.QController(g) for g in qg]
    names = {v: k for k, v in EVENTS.items()}
    out = []
    for slot, event, r, y, r_dot, r_ddot in ticks:
        c = ctl[slot]
        c.event(names[event], r, y)
        u = c.compute(r, y, r_dot, r_ddot)
        z, zb = list(c.z), c.z_base
        flags = (1 if c.saturated else 0) | (2 if c.holding else 0) | (4 if c.td_done else 0)
        c.commit(u, y)
        out.append((u, *z, zb, *c.x, flags))
    return out


def _pack_in(chunk) -> bytes:
    return b"".join(struct.pack("<6i", *t) for t in chunk)


def _unpack_out(data: bytes, n: int) -> list[tuple]:
    return [struct.unpack_from("<8iI", data, i * 36) for i in range(n)]


# ---------------------------------------------------------------- native


def build_native(tmp: pathlib.Path) -> pathlib.Path:
    lib = tmp / "libq_replay.so"
    subprocess.run(
        [
            "g++",
            "-std=c++11",
            "-fno-exceptions",
            "-fno-rtti",
            *WARN,
            "-pedantic",
            "-O2",
            "-fPIC",
            "-shared",
            f"-I{REPO / 'firmware' / 'core'}",
            "-o",
            str(lib),
            *map(str, SOURCES),
        ],
        check=True,
    )
    return lib


def native_run(lib_path: pathlib.Path, qg, ticks) -> list[tuple]:
    lib = ctypes.CDLL(str(lib_path))
    gains = (QJointGains * JOINT_SLOTS).in_dll(lib, "q_gains")
    for i, g in enumerate(qg):
        gains[i] = to_struct(g)
    lib.q_init()
    q_in = (QTickIn * BATCH).in_dll(lib, "q_in")
    q_out = (QTickOut * BATCH).in_dll(lib, "q_out")
    n = ctypes.c_uint32.in_dll(lib, "q_n")
    out = []
    for start in range(0, len(ticks), BATCH):
        chunk = ticks[start : start + BATCH]
        ctypes.memmove(q_in, _pack_in(chunk), len(chunk) * 24)
        n.value = len(chunk)
        lib.q_run()
        out.extend(_unpack_out(ctypes.string_at(q_out, len(chunk) * 36), len(chunk)))
    return out


# ---------------------------------------------------------------- Cortex-M3


def build_m3(tmp: pathlib.Path) -> pathlib.Path:
    elf = tmp / "q_replay.elf"
    subprocess.run(
        [
            "arm-none-eabi-g++",
            *ARM_FLAGS,
            f"-I{REPO / 'firmware' / 'core'}",
            *ARM_LINK,
            "-o",
            str(elf),
            *map(str, SOURCES),
        ],
        check=True,
    )
    return elf


def m3_runner(elf: pathlib.Path, qg) -> M3Runner:
    m3 = M3Runner(elf, 0x100000)
    m3.write("q_gains", b"".join(bytes(to_struct(g)) for g in qg))
    m3.call("q_init", count=False)
    return m3


def m3_run(m3: M3Runner, ticks, count: bool = False) -> tuple[list[tuple], list[int]]:
    """Outputs, and (count=True: one tick per call) the instructions of each tick."""
    out, cost = [], []
    step = 1 if count else BATCH
    for start in range(0, len(ticks), step):
        chunk = ticks[start : start + step]
        m3.write("q_in", _pack_in(chunk))
        m3.write("q_n", struct.pack("<I", len(chunk)))
        n = m3.call("q_run", count=count)
        if count:
            cost.append(n)
        out.extend(_unpack_out(m3.read("q_out", len(chunk) * 36), len(chunk)))
    return out, cost
