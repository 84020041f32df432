"""Build and load the emulator's native libraries.

* The plant (hil_sim/native/plant.c) is compiled with the system C compiler into a shared
  library named after a hash of its sources and flags, so an edited source rebuilds on the
  next load and concurrent processes never see a half-written file (temp + rename).
* The firmware core's SIL library is built by the firmware's own Makefile
  (`make -C firmware sil`, a no-op when up to date) and loaded from firmware/build/.
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import pathlib
import shutil
import subprocess
import tempfile

PACKAGE_DIR = pathlib.Path(__file__).resolve().parent
REPO_ROOT = PACKAGE_DIR.parent
NATIVE_DIR = PACKAGE_DIR / "native"
PLANT_SOURCE = NATIVE_DIR / "plant.c"
SIL_HEADER_DIR = REPO_ROOT / "firmware" / "sil"
FIRMWARE_DIR = REPO_ROOT / "firmware"
SIL_LIBRARY = FIRMWARE_DIR / "build" / "libedarm_sil.so"

CFLAGS = ("-std=c99", "-O2", "-fPIC", "-shared", "-Wall", "-Wextra")  # warning-free: tests/sim checks -Werror


class NativeBuildError(RuntimeError):
    """A native library could not be built or loaded (message is one line)."""


def _compiler() -> str:
    cc = os.environ.get("CC") or shutil.which("cc") or shutil.which("gcc")
    if not cc:
        raise NativeBuildError("no C compiler found: install gcc (Debian: apt-get install gcc)")
    return cc


def _build_dir() -> pathlib.Path:
    for candidate in (NATIVE_DIR / "build", pathlib.Path.home() / ".cache" / "edarm-sim"):
        try:
            candidate.mkdir(parents=True, exist_ok=True)
            if os.access(candidate, os.W_OK):
                return candidate
        except OSError:
            continue
    raise NativeBuildError("no writable directory for the plant library (tried hil_sim/native/build, ~/.cache/edarm-sim)")


def plant_library_path() -> pathlib.Path:
    """Build the plant library if needed and return its path."""
    header = SIL_HEADER_DIR / "edarm_sil.h"
    digest = hashlib.sha256()
    for part in (PLANT_SOURCE.read_bytes(), header.read_bytes(), " ".join(CFLAGS).encode()):
        digest.update(part)
        digest.update(b"\0")
    out_dir = _build_dir()
    target = out_dir / f"libedarm_plant-{digest.hexdigest()[:12]}.so"
    if target.exists():
        return target
    cc = _compiler()
    fd, tmp = tempfile.mkstemp(prefix=".plant-", suffix=".so", dir=out_dir)
    os.close(fd)
    cmd = [cc, *CFLAGS, f"-I{SIL_HEADER_DIR}", str(PLANT_SOURCE), "-o", tmp, "-lm"]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        os.unlink(tmp)
        first = (proc.stderr.strip().splitlines() or ["(no output)"])[0]
        raise NativeBuildError(f"building the plant library failed: {first}")
    os.replace(tmp, target)
    for stale in out_dir.glob("libedarm_plant-*.so"):  # keep the directory small
        if stale != target:
            try:
                stale.unlink()
            except OSError:
                pass
    return target


_plant_lib = None


def load_plant_library() -> ctypes.CDLL:
    global _plant_lib
    if _plant_lib is None:
        _plant_lib = ctypes.CDLL(str(plant_library_path()))
    return _plant_lib


def sil_library_path() -> pathlib.Path:
    """`make -C firmware sil` (no-op when up to date), then the library's path.

    EDARM_SIL_LIB overrides the path (and skips make), for a library built elsewhere."""
    override = os.environ.get("EDARM_SIL_LIB")
    if override:
        path = pathlib.Path(override)
        if not path.exists():
            raise NativeBuildError(f"EDARM_SIL_LIB={override}: no such file")
        return path
    make = shutil.which("make")
    if not make:
        raise NativeBuildError("make not found: install make to build the firmware SIL library")
    proc = subprocess.run([make, "-s", "-C", str(FIRMWARE_DIR), "sil"], capture_output=True, text=True)
    if proc.returncode != 0:
        lines = [ln for ln in (proc.stderr + proc.stdout).strip().splitlines() if ln.strip()]
        detail = lines[0] if lines else f"exit {proc.returncode}"
        raise NativeBuildError(f"make -C firmware sil failed: {detail}")
    if not SIL_LIBRARY.exists():
        raise NativeBuildError(f"make -C firmware sil did not produce {SIL_LIBRARY}")
    return SIL_LIBRARY


_sil_lib = None


def load_sil_library() -> ctypes.CDLL:
    global _sil_lib
    if _sil_lib is None:
        _sil_lib = ctypes.CDLL(str(sil_library_path()))
    return _sil_lib
