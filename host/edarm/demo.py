"""The main job: the paper's PD-versus-ADRC step experiment (004 ch. 5) on the (emulated) arm.

    design -> home -> Ziegler-Nichols on the arm -> single-joint and simultaneous steps under
    PD and ADRC -> metrics (step_info, steady-state error, peak drive, time-optimal bound T*)
    -> table, metrics.json, one PNG per joint, one CSV per response.

Step sizes: the base step is the paper's 1000 counts (20.7 deg, ch. 5.3). The shoulder,
elbow and wrist step by the same joint angle, converted with each joint's counts per degree
from the config, so the four responses are comparable and every step stays well inside the
joint's range from its park position (config homing.park_counts, mid-range).
"""

from __future__ import annotations

import dataclasses
import json
import os
import pathlib
import time
from collections.abc import Callable, Mapping

import numpy as np

from edarm_config import ziegler_nichols_pd

from edarm_config.errors import BoardRefused, UsageError

DEMO_JOINTS = ("base", "shoulder", "elbow", "wrist_pitch")
PAPER_BASE_STEP_COUNTS = 1000  # paper ch. 5.3: "a reference of 1000 counts" (base)
PAPER_PD_ERROR_PCT = 5.0  # paper ch. 5.4.1: PD error "around 5 % or greater"
DEFAULT_PORT = "sim://demo?seed=1"
ADRC_MAX_SSE_COUNTS = 1.0  # |steady-state error| <= 1 count
ADRC_MAX_OVERSHOOT_PCT = 5.0
STEP_DURATION_S = 2.5  # long enough for PD to come to rest after saturation

# Ziegler-Nichols point from a relay experiment (Astrom-Hagglund) on the arm: a P-only gain
# search cannot find it on this plant (quantized encoder + friction damp every small
# oscillation, and large ones trip the bridge current limit before they sustain).
RELAY_AMPLITUDE = 0.5  # drive: enough to break away the gravity-loaded joints
RELAY_HYSTERESIS_COUNTS = 2.0  # above the 1-count quantization, so it cannot chatter
RELAY_DURATION_S = 2.0


@dataclasses.dataclass
class Run:
    joint: str
    controller: str  # "adrc" | "pd"
    mode: str  # "single" | "simultaneous"
    delta: int
    t: np.ndarray
    y: np.ndarray
    r: np.ndarray
    u: np.ndarray
    metrics: dict


# ------------------------------------------------------------------ analysis (pure functions)


def check_signs(signs: str) -> None:
    """Step directions: one + or - per joint (base, shoulder, elbow, wrist_pitch)."""
    if len(signs) != len(DEMO_JOINTS) or set(signs) - {"+", "-"}:
        raise UsageError(
            f"signs must be {len(DEMO_JOINTS)} characters of + or - ({', '.join(DEMO_JOINTS)}), got {signs!r}"
        )


def step_sizes(config, signs: str = "++++") -> dict[str, int]:
    """Base: the paper's 1000 counts; the others: the same joint angle in their own counts,
    in the directions `signs` gives (check_signs)."""
    check_signs(signs)
    base = config.joint("base")
    angle = PAPER_BASE_STEP_COUNTS / base.counts_per_unit
    return {
        name: (1 if sign == "+" else -1) * int(round(angle * config.joint(name).counts_per_unit))
        for name, sign in zip(DEMO_JOINTS, signs)
    }


# ------------------------------------------------------------------ plant bound (emulator)


def time_optimal_on_plant(
    config,
    joint: str,
    start: Mapping[str, int],
    delta: float,
    drive_limit: float,
    params=None,
    max_s: float = 10.0,
    supply_v: float | None = None,
) -> float:
    """T* on the emulator's plant (bang-bang bound, no current limiter):
    hil_sim.optimal.time_optimal_rest_to_rest. supply_v: the bridge supply (default: the
    config's); the payload is the params' own."""
    from hil_sim.optimal import time_optimal_rest_to_rest

    return time_optimal_rest_to_rest(
        config, joint, delta, drive_limit=drive_limit, start=start, params=params, supply_v=supply_v, max_s=max_s
    )


# ------------------------------------------------------------------ experiments on the arm


def _park(arm, timeout: float = 30.0) -> dict[str, int]:
    park = {j.name: int(j.homing.park_counts) for j in arm.config.joints if j.name in DEMO_JOINTS}
    for name in DEMO_JOINTS:
        arm.set_controller(name, "adrc")
    arm.move(park, wait=True, timeout=timeout)
    arm.link.wait(0.3)
    return park


def ultimate_gain(arm, joint: str) -> tuple[float, float, float]:
    """Relay experiment on the arm: the joint relays +-RELAY_AMPLITUDE about its reference;
    the describing function of the steady oscillation gives Ku = 4d/(pi a) and Tu
    (edarm_codegen.identify.relay_autotune). Returns (Ku drive/count, Tu s, amplitude counts)."""
    from edarm_codegen.identify import relay_autotune

    arm.set_relay(joint, RELAY_AMPLITUDE, RELAY_HYSTERESIS_COUNTS)
    try:
        rec = arm.record(RELAY_DURATION_S)
    finally:
        arm.set_controller(joint, "adrc")
    faults = arm.status()["joints"][joint]["faults"]
    if faults:
        raise BoardRefused(f"{joint}: relay experiment faulted ({', '.join(faults)})")
    try:
        res = relay_autotune(rec["t"], rec[joint]["pos"], rec[joint]["drive"])
    except ValueError as exc:
        raise BoardRefused(f"{joint}: relay experiment gave no usable oscillation ({exc})") from None
    return res.ku, res.tu, res.amplitude_counts


def _multi_step(arm, deltas: Mapping[str, int], controller: str, duration: float) -> list[Run]:
    results = arm.step_test_many(deltas, controller, duration=duration)
    return [
        Run(
            name,
            controller,
            "simultaneous" if len(deltas) > 1 else "single",
            int(deltas[name]),
            res.t,
            res.y,
            res.r,
            res.u,
            res.metrics,
        )
        for name, res in results.items()
    ]


def run_demo(
    url: str | None = None,
    out_dir: str | os.PathLike = "demo_out",
    log: Callable[[str], None] = print,
    config=None,
    pd_source: str = "zn",
    signs: str = "++++",
) -> dict:
    """pd_source "zn": PD gains from the relay / Ziegler-Nichols experiment on the arm;
    "config": the PD gains of the config (kp, td, or ku/tu through Table 4.1)."""
    check_signs(signs)  # before anything connects
    if pd_source not in ("zn", "config"):
        raise UsageError(f"pd gains must come from 'zn' or 'config' (got {pd_source!r})")
    from edarm_codegen.design import design_config

    from .arm import connect

    wall0 = time.perf_counter()
    out = pathlib.Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    with connect(url or DEFAULT_PORT, config=config) as arm:
        cfg = arm.config
        designs = {d.name: d for d in design_config(cfg)}
        deltas = step_sizes(cfg, signs)
        log("edarm demo: PD versus ADRC on %s (%s), config %s" % (arm.link.url, cfg.robot, cfg.config_hash))
        log("")
        log("1. designed ADRC gains (config/ed7220c.toml -> edarm-design):")
        log(f"   {'joint':<12}{'w0':>6}{'wc':>6}{'beta':>30}{'kp':>7}{'kd':>5}{'b0':>9}  method")
        for name in DEMO_JOINTS:
            d = designs[name]
            beta = "[" + ", ".join(f"{b:.4g}" for b in d.beta) + "]"
            log(f"   {name:<12}{d.omega_o:>6g}{d.omega_c:>6g}{beta:>30}{d.kp:>7g}{d.kd:>5g}{d.b0:>9g}  {d.method}")

        log("")
        log("2. homing all joints ...")
        arm.home()
        park = _park(arm)

        pd_gains = {}
        if pd_source == "config":
            log("3. PD gains from the config (no experiment):")
            for name in DEMO_JOINTS:
                j = cfg.joint(name)
                arm.set_pd_gains(name, j.pd.kp, j.pd.td)
                pd_gains[name] = {"ku": j.pd.ku, "tu_s": j.pd.tu, "kp": j.pd.kp, "td_s": j.pd.td, "source": "config"}
                log(f"   {name:<12} PD Kp = {j.pd.kp:.4g}, Td = {j.pd.td * 1000:.2f} ms")
        else:
            log(
                f"3. Ziegler-Nichols on the arm (relay +-{RELAY_AMPLITUDE:g} drive, hysteresis "
                f"{RELAY_HYSTERESIS_COUNTS:g} counts; Kp = 0.8 Ku, Td = Tu/8):"
            )
            for name in DEMO_JOINTS:
                ku, tu, amp = ultimate_gain(arm, name)
                kp, td = ziegler_nichols_pd(ku, tu)
                arm.set_pd_gains(name, kp, td)
                pd_gains[name] = {
                    "ku": ku,
                    "tu_s": tu,
                    "relay_amplitude_counts": amp,
                    "kp": kp,
                    "td_s": td,
                    "source": "relay",
                }
                log(
                    f"   {name:<12} oscillation +-{amp:.1f} counts, Ku = {ku:.4g} drive/count, Tu = {tu * 1000:.1f} ms"
                    f"  ->  PD Kp = {kp:.4g}, Td = {td * 1000:.2f} ms"
                )
                _park(arm)

        log(
            "4. steps (%s): single joint, then all four at once, each under PD and ADRC"
            % ", ".join(f"{n} {deltas[n]:+d}" for n in DEMO_JOINTS)
        )
        runs: list[Run] = []
        for controller in ("pd", "adrc"):
            for name in DEMO_JOINTS:
                _park(arm)
                runs += _multi_step(arm, {name: deltas[name]}, controller, STEP_DURATION_S)
            _park(arm)
            runs += _multi_step(arm, deltas, controller, STEP_DURATION_S)
        _park(arm)
        for name in DEMO_JOINTS:
            arm.set_controller(name, "adrc")
        # T* on the same physics: the emulator's own plant parameters when the port is sim://.
        emulator = getattr(arm.link.port, "emulator", None)
        plant_params = getattr(emulator, "params", None)

    t_star = {}
    for run in runs:
        key = (run.joint, run.delta)
        if key not in t_star:
            t_star[key] = time_optimal_on_plant(
                cfg, run.joint, park, run.delta, cfg.joint(run.joint).adrc.drive_limit, params=plant_params
            )
    records = []
    for run in runs:
        ts = t_star[(run.joint, run.delta)]
        m = run.metrics
        run.metrics = dict(
            m,
            peak_drive=float(np.max(np.abs(run.u))) if run.u.size else 0.0,
            time_optimal_s=ts,
            settling_over_optimal=(m["settling_time_s"] / ts if m["settling_time_s"] is not None and ts > 0 else None),
        )
        records.append(
            {
                "joint": run.joint,
                "controller": run.controller,
                "mode": run.mode,
                "delta_counts": run.delta,
                **{
                    k: run.metrics[k]
                    for k in (
                        "rise_time_s",
                        "settling_time_s",
                        "overshoot_pct",
                        "steady_state_error_counts",
                        "steady_state_error_pct",
                        "peak_drive",
                        "time_optimal_s",
                        "settling_over_optimal",
                    )
                },
            }
        )
    wall = time.perf_counter() - wall0
    result = {
        "url": url or DEFAULT_PORT,
        "config_hash": cfg.config_hash,
        "pd_gains": pd_gains,
        "runs": records,
        "conclusions": conclusions(records, pd_gains),
        "wall_s": wall,
    }
    write_outputs(out, runs, result)
    return result


# ------------------------------------------------------------------ reporting


def conclusions(records: list[dict], pd_gains: Mapping[str, dict] | None = None) -> dict[str, str]:
    by = {(r["joint"], r["controller"], r["mode"]): r for r in records}
    lines = {}
    for name in DEMO_JOINTS:
        a1, a2 = by.get((name, "adrc", "single")), by.get((name, "adrc", "simultaneous"))
        p1, p2 = by.get((name, "pd", "single")), by.get((name, "pd", "simultaneous"))
        if not all((a1, a2, p1, p2)):
            continue
        worst = max(abs(a1["steady_state_error_counts"]), abs(a2["steady_state_error_counts"]))
        overshoot = max(a1["overshoot_pct"] or 0.0, a2["overshoot_pct"] or 0.0)
        reproduced = p1["steady_state_error_pct"] >= 0.5 * PAPER_PD_ERROR_PCT
        g = (pd_gains or {}).get(name)
        kp = f" (Kp {g['kp']:.3g}/count)" if g else ""
        label = "config PD" if g and g.get("source") == "config" else "Ziegler-Nichols PD"
        lines[name] = (
            f"ADRC |error| <= {worst:.0f} count, overshoot <= {overshoot:.1f} % (paper: 'almost zero'). "
            f"{label}{kp}: {p1['steady_state_error_pct']:.2f} % alone, "
            f"{p2['steady_state_error_pct']:.2f} % with all joints moving (paper: ~{PAPER_PD_ERROR_PCT:g} % or more, "
            f"worse together): {'reproduced' if reproduced else 'not reproduced on the emulated arm'}."
        )
    return lines


def _fmt(v, spec):
    return "-" if v is None else format(v, spec)


def table(records: list[dict]) -> str:
    head = (
        f"{'joint':<12}{'ctl':<5}{'mode':<13}{'step':>6}{'rise s':>8}{'settle s':>9}{'OS %':>7}"
        f"{'ss err':>8}{'ss %':>7}{'peak u':>7}{'T* s':>7}{'Ts/T*':>7}"
    )
    rows = [head, "-" * len(head)]
    for r in records:
        rows.append(
            f"{r['joint']:<12}{r['controller']:<5}{r['mode']:<13}{r['delta_counts']:>6d}"
            f"{_fmt(r['rise_time_s'], '.3f'):>8}{_fmt(r['settling_time_s'], '.3f'):>9}"
            f"{_fmt(r['overshoot_pct'], '.1f'):>7}{r['steady_state_error_counts']:>8.1f}"
            f"{r['steady_state_error_pct']:>7.2f}{r['peak_drive']:>7.2f}"
            f"{r['time_optimal_s']:>7.3f}{_fmt(r['settling_over_optimal'], '.2f'):>7}"
        )
    return "\n".join(rows)


def write_outputs(out: pathlib.Path, runs: list[Run], result: dict) -> None:
    from .plotting import atomic_path, write_csv

    for run in runs:
        write_csv(
            str(out / f"{run.joint}_{run.controller}_{run.mode}.csv"),
            {"t_s": run.t, "reference_counts": run.r, "position_counts": run.y, "drive": run.u},
        )
    for name in DEMO_JOINTS:
        mine = [r for r in runs if r.joint == name]
        if mine:
            demo_figure(name, mine, out / f"{name}.png")
    with atomic_path(str(out / "metrics.json")) as tmp:
        pathlib.Path(tmp).write_text(json.dumps(result, indent=2) + "\n")


def demo_figure(joint: str, runs: list[Run], path: pathlib.Path) -> None:
    """Responses (top) and drive signals (bottom), single joint (left) and all joints moving
    (right), PD and ADRC overlaid."""
    from .plotting import pyplot_free as plt  # no global backend switch

    fig, axes = plt.subplots(2, 2, figsize=(11, 6.5), sharex=True)
    colours = {"pd": "tab:orange", "adrc": "tab:blue"}
    for col, mode in enumerate(("single", "simultaneous")):
        for run in (r for r in runs if r.mode == mode):
            c = colours[run.controller]
            label = f"{run.controller.upper()} (ss err {run.metrics['steady_state_error_counts']:.1f} counts)"
            axes[0, col].plot(run.t, run.y - run.y[0], color=c, label=label)
            axes[1, col].plot(run.t, run.u, color=c, label=run.controller.upper())
        if any(r.mode == mode for r in runs):
            ref = next(r for r in runs if r.mode == mode)
            axes[0, col].plot(ref.t, ref.r - ref.y[0], "k--", lw=0.8, label="reference")
        axes[0, col].set_title(f"{joint}: {'alone' if mode == 'single' else 'all four joints stepping'}")
        axes[0, col].set_ylabel("position change (counts)")
        axes[1, col].set_ylabel("drive (-1..1)")
        axes[1, col].set_xlabel("time since step (s)")
        for ax in axes[:, col]:
            ax.grid(True, alpha=0.3)
            ax.legend(loc="best", fontsize=8)
    fig.tight_layout()
    from .plotting import atomic_path

    with atomic_path(str(path)) as tmp:
        fig.savefig(tmp, dpi=90, format="png")
    plt.close(fig)
