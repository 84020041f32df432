"""Round-trip latency of a `status` request: `.venv/bin/python benchmarks/bench_latency.py [--n N] [--pty PATH] [--json]`.

In-process (sim://): virtual time of the emulator (what the board and the modelled USB link
take) and the host's wall-clock cost per request. Through a pty (`edarm-sim --pty`, or any
PATH given): real wall-clock time, as a user's terminal program would see it.
Prints median and p99 in milliseconds.
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
import time

import numpy as np


def measure(url: str, n: int) -> dict:
    from edarm.arm import connect

    with connect(url) as arm:
        clock = arm.link.clock
        virtual = clock is not time.monotonic
        wall, port_time = [], []
        for _ in range(n):
            w0, c0 = time.perf_counter(), clock()
            arm.link.request("status")
            wall.append(time.perf_counter() - w0)
            port_time.append(clock() - c0)
    out = {"url": url, "requests": n}
    out["wall_ms"] = _summary(wall)
    if virtual:
        out["virtual_ms"] = _summary(port_time)
    return out


def _summary(samples) -> dict:
    a = np.asarray(samples) * 1000.0
    return {"median": float(np.median(a)), "p99": float(np.percentile(a, 99)), "max": float(a.max())}


def start_pty_emulator(speed: str | None = None):
    """Start `edarm-sim serve --pty` (real time unless `speed`); returns (process, pty path).

    The emulator's stderr goes to a temp file (a pipe nobody reads could fill and stall it)."""
    import tempfile

    exe = shutil.which("edarm-sim")
    cmd = [exe] if exe else [sys.executable, "-m", "hil_sim.cli"]
    cmd += ["serve", "--pty", "--quiet"] + (["--speed", str(speed)] if speed else ["--realtime"])
    err = tempfile.TemporaryFile(mode="w+")
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=err, stdin=subprocess.DEVNULL, text=True)
    line = proc.stdout.readline().strip()
    if not line.startswith("/dev/"):
        proc.kill()
        proc.wait()
        err.seek(0)
        lines = err.read().strip().splitlines()
        raise RuntimeError(f"edarm-sim --pty did not print a pty path ({lines[-1] if lines else 'no output'})")
    return proc, line


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="benchmarks/bench_latency.py", description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=1000, help="requests per endpoint (default 1000)")
    ap.add_argument("--pty", metavar="PATH", help="an already running emulator's pty (default: start edarm-sim --pty)")
    ap.add_argument("--no-pty", action="store_true", help="only the in-process emulator")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    results = [measure("sim://bench-latency", args.n)]
    proc = None
    try:
        if not args.no_pty:
            path = args.pty
            if not path:
                try:
                    proc, path = start_pty_emulator()
                except (OSError, RuntimeError) as exc:
                    print(f"bench_latency: pty skipped: {exc}", file=sys.stderr)
            if path:
                results.append(measure(path, args.n))
    finally:
        if proc is not None:
            proc.terminate()
            proc.wait(timeout=5)
    if args.json:
        print(json.dumps(results, indent=2))
        return 0
    for r in results:
        print(f"{r['url']}: status round trip over {r['requests']} requests")
        if "virtual_ms" in r:
            v = r["virtual_ms"]
            print(f"  emulated (virtual time): median {v['median']:.2f} ms, p99 {v['p99']:.2f} ms")
        w = r["wall_ms"]
        print(f"  wall clock:              median {w['median']:.3f} ms, p99 {w['p99']:.3f} ms")
    return 0


if __name__ == "__main__":
    sys.exit(main())
