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
import os
import pathlib
import shutil
import subprocess

import edarm_native_build as native_build
from edarm_native_build import NativeBuildError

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
# where ours does not) + SIL_OPT (-O3, link-time optimisation) -fPIC; core with hidden
# visibility, the SIL ABI file exporting. A toolchain without LTO gets the same build without it.
SIL_LTO = ("-flto=auto",)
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


def user_cache_dir() -> pathlib.Path:
    return native_build.user_cache_dir("EDARM_SIM_CACHE", "edarm-sim")


def _build_dir() -> pathlib.Path:
    candidates = (NATIVE_DIR / "build", user_cache_dir()) if IN_CHECKOUT else (user_cache_dir(),)
    return native_build.writable_dir(candidates, "the emulator's native libraries", "EDARM_SIM_CACHE")


def plant_library_path() -> pathlib.Path:
    """Build the plant library if needed and return its path."""
    header = SIL_HEADER_DIR / "edarm_sil.h"
    limits = FIRMWARE_DIR / "core" / "generated" / "board_limits.h"  # EDARM_MAX_JOINTS, included by edarm_sil.h
    key = native_build.digest((*PLANT_SOURCES, PLANT_HEADER, header, limits), CFLAGS)

    def build(_work: pathlib.Path, output: pathlib.Path) -> None:
        cc = native_build.find_tool(
            ("cc", "gcc"), "CC", "no C compiler found: install gcc (Debian: apt-get install gcc)"
        )
        cmd = [cc, *CFLAGS, f"-I{SIL_HEADER_DIR}", *map(str, PLANT_SOURCES), "-o", str(output), "-lm"]
        native_build.run_step(cmd, "building the plant library failed")

    return native_build.build_library(_build_dir(), "libedarm_plant", key, build)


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
    headers = sorted((FIRMWARE_DIR / "core").rglob("*.h")) + sorted((FIRMWARE_DIR / "sil").glob("*.h"))
    key = native_build.digest((*core, sil, *headers), (*SIL_CXXFLAGS, *SIL_LTO))

    def compile_and_link(cxx: str, work: pathlib.Path, output: pathlib.Path, lto: tuple) -> None:
        objects = []
        for src in (*core, sil):
            obj = work / (src.stem + ".o")
            extra = ("-DEDARM_SIL_BUILD",) if src == sil else ("-fvisibility=hidden",)
            native_build.run_step(
                [cxx, *SIL_CXXFLAGS, *lto, *extra, "-c", str(src), "-o", str(obj)],
                f"compiling the firmware core for the emulator failed ({src.name})",
            )
            objects.append(str(obj))
        native_build.run_step(
            [cxx, "-shared", "-O3", *lto, "-o", str(output), *objects], "linking the emulator's SIL library failed"
        )

    def build(work: pathlib.Path, output: pathlib.Path) -> None:
        cxx = native_build.find_tool(
            ("g++", "c++", "clang++"),
            "CXX",
            "the emulator compiles the firmware core on first use and needs a C++ compiler: install g++ "
            "(Debian: apt-get install g++), or point EDARM_SIL_LIB at a built libedarm_sil.so",
        )
        try:
            compile_and_link(cxx, work, output, SIL_LTO)
        except NativeBuildError:
            compile_and_link(cxx, work, output, ())  # no LTO plugin: slower, same results

    return native_build.build_library(_build_dir(), "libedarm_sil", key, build)


_sil_lib = None


def load_sil_library() -> ctypes.CDLL:
    global _sil_lib
    if _sil_lib is None:
        _sil_lib = ctypes.CDLL(str(sil_library_path()))
    return _sil_lib
