"""Helpers shared by the codegen tests (imported by path: tests run in importlib mode)."""

import pathlib
import re
import subprocess
import sys

REPO = pathlib.Path(__file__).resolve().parents[2]
DEFAULT_CONFIG = REPO / "config" / "ed7220c.toml"
HEADER = REPO / "firmware" / "core" / "generated" / "edarm_gains.h"
GOLDEN_CSV = REPO / "tests" / "golden" / "controller_run.csv"
GOLDEN_GAINS = REPO / "tests" / "golden" / "controller_run_gains.txt"


def default_text() -> str:
    return DEFAULT_CONFIG.read_text()


def edit_first(text: str, pattern: str, replacement: str, count: int = 1) -> str:
    """Replace the first `count` matches of a regex (must match), e.g. one joint's omega_o."""
    new, n = re.subn(pattern, replacement, text, count=count, flags=re.M)
    assert n == count, f"pattern {pattern!r} matched {n} times"
    return new


class Result:
    def __init__(self, returncode, stdout, stderr):
        self.returncode, self.stdout, self.stderr = returncode, stdout, stderr


def run_design(*args):
    """Run `edarm-design ARGS` in this process (same main() the console script calls)."""
    import contextlib
    import io

    from edarm_codegen.cli import main

    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code = main([str(a) for a in args])
        except SystemExit as exc:  # argparse usage errors
            code = exc.code
    return Result(code, out.getvalue(), err.getvalue())


def run_design_subprocess(*args, cwd=REPO):
    """The installed console script, as a user runs it."""
    exe = pathlib.Path(sys.executable).with_name("edarm-design")
    cmd = [str(exe)] if exe.exists() else [sys.executable, "-m", "edarm_codegen.cli"]
    return subprocess.run(cmd + [str(a) for a in args], cwd=cwd, capture_output=True, text=True, timeout=120)
