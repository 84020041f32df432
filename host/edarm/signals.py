"""SIGTERM and SIGHUP end a command the way Ctrl-C does: the stack unwinds, the Arm's
context manager sends `stop`, and the process exits 128 + signal number (143, 129).

Python's default for these signals kills the process on the spot, so a `move --wait`
killed by a service manager, a closed terminal or `timeout(1)` would leave the arm moving.
"""

from __future__ import annotations

import contextlib
import signal
import threading

HANDLED_SIGNALS = tuple(s for s in (getattr(signal, "SIGTERM", None), getattr(signal, "SIGHUP", None)) if s is not None)


class Terminated(BaseException):
    """Raised in the main thread by a handled signal. A BaseException, like KeyboardInterrupt,
    so `except Exception` clauses in the middle of an exchange do not swallow it."""

    def __init__(self, signum: int):
        super().__init__(signum)
        self.signum = signum
        self.exit_code = 128 + signum

    @property
    def name(self) -> str:
        try:
            return signal.Signals(self.signum).name
        except ValueError:  # pragma: no cover
            return f"signal {self.signum}"


@contextlib.contextmanager
def signals_raise():
    """Inside the block, the first SIGTERM/SIGHUP raises Terminated; later ones are ignored
    so that nothing interrupts the `stop` being sent on the way out. Outside the main
    thread (signal handlers cannot be installed there) the block runs unchanged."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    fired: list[int] = []

    def handler(signum, _frame):
        if fired:
            return
        fired.append(signum)
        raise Terminated(signum)

    old = {}
    try:
        for s in HANDLED_SIGNALS:
            old[s] = signal.signal(s, handler)
        yield
    finally:
        for s, h in old.items():
            signal.signal(s, h)
