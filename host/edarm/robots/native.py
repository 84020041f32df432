"""Build and load the compiled kinematics (C files next to this module) with ctypes.

A library is compiled with the system C compiler into a user cache directory
($EDARM_KIN_CACHE, else $XDG_CACHE_HOME/edarm-kin, else ~/.cache/edarm-kin), named after a
hash of its sources and flags, so an edited source rebuilds on the next load and concurrent
processes never see a half-written file (temp + rename).
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import pathlib
import shutil
import subprocess
import tempfile

HERE = pathlib.Path(__file__).resolve().parent
CFLAGS = ("-std=c99", "-O3", "-fno-math-errno", "-fPIC", "-shared", "-Wall", "-Wextra")


class NativeBuildError(RuntimeError):
    """A compiled kinematics library could not be built or loaded (message is one line)."""


def cache_dir() -> pathlib.Path:
    base = os.environ.get("EDARM_KIN_CACHE")
    if base:
        return pathlib.Path(base)
    xdg = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return pathlib.Path(xdg) / "edarm-kin"


_loaded: dict[str, ctypes.CDLL] = {}


def load_library(name: str, sources) -> ctypes.CDLL:
    """Compile (if needed) and load lib<name>-<hash>.so from C files in this directory."""
    if name in _loaded:
        return _loaded[name]
    paths = [HERE / s for s in sources]
    digest = hashlib.sha256()
    for part in (*(p.read_bytes() for p in paths), " ".join(CFLAGS).encode()):
        digest.update(part)
        digest.update(b"\0")
    out = cache_dir()
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise NativeBuildError(f"cannot create {out} for the compiled kinematics ({exc}); set EDARM_KIN_CACHE") from None
    target = out / f"lib{name}-{digest.hexdigest()[:12]}.so"
    if not target.exists():
        cc = os.environ.get("CC") or shutil.which("cc") or shutil.which("gcc")
        if not cc:
            raise NativeBuildError("no C compiler found: install gcc (Debian: apt-get install gcc)")
        fd, tmp = tempfile.mkstemp(prefix=f".{name}-", suffix=".so", dir=out)
        os.close(fd)
        proc = subprocess.run([cc, *CFLAGS, *map(str, paths), "-o", tmp, "-lm"], capture_output=True, text=True)
        if proc.returncode != 0:
            os.unlink(tmp)
            first = (proc.stderr.strip().splitlines() or ["(no output)"])[0]
            raise NativeBuildError(f"building {name} failed: {first}")
        os.replace(tmp, target)
    try:
        lib = ctypes.CDLL(str(target))
    except OSError as exc:
        raise NativeBuildError(f"loading {target} failed: {exc}") from None
    _loaded[name] = lib
    return lib
