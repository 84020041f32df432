"""`edarm-sim steps`: steady-state error of a reference step per joint, ADRC vs the PD
baseline, one joint alone and all joints together (the paper's two experiments, ch. 5.4).

Runs in-process in virtual time through the protocol (home, ctl, step, status).
"""

from __future__ import annotations

import edarm_protocol as P

from .client import InProcessHost
from .emulator import Emulator, SimError

SETTLE_S = 3.0


def _settle(host: InProcessHost, seconds: float) -> None:
    end = host.emu.clock() + seconds
    while host.emu.clock() < end:
        if host.line(min(0.25, end - host.emu.clock())) is None:
            host.send("status")  # keep the host watchdog fed


def _status(host: InProcessHost):
    reply = host.request("status")
    return reply.status()


def _step(host: InProcessHost, joints, delta: int, controller: str) -> dict:
    for j in joints:
        reply = host.request("ctl", j, controller)
        if not isinstance(reply, P.Ok):
            raise SimError(f"steps: ctl {j} {controller} refused: {reply}")
    _settle(host, 0.5)
    st = _status(host)
    targets = {j: st.joint(j).position + delta for j in joints}
    reply = host.request("step", **targets)
    if not isinstance(reply, P.Ok):
        raise SimError(f"steps: step refused: {reply}")
    _settle(host, SETTLE_S)
    st = _status(host)
    out = {}
    for j in joints:
        js = st.joint(j)
        out[j] = {"error_counts": js.position - targets[j], "faults": js.fault_names}
    # back where we started, so the next trial starts from the same pose
    back = {j: targets[j] - delta for j in joints}
    host.request("step", **back)
    _settle(host, SETTLE_S)
    return out


def run_steps(
    delta: int = 400, *, seed: int = 0, params=None, config=None, faults=(), log_path=None, fidelity=None
) -> dict:
    emu = Emulator(config, params, seed=seed, faults=faults, log_path=log_path, fidelity=fidelity)
    try:
        host = InProcessHost(emu)
        emu.host_open()
        host.request("hello")
        try:
            host.home(timeout_s=60.0)
        except SimError as exc:
            raise SimError(f"steps: {exc}") from None
        names = list(emu.names)
        _settle(host, 1.0)
        result = {"delta_counts": delta, "settle_s": SETTLE_S, "alone": {}, "together": {}}
        for controller in ("adrc", "pd"):
            for sign, label in ((1, "up"), (-1, "down")):
                for j in names:
                    r = _step(host, [j], sign * delta, controller)[j]
                    result["alone"].setdefault(j, {})[f"{controller}_{label}"] = r["error_counts"]
                together = _step(host, names, sign * delta, controller)
                for j, r in together.items():
                    result["together"].setdefault(j, {})[f"{controller}_{label}"] = r["error_counts"]
        return result
    finally:
        emu.close()
