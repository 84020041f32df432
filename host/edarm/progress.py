"""A tiny text progress bar (no dependency: we need one line on stderr, nothing more).

Shown only when stdout is a terminal and JSON output is off; otherwise every call is a no-op,
so scripts piping `edarm … --json` get clean output.
"""

from __future__ import annotations

import sys
import time


class Progress:
    """Callable as `progress(done, total)` (what the Arm API calls) or via update()/set()."""

    WIDTH = 30

    def __init__(self, total: float, desc: str = "", enabled: bool = True, stream=None, unit: str = ""):
        self.total = float(total) if total else 0.0
        self.desc = desc
        self.enabled = enabled
        self.unit = unit
        self.stream = stream if stream is not None else sys.stderr
        self.done = 0.0
        self._last_draw = 0.0
        self._drawn = False

    def __call__(self, done: float, total: float | None = None) -> None:
        if total is not None:
            self.total = float(total)
        self.set(done)

    def update(self, n: float = 1) -> None:
        self.set(self.done + n)

    def set(self, done: float) -> None:
        self.done = float(done)
        if not self.enabled:
            return
        now = time.monotonic()
        finished = self.total and self.done >= self.total
        if not finished and now - self._last_draw < 0.1:  # redraw at most 10x per second
            return
        self._last_draw = now
        self._draw()

    def _draw(self) -> None:
        if self.total > 0:
            frac = min(max(self.done / self.total, 0.0), 1.0)
            filled = int(round(frac * self.WIDTH))
            bar = "#" * filled + "-" * (self.WIDTH - filled)
            text = f"\r{self.desc} [{bar}] {frac * 100:5.1f}% {self.done:g}/{self.total:g}{self.unit}"
        else:
            text = f"\r{self.desc} {self.done:g}{self.unit}"
        self.stream.write(text)
        self.stream.flush()
        self._drawn = True

    def close(self) -> None:
        if self.enabled and self._drawn:
            self._draw()
            self.stream.write("\n")
            self.stream.flush()
            self._drawn = False

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False


def progress(total: float, desc: str = "", enabled: bool | None = None, unit: str = "") -> Progress:
    """A progress bar that draws only when `enabled` (default: stdout is a terminal)."""
    if enabled is None:
        enabled = sys.stdout.isatty()
    return Progress(total, desc, enabled=bool(enabled), unit=unit)
