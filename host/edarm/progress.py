"""Progress bars for long operations, drawn by tqdm on stderr.

tqdm (not rich): one small pure-Python dependency that draws one line on stderr, copes with
terminals of any width and with being redrawn from a callback; rich would bring a whole
console layer for the same line. Bars are shown only when stderr is a terminal and --json
is off, so scripts get clean output.
"""

from __future__ import annotations

import sys


class Progress:
    """Callable as `progress(done, total)` (what the Arm API calls) or via update()/set()."""

    def __init__(self, total: float, desc: str = "", enabled: bool = True, stream=None, unit: str = ""):
        self.total = float(total) if total else 0.0
        self.done = 0.0
        self.enabled = enabled
        self._bar = None
        if enabled:
            from tqdm import tqdm

            self._bar = tqdm(
                total=self.total or None,
                desc=desc,
                unit=unit.strip() or "it",
                file=stream if stream is not None else sys.stderr,
                leave=True,
                dynamic_ncols=True,
                mininterval=0.1,
                bar_format="{l_bar}{bar}| {n:.4g}/{total:.4g}{unit} [{elapsed}<{remaining}]" if self.total else None,
            )

    def __call__(self, done: float, total: float | None = None) -> None:
        if total is not None and float(total) != self.total:
            self.total = float(total)
            if self._bar is not None:
                self._bar.total = self.total
        self.set(done)

    def update(self, n: float = 1) -> None:
        self.set(self.done + n)

    def set(self, done: float) -> None:
        self.done = float(done)
        if self._bar is not None:
            self._bar.n = self.done
            self._bar.refresh() if self.total and self.done >= self.total else self._bar.update(0)

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()
            self._bar = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False


def progress(total: float, desc: str = "", enabled: bool | None = None, unit: str = "") -> Progress:
    """A progress bar that draws only when `enabled` (default: stderr is a terminal)."""
    if enabled is None:
        enabled = sys.stderr.isatty()
    return Progress(total, desc, enabled=bool(enabled), unit=unit)
