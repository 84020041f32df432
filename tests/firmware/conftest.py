"""Firmware test helpers: run firmware/Makefile targets (serialised with a lock file, since
several test sessions may share one checkout) and load the SIL library with ctypes."""

from __future__ import annotations

import ctypes
import fcntl
import pathlib
import shutil
import subprocess

import pytest

REPO = pathlib.Path(__file__).resolve().parents[2]
FIRMWARE = REPO / "firmware"
BUILD = FIRMWARE / "build"
SIL_LIB = BUILD / "libedarm_sil.so"
MAX_JOINTS = 6


def have_tool(name: str) -> bool:
    return shutil.which(name) is not None


def require_tool(name: str, package: str) -> None:
    if not have_tool(name):
        pytest.skip(f"{name} not found: install {package}")


def make(*targets: str, timeout: float = 300.0) -> subprocess.CompletedProcess:
    """`make -C firmware TARGETS` under an exclusive lock; returns the finished process."""
    require_tool("make", "make")
    require_tool("g++", "g++")
    BUILD.mkdir(exist_ok=True)
    with open(BUILD / ".make.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        return subprocess.run(
            ["make", "--no-print-directory", "-C", str(FIRMWARE), *targets],
            capture_output=True, text=True, timeout=timeout,
        )


def make_ok(*targets: str) -> subprocess.CompletedProcess:
    proc = make(*targets)
    assert proc.returncode == 0, f"make {' '.join(targets)} failed:\n{proc.stdout[-4000:]}\n{proc.stderr[-4000:]}"
    return proc


class Sensors(ctypes.Structure):
    _fields_ = [
        ("encoder_count", ctypes.c_int32 * MAX_JOINTS),
        ("encoder_illegal", ctypes.c_uint16 * MAX_JOINTS),
        ("current_a", ctypes.c_float * MAX_JOINTS),
        ("limit_switch", ctypes.c_uint8 * MAX_JOINTS),
        ("estop_input", ctypes.c_uint8),
        ("host_connected", ctypes.c_uint8),
    ]


class Actuators(ctypes.Structure):
    _fields_ = [("duty", ctypes.c_float * MAX_JOINTS), ("mode", ctypes.c_uint8 * MAX_JOINTS)]


def load_sil(path: pathlib.Path = SIL_LIB) -> ctypes.CDLL:
    lib = ctypes.CDLL(str(path))
    lib.edarm_sil_abi_version.restype = ctypes.c_int
    lib.edarm_sil_create.restype = ctypes.c_void_p
    lib.edarm_sil_create.argtypes = [ctypes.c_uint32, ctypes.c_uint8]
    lib.edarm_sil_destroy.argtypes = [ctypes.c_void_p]
    lib.edarm_sil_tick.argtypes = [ctypes.c_void_p, ctypes.POINTER(Sensors), ctypes.POINTER(Actuators)]
    lib.edarm_sil_receive.argtypes = [ctypes.c_void_p, ctypes.c_char_p, ctypes.c_size_t]
    lib.edarm_sil_receive.restype = ctypes.c_size_t
    lib.edarm_sil_transmit.argtypes = [ctypes.c_void_p, ctypes.c_char_p, ctypes.c_size_t]
    lib.edarm_sil_transmit.restype = ctypes.c_size_t
    lib.edarm_sil_sample_period.restype = ctypes.c_float
    lib.edarm_sil_config_hash.restype = ctypes.c_char_p
    lib.edarm_sil_probe.argtypes = [ctypes.c_void_p, ctypes.c_int, ctypes.POINTER(ctypes.c_float), ctypes.c_int]
    lib.edarm_sil_probe.restype = ctypes.c_int
    return lib


class FirmwareTools:
    """What the firmware tests share (a fixture: conftest modules are not importable)."""

    repo = REPO
    firmware = FIRMWARE
    build = BUILD
    make = staticmethod(make)
    make_ok = staticmethod(make_ok)
    require_tool = staticmethod(require_tool)
    Sensors = Sensors
    Actuators = Actuators


@pytest.fixture(scope="session")
def fw() -> type[FirmwareTools]:
    return FirmwareTools


@pytest.fixture(scope="session")
def sil_lib() -> ctypes.CDLL:
    make_ok("sil")
    return load_sil()
