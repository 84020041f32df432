"""A robot config at another control rate, built into its own SIL library (the firmware takes
its rate from the generated header): for the 10 kHz test and `make bench`."""

from __future__ import annotations

import pathlib
import re
import shutil
import subprocess

REPO = pathlib.Path(__file__).resolve().parents[2]
DESIGN = REPO / ".venv" / "bin" / "edarm-design"


def config_at(rate_hz: int, omega_o: float | None, dest: pathlib.Path, method: str | None = None) -> pathlib.Path:
    """The default config with sample_period_s = 1/rate_hz and, if given, every joint's
    omega_o and observer discretization set."""
    text = (REPO / "config" / "ed7220c.toml").read_text()
    text, n = re.subn(r"(?m)^sample_period_s = [0-9.e-]+", f"sample_period_s = {1.0 / rate_hz!r}", text)
    assert n == 1, "sample_period_s not found in the default config"
    if omega_o is not None:
        text = re.sub(r"(?m)^(\s*)omega_o = [0-9.e+-]+", rf"\g<1>omega_o = {omega_o!r}", text)
    if method:
        text = re.sub(r'(?m)^(\s*)method = "[a-z_]+"', rf'\g<1>method = "{method}"', text)
    path = dest / f"ed7220c_{rate_hz}hz.toml"
    path.write_text(text)
    return path


def build_sil(config: pathlib.Path, dest: pathlib.Path) -> pathlib.Path:
    """Copy the firmware, emit the header for `config` into it, build libedarm_sil.so there."""
    src = dest / "src"
    shutil.copytree(REPO / "firmware", src / "firmware", ignore=shutil.ignore_patterns("build"))
    (src / "config").mkdir()
    shutil.copy(config, src / "config" / "ed7220c.toml")
    header = src / "firmware" / "core" / "generated" / "edarm_gains.h"
    subprocess.run([str(DESIGN), "emit", str(config), "-o", str(header)], check=True, capture_output=True)
    subprocess.run(
        ["make", "--no-print-directory", "-s", "-C", str(src / "firmware"), "sil"], check=True, capture_output=True
    )
    return src / "firmware" / "build" / "libedarm_sil.so"
