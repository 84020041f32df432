"""Board status and telemetry as plain data (the `status --json` object, numpy arrays), the
status table `edarm status` prints, and the fault check every wait loop runs."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

import edarm_protocol as proto
from edarm_config.errors import BoardRefused


def raise_faults(st: proto.Status, joints: Mapping[str, int]) -> None:
    """BoardRefused (exit 1) when the e-stop or a fault on one of `joints` is latched."""
    if st.board_faults & 1:
        raise BoardRefused("e-stop latched (run `edarm clear`)", code="E_ESTOP")
    bad = [j for j in st.joints if j.name in joints and j.faults]
    if bad:
        raise BoardRefused(
            "fault latched: " + ", ".join(f"{j.name} {'/'.join(j.fault_names)}" for j in bad) + " (run `edarm clear`)",
            code="E_FAULT",
        )


def homing_label(homing: str, homed: bool) -> str:
    """The homing column: the homing state machine's state, except that a joint whose
    homing finished but whose position is no longer trusted (an encoder fault clears the
    homed flag) reads `lost`, matching the JSON's `homed: false`."""
    if homing == "homed" and not homed:
        return "lost"
    return homing


def status_dict(st: proto.Status, config, period_s: float, capacity: int | None = None) -> dict:
    joints = {}
    for j in st.joints:
        try:
            jc = config.joint(j.name)
            unit, pos_units = jc.unit, float(jc.to_units(j.position))
        except (KeyError, ValueError):
            unit, pos_units = None, None
        joints[j.name] = {
            "position": j.position,
            "position_units": pos_units,
            "unit": unit,
            "target": j.target,
            "reference": j.reference,
            "drive": j.drive,
            "current_a": j.current_a,
            "controller": j.controller,
            "homing": j.homing,
            "homed": j.homed,
            "moving": j.moving,
            "faults": j.fault_names,
            "flags": proto.bit_names(j.flags, proto.JOINT_FLAGS),
        }
    return {
        "tick": st.tick,
        "time_s": st.tick * period_s,
        "board_faults": st.board_fault_names,
        "overruns": st.overruns,
        "queue_free": st.queue_free,
        "queue_waiting": st.queue_waiting,
        "queue_used": max(0, capacity - st.queue_free) if capacity else None,
        "queue_applied": st.queue_applied,
        "frames_applied": st.frames_applied,
        "link": dict(st.link),
        "joints": joints,
    }


def telemetry_arrays(lines: list, period_s: float) -> dict:
    """{"t", "tick", joint: {"pos", "ref", "drive", "current", "flags"}} from telemetry lines:
    readable `t` lines (Telemetry) or compact `T` lines (CompactTelemetry, decoded all at once,
    vectorised); a list that holds both (the format changed mid-recording) is merged by tick."""
    compact = [m for m in lines if isinstance(m, proto.CompactTelemetry)]
    text = [m for m in lines if not isinstance(m, proto.CompactTelemetry)]
    parts = []
    if compact:
        d = proto.decode_compact(compact, compact[0].names)
        names = [k for k, v in d.items() if isinstance(v, dict)]
        parts.append(
            (
                d["tick"],
                {
                    n: {
                        "pos": d[n]["position"].astype(float),
                        "ref": d[n]["reference"].astype(float),
                        "drive": d[n]["drive"],
                        "current": d[n]["current"],
                        "flags": d[n]["flags"],
                    }
                    for n in names
                },
            )
        )
    if text:
        tick = np.array([m.tick for m in text], dtype=np.int64)
        joints = {}
        for idx, j in enumerate(text[0].joints):
            joints[j.name] = {
                "pos": np.array([m.joints[idx].position for m in text], dtype=float),
                "ref": np.array([m.joints[idx].reference for m in text], dtype=float),
                "drive": np.array([m.joints[idx].drive for m in text], dtype=float),
                "current": np.array([m.joints[idx].current_a for m in text], dtype=float),
                "flags": np.array([m.joints[idx].flags for m in text], dtype=np.int64),
            }
        parts.append((tick, joints))
    if not parts:
        return {"t": np.zeros(0), "tick": np.zeros(0, dtype=np.int64)}
    if len(parts) == 1:
        tick, joints = parts[0]
    else:
        tick = np.concatenate([p[0] for p in parts])
        order = np.argsort(tick, kind="stable")
        tick = tick[order]
        common = [n for n in parts[0][1] if all(n in p[1] for p in parts)]
        joints = {n: {k: np.concatenate([p[1][n][k] for p in parts])[order] for k in parts[0][1][n]} for n in common}
    out: dict = {"tick": tick, "t": (tick - tick[0]) * period_s}
    out.update(joints)
    return out


def format_status(st: dict) -> str:
    """The text `edarm status` prints, from status_dict()."""
    used = st["queue_used"]
    cap = None if used is None else used + st["queue_free"]
    lines = [
        f"time {st['time_s']:.3f} s  board faults: {', '.join(st['board_faults']) or 'none'}  "
        f"queue {used if used is not None else '?'}/{cap if cap is not None else '?'}  "
        f"overruns {st['overruns']}",
        f"{'joint':12s} {'position':>9s} {'value':>11s} {'target':>8s} {'drive':>7s} {'ctl':5s} {'homing':11s} faults",
    ]
    for name, j in st["joints"].items():
        val = "-" if j["position_units"] is None else f"{j['position_units']:.2f} {j['unit']}"
        lines.append(
            f"{name:12s} {j['position']:9d} {val:>11s} {j['target']:8d} {j['drive']:7.3f} "
            f"{j['controller']:5s} {homing_label(j['homing'], j['homed']):11s} "
            f"{','.join(j['faults']) or '-'}"
        )
    lines.append("link: " + " ".join(f"{k}={v}" for k, v in st["link"].items()))
    return "\n".join(lines)
