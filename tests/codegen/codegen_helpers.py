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


def run_design(*args, cwd=REPO):
    """Run the edarm-design CLI in a subprocess (exit code + output as a user sees them)."""
    return subprocess.run([sys.executable, "-m", "edarm_codegen.cli", *map(str, args)], cwd=cwd,
                          capture_output=True, text=True, timeout=120)
