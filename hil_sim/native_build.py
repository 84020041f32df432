"""Build and load the emulator's native libraries.

* The plant (hil_sim/native/plant_*.c, plant.h) is compiled with the system C compiler into a shared
  library named after a hash of its sources and flags, so an edited source rebuilds on the
  next load and concurrent processes never see a half-written file (temp + rename).
* The firmware core's SIL library is built by the firmware's own Makefile
  (`make -C firmware sil`, a no-op when up to date) and loaded from firmware/build/.
* Installed from a wheel (no checkout next to the package), the firmware core and SIL
  sources ship inside the package (hil_sim/firmware, see pyproject.toml) and the SIL
  library is compiled from them with the host C++ compiler, with the Makefile's SIL flags,
  into a user cache directory ($EDARM_SIM_CACHE, else $XDG_CACHE_HOME/edarm-sim, else
  ~/.cache/edarm-sim), named after a hash of the sources and flags.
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
PLANT_SOURCES = tuple(
    NATIVE_DIR / name for name in ("plant_model.c", "plant_link.c", "plant_runner.c", "plant_layout.c")
)
PLANT_HEADER = NATIVE_DIR / "plant.h"
# A checkout has firmware/Makefile next to hil_sim/; an installed wheel has the sources inside.
IN_CHECKOUT = (REPO_ROOT / "firmware" / "Makefile").exists()
FIRMWARE_DIR = REPO_ROOT / "firmware" if IN_CHECKOUT else PACKAGE_DIR / "firmware"
SIL_HEADER_DIR = FIRMWARE_DIR / "sil"
SIL_LIBRARY = FIRMWARE_DIR / "build" / "libedarm_sil.so"
# firmware/Makefile's SIL objects: HOST_STD + WARN (less -Werror: a user's compiler may warn
# where ours does not) -O2 -fPIC; core with hidden visibility, the SIL ABI file exporting.
SIL_CXXFLAGS = (
    "-std=c++11",
    "-fno-exceptions",
    "-fno-rtti",
    "-Wall",
    "-Wextra",
    "-Wdouble-promotion",
    "-O3",
    "-g",
    "-fno-math-errno",
    "-fPIC",
)

CFLAGS = (
    "-std=c99",
    "-O3",
    "-g",
    "-fno-math-errno",
    "-fPIC",
    "-shared",
    "-Wall",
    "-Wextra",
)  # warning-free: tests/sim checks -Werror


class NativeBuildError(RuntimeError):
    """A native library could not be built or loaded (message is one line)."""


def _compiler() -> str:
    cc = os.environ.get("CC") or shutil.which("cc") or shutil.which("gcc")
    if not cc:
        raise NativeBuildError("no C compiler found: install gcc (Debian: apt-get install gcc)")
    return cc


def user_cache_dir() -> pathlib.Path:
    base = os.environ.get("EDARM_SIM_CACHE")
    if base:
        return pathlib.Path(base)
    xdg = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return pathlib.Path(xdg) / "edarm-sim"


def _build_dir() -> pathlib.Path:
    candidates = (NATIVE_DIR / "build", user_cache_dir()) if IN_CHECKOUT else (user_cache_dir(),)
    for candidate in candidates:
        try:
            candidate.mkdir(parents=True, exist_ok=True)
            if os.access(candidate, os.W_OK):
                return candidate
        except OSError:
            continue
    raise NativeBuildError(
        "no writable directory for the emulator's native libraries (tried "
        + ", ".join(str(c) for c in candidates)
        + "; set EDARM_SIM_CACHE)"
    )


def _drop_other_builds(out_dir: pathlib.Path, pattern: str, keep: pathlib.Path) -> None:
    """Keep the cache small: libraries built from other sources are not used again."""
    for stale in out_dir.glob(pattern):
        if stale != keep:
            try:
                stale.unlink()
            except OSError:
                pass


def plant_library_path() -> pathlib.Path:
    """Build the plant library if needed and return its path."""
    headers = (PLANT_HEADER, SIL_HEADER_DIR / "edarm_sil.h", FIRMWARE_DIR / "core" / "generated" / "board_limits.h")
    digest = hashlib.sha256()
    for part in (*(src.read_bytes() for src in (*PLANT_SOURCES, *headers)), " ".join(CFLAGS).encode()):
        digest.update(part)
        digest.update(b"\0")
    out_dir = _build_dir()
    target = out_dir / f"libedarm_plant-{digest.hexdigest()[:12]}.so"
    if target.exists():
        return target
    cc = _compiler()
    fd, tmp = tempfile.mkstemp(prefix=".plant-", suffix=".so", dir=out_dir)
    os.close(fd)
    cmd = [cc, *CFLAGS, f"-I{SIL_HEADER_DIR}", *map(str, PLANT_SOURCES), "-o", tmp, "-lm"]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        os.unlink(tmp)
        first = (proc.stderr.strip().splitlines() or ["(no output)"])[0]
        raise NativeBuildError(f"building the plant library failed: {first}")
    os.replace(tmp, target)
    _drop_other_builds(out_dir, "libedarm_plant-*.so", target)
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
    if not IN_CHECKOUT:
        return _installed_sil_library()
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


def _installed_sil_library() -> pathlib.Path:
    """Compile the shipped firmware core + SIL sources (once per source hash)."""
    core = sorted((FIRMWARE_DIR / "core").glob("*.cpp"))
    sil = FIRMWARE_DIR / "sil" / "edarm_sil.cpp"
    if not core or not sil.exists():
        raise NativeBuildError(f"the firmware sources are missing from {FIRMWARE_DIR}: reinstall edarm")
    defines: tuple[str, ...] = ()
    headers = sorted((FIRMWARE_DIR / "core").rglob("*.h")) + sorted((FIRMWARE_DIR / "sil").glob("*.h"))
    digest = hashlib.sha256()
    for f in (*core, sil, *headers):
        digest.update(f.name.encode() + b"\0" + f.read_bytes() + b"\0")
    digest.update(" ".join(SIL_CXXFLAGS + defines).encode())
    out_dir = _build_dir()
    target = out_dir / f"libedarm_sil-{digest.hexdigest()[:12]}.so"
    if target.exists():
        return target
    cxx = os.environ.get("CXX") or shutil.which("g++") or shutil.which("c++") or shutil.which("clang++")
    if not cxx:
        raise NativeBuildError(
            "the emulator compiles the firmware core on first use and needs a C++ compiler: "
            "install g++ (Debian: apt-get install g++), or point EDARM_SIL_LIB at a built "
            "libedarm_sil.so"
        )
    work = pathlib.Path(tempfile.mkdtemp(prefix=".sil-", dir=out_dir))
    try:
        objects = []
        for src in (*core, sil):
            obj = work / (src.stem + ".o")
            extra = ("-DEDARM_SIL_BUILD",) if src == sil else ("-fvisibility=hidden",)
            cmd = [cxx, *SIL_CXXFLAGS, *defines, *extra, "-c", str(src), "-o", str(obj)]
            proc = subprocess.run(cmd, capture_output=True, text=True)
            if proc.returncode != 0:
                first = (proc.stderr.strip().splitlines() or ["(no output)"])[0]
                raise NativeBuildError(f"compiling the firmware core for the emulator failed ({src.name}): {first}")
            objects.append(str(obj))
        tmp = work / "libedarm_sil.so"
        proc = subprocess.run([cxx, "-shared", "-o", str(tmp), *objects], capture_output=True, text=True)
        if proc.returncode != 0:
            first = (proc.stderr.strip().splitlines() or ["(no output)"])[0]
            raise NativeBuildError(f"linking the emulator's SIL library failed: {first}")
        os.replace(tmp, target)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    _drop_other_builds(out_dir, "libedarm_sil-*.so", target)
    return target


_sil_lib = None


def load_sil_library() -> ctypes.CDLL:
    global _sil_lib
    if _sil_lib is None:
        _sil_lib = ctypes.CDLL(str(sil_library_path()))
    return _sil_lib
