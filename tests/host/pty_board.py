"""A homed emulated board behind a pty, in real time, for tests that run `edarm` as a real
subprocess (signals, exclusive port access).

    python tests/host/pty_board.py        # first stdout line: the pty path

Every frame the host writes is echoed on stderr as `host> <line>`, so a test can wait for
"the move was sent" and check "stop was sent" from outside the edarm process without
racing on wall-clock sleeps. Ends on SIGTERM/SIGINT. PtyBoard runs it from a test.
"""

import os
import queue
import subprocess
import sys
import threading

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

BOARD_START_S = 120.0  # generous: homing the emulated arm, on a loaded 2-core machine
COMMAND_S = 60.0


# `python -m edarm` with Ctrl-C as a terminal's foreground job has it: a test run started in
# the background (`make test &`, nohup) inherits SIGINT ignored, and Python then installs no
# KeyboardInterrupt handler, so the Ctrl-C cases would test nothing.
EDARM_AS_FOREGROUND = (
    "import runpy, signal, sys; signal.signal(signal.SIGINT, signal.default_int_handler); "
    "sys.argv[0] = 'edarm'; runpy.run_module('edarm', run_name='__main__', alter_sys=True)"
)


def edarm(*argv, env_extra=None):
    """`python -m edarm ARGV` as a subprocess (stdout/stderr piped, no stdin)."""
    env = dict(os.environ, PYTHONUNBUFFERED="1", **(env_extra or {}))
    return subprocess.Popen(
        [sys.executable, "-c", EDARM_AS_FOREGROUND, *argv],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
        stdin=subprocess.DEVNULL,
    )


class PtyBoard:
    def __init__(self):
        env = dict(os.environ, PYTHONUNBUFFERED="1")
        self.proc = subprocess.Popen(
            [sys.executable, os.path.abspath(__file__)],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            env=env,
        )
        self.lines: queue.Queue = queue.Queue()
        self.error = None
        self.path = self._first_line()
        threading.Thread(target=self._pump, daemon=True).start()

    def _first_line(self) -> str:
        box: queue.Queue = queue.Queue()
        threading.Thread(target=lambda: box.put(self.proc.stdout.readline()), daemon=True).start()
        try:
            line = box.get(timeout=BOARD_START_S)
        except queue.Empty:
            line = ""
        if not line.startswith("/dev/"):
            self.close()
            self.error = f"the pty board did not start: {line!r} {self.proc.stderr.read()}"
            return ""
        return line.strip()

    def _pump(self):
        for line in self.proc.stderr:
            self.lines.put(line.rstrip("\n"))

    def drain(self):
        while not self.lines.empty():
            self.lines.get_nowait()

    def wait_for(self, words: str, timeout: float = COMMAND_S) -> str:
        """Block until the board echoes a host frame containing `words`."""
        while True:
            try:
                line = self.lines.get(timeout=timeout)
            except queue.Empty:
                raise AssertionError(f"the host never sent a frame with {words!r}") from None
            if line.startswith("host>") and words in line:
                return line

    def close(self):
        self.proc.terminate()
        try:
            self.proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()


def main() -> int:
    from hil_sim.emulator import Emulator
    from hil_sim.endpoints import PtyEndpoint, serve

    emu = Emulator(seed=int(os.environ.get("PTY_BOARD_SEED", "3")))
    emu.home_at_start()
    host_write = emu.host_write
    pending = bytearray()

    def tap(data: bytes) -> int:
        pending.extend(data)
        while b"\n" in pending:
            line, _, rest = bytes(pending).partition(b"\n")
            pending[:] = rest
            sys.stderr.write("host> " + line.decode(errors="replace") + "\n")
            sys.stderr.flush()
        return host_write(data)

    emu.host_write = tap
    endpoint = PtyEndpoint()
    try:
        print(endpoint.url, flush=True)
        return serve(emu, endpoint, speed=1.0)
    finally:
        endpoint.close()
        emu.close()


if __name__ == "__main__":
    sys.exit(main())
