"""Firmware test helpers: run firmware/Makefile targets (serialised with a lock file, since
several test sessions may share one checkout) and load the SIL library through the one
ctypes binding of its ABI (hil_sim.sil_abi)."""

from __future__ import annotations

import contextlib
import ctypes
import fcntl
import importlib.util
import pathlib
import sys
import shutil
import subprocess

import pytest

from hil_sim import sil_abi

REPO = pathlib.Path(__file__).resolve().parents[2]
FIRMWARE = REPO / "firmware"
BUILD = FIRMWARE / "build"
SIL_LIB = BUILD / "libedarm_sil.so"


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
            capture_output=True,
            text=True,
            timeout=timeout,
        )


def make_ok(*targets: str) -> subprocess.CompletedProcess:
    proc = make(*targets)
    assert proc.returncode == 0, f"make {' '.join(targets)} failed:\n{proc.stdout[-4000:]}\n{proc.stderr[-4000:]}"
    return proc


def load_sil(path: pathlib.Path = SIL_LIB) -> ctypes.CDLL:
    """The SIL library at `path`, typed and layout-checked by the one binding (hil_sim.sil_abi)."""
    return sil_abi.load_sil(path)


def load_m3_bench(script: str, module_name: str):
    """tests/firmware/SCRIPT (a Cortex-M3 benchmark, not a test module) imported as
    MODULE_NAME; skips when its tools (arm-none-eabi-g++, unicorn) are missing."""
    spec = importlib.util.spec_from_file_location(module_name, pathlib.Path(__file__).with_name(script))
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up
    spec.loader.exec_module(module)
    missing = module.missing_tool()
    if missing:
        pytest.skip(f"install {missing}")
    return module


@contextlib.contextmanager
def build_lock():
    """The lock every firmware build takes (make() above): one build of firmware/build at a time."""
    BUILD.mkdir(exist_ok=True)
    with open(BUILD / ".make.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        yield


class FirmwareTools:
    """What the firmware tests share (a fixture: conftest modules are not importable)."""

    repo = REPO
    firmware = FIRMWARE
    build = BUILD
    make = staticmethod(make)
    make_ok = staticmethod(make_ok)
    require_tool = staticmethod(require_tool)
    load_m3_bench = staticmethod(load_m3_bench)
    build_lock = staticmethod(build_lock)
    Sensors = sil_abi.Sensors
    Actuators = sil_abi.Actuators


@pytest.fixture(scope="session")
def fw() -> type[FirmwareTools]:
    return FirmwareTools


@pytest.fixture(scope="session")
def sil_lib() -> ctypes.CDLL:
    make_ok("sil")
    return load_sil()
