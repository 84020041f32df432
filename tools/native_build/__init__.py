"""Compile C/C++ sources at first use into a content-addressed shared library (a leaf package).

The emulator (its plant, and the firmware core from an installed wheel) and the compiled
kinematics all build native code the same way, so this module owns how:

* the library is named after a SHA-256 of every source and header it depends on (name and
  bytes) and the flags, so an edited source rebuilds on the next load and an unchanged one
  is reused;
* it is built into the first writable directory of a list (a checkout's build folder, then
  a user cache: ``$<ENV>``, else ``$XDG_CACHE_HOME/...``, else ``~/.cache/...``);
* it is written to a temporary name and renamed into place, so a concurrent process never
  loads a half-written file, and older builds of the same library are removed;
* every failure is a `NativeBuildError` whose message is one line naming the problem.
"""

from __future__ import annotations

import hashlib
import os
import pathlib
import shutil
import subprocess
import tempfile
from collections.abc import Callable, Iterable, Sequence


class NativeBuildError(RuntimeError):
    """A native library could not be built or loaded (message is one line)."""


def user_cache_dir(env_var: str, *subdirs: str) -> pathlib.Path:
    """$env_var, else $XDG_CACHE_HOME/<subdirs>, else ~/.cache/<subdirs>."""
    base = os.environ.get(env_var)
    if base:
        return pathlib.Path(base)
    xdg = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return pathlib.Path(xdg).joinpath(*subdirs)


def writable_dir(candidates: Sequence[pathlib.Path], what: str, env_var: str) -> pathlib.Path:
    """The first candidate that exists (or can be created) and is writable."""
    for candidate in candidates:
        try:
            candidate.mkdir(parents=True, exist_ok=True)
            if os.access(candidate, os.W_OK):
                return candidate
        except OSError:
            continue
    raise NativeBuildError(
        f"no writable directory for {what} (tried " + ", ".join(str(c) for c in candidates) + f"; set {env_var})"
    )


def find_tool(names: Iterable[str], env_var: str, missing: str) -> str:
    """$env_var, else the first of `names` on PATH; `missing` is the error when none is found."""
    tool = os.environ.get(env_var)
    if not tool:
        tool = next((path for path in map(shutil.which, names) if path), None)
    if not tool:
        raise NativeBuildError(missing)
    return tool


def digest(files: Iterable[pathlib.Path], flags: Sequence[str]) -> str:
    """12 hex digits of SHA-256 over each file's name and bytes, then the flags."""
    h = hashlib.sha256()
    for f in files:
        h.update(f.name.encode() + b"\0" + f.read_bytes() + b"\0")
    h.update(" ".join(flags).encode())
    return h.hexdigest()[:12]


def run_step(cmd: Sequence[str], failure: str) -> None:
    """Run one compiler command; `failure` (e.g. "compiling x.c failed") + its first error line."""
    try:
        proc = subprocess.run(list(cmd), capture_output=True, text=True)
    except OSError as exc:
        raise NativeBuildError(f"cannot run {cmd[0]}: {exc.strerror or exc}") from exc
    if proc.returncode != 0:
        lines = proc.stderr.strip().splitlines()
        errors = [ln for ln in lines if "error" in ln] or lines
        raise NativeBuildError(f"{failure}: {(errors or ['(no output)'])[0]}")


def build_library(
    out_dir: pathlib.Path, stem: str, key: str, build: Callable[[pathlib.Path, pathlib.Path], None]
) -> pathlib.Path:
    """`out_dir/<stem>-<key>.so`, calling build(work_dir, output) when it is not there yet.

    build() writes the library to `output` (inside a private temporary directory, `work_dir`);
    the result is renamed into place and older `<stem>-*.so` in out_dir are removed."""
    target = out_dir / f"{stem}-{key}.so"
    if target.exists():
        return target
    work = pathlib.Path(tempfile.mkdtemp(prefix=f".{stem}-", dir=out_dir))
    try:
        output = work / f"{stem}.so"
        build(work, output)
        os.replace(output, target)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    for stale in out_dir.glob(f"{stem}-*.so"):  # keep the directory small
        if stale != target:
            try:
                stale.unlink()
            except OSError:
                pass
    return target
