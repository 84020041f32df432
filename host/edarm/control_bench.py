"""ADRC against PD on the emulated arm, off the happy path: the experiments behind the demo's
side-by-side tables and the "must show" figures of the control design.

    python -m edarm.control_bench [--full] [--variant NAME] [--json] [--plot PNG]     (also: make bench-control)

Every experiment goes through the Arm API on an in-process emulator (sim://), so the
firmware's own controller runs against the native plant. A *variant* is a plant the
controller was not designed for: payload, inertia, friction, supply, b0 mismatch, backlash
(docs/design.md, "Robustness"). T* is the rigid plant's (the play is not in the bound). Per variant and joint:

* steps up and down (the paper's 20.7 deg), small steps of 5, 20 and 50 counts, all joints at
  once, under ADRC, the Ziegler-Nichols PD (relay experiment on the nominal arm) and the
  config's PD; settling and overshoot about the reference (edarm.metrics), against T*, the
  time-optimal rest-to-rest time on the same plant;
* disturbance rejection while holding: a torque step and a payload picked up;
* LSPB tracking through the setpoint queue (RMS of reference - position);
* a profiled `move` at the configured speed and acceleration (no FOLLOWING allowed).

Nothing here tunes PD: the Ziegler-Nichols gains are what the relay experiment gives.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import json
import math
import pathlib
import re
import sys
import tempfile
import time
from collections.abc import Callable, Iterable

import numpy as np

from edarm_config import load_config, ziegler_nichols_pd
from edarm_config.errors import BoardRefused, LinkError


JOINTS = ("base", "shoulder", "elbow", "wrist_pitch")
GRAVITY_JOINTS = ("shoulder", "elbow", "wrist_pitch")
PAPER_STEP_DEG = 1000 / 48.387096  # the paper's 1000 base counts, as a joint angle
SMALL_STEPS = (5, 20, 50)
STEP_S = 1.5  # record after a step (the slowest T* is ~1 s)
HOLD_S = 2.0  # record after a disturbance
RATE_HZ = 200
TORQUE_FRACTION = 0.15  # torque step = this fraction of the joint's stall torque
PICKUP_KG = 1.0  # rated payload (paper Table A.1)
BACK_WITHIN_S = 0.3  # disturbance: back within +-1 count this fast
RECOVERY_BAND_COUNTS = 1.0

# Must-show limits (ADRC)
SSE_MAX = 1.0
OVERSHOOT_MAX_PCT = 2.0
LARGE_TS_OVER_TSTAR = 1.3
SMALL_TS_OVER_TSTAR = 3.0


@dataclasses.dataclass(frozen=True)
class Variant:
    name: str
    note: str
    payload_kg: float = 0.0
    inertia: float = 1.0  # scales every inertia (rotor, links, base, joint)
    friction: float = 1.0  # scales every friction coefficient
    supply: float = 1.0  # fraction of the nominal supply
    b0_design_over_plant: float = 1.0  # realised by the plant's inertia (see plant_text)
    backlash_counts: float = 0.0  # joint-side play, motor-encoder counts (emulator fidelity option)

    def url_faults(self, nominal_v: float) -> list[str]:
        return [f"supply_sag,v={nominal_v * self.supply:g}"] if self.supply != 1.0 else []

    def url_options(self) -> list[str]:
        return [f"backlash_counts={self.backlash_counts:g}"] if self.backlash_counts else []


VARIANTS = (
    Variant("nominal", "the plant the gains were designed for (no payload)"),
    Variant("payload 0.5 kg", "0.5 kg at the gripper, arm near horizontal", payload_kg=0.5),
    Variant("payload 1 kg", "rated payload, arm near horizontal", payload_kg=1.0),
    Variant("inertia x0.5", "every inertia halved", inertia=0.5),
    Variant("inertia x1.5", "every inertia x1.5", inertia=1.5),
    Variant("friction x0.5", "every friction coefficient halved", friction=0.5),
    Variant("friction x2", "every friction coefficient doubled", friction=2.0),
    Variant("supply -20%", "bridge supply 19.2 V instead of 24 V", supply=0.8),
    Variant("b0 design x0.5", "design b0 half the plant's (plant inertia x0.5)", b0_design_over_plant=0.5),
    Variant("b0 design x2", "design b0 twice the plant's (plant inertia x2)", b0_design_over_plant=2.0),
    Variant(
        "backlash",
        "8 motor counts of play between motor (encoder) and joint (the emulator's 'realistic' value, docs/emulator.md)",
        backlash_counts=8.0,
    ),
)
DEFAULT_VARIANTS = ("nominal", "payload 1 kg", "friction x2", "supply -20%", "backlash")

_INERTIA_KEYS = (
    "rotor_inertia_kg_m2",
    "upper_arm_inertia_kg_m2",
    "forearm_inertia_kg_m2",
    "wrist_inertia_kg_m2",
    "base_inertia_kg_m2",
    "joint_inertia",
)
_FRICTION_KEYS = ("coulomb_nm", "stiction_nm", "viscous_nm_s_per_rad", "load_coulomb_coeff", "load_stiction_coeff")


def variant_by_name(name: str) -> Variant:
    for v in VARIANTS:
        if v.name == name:
            return v
    raise KeyError(f"no variant {name!r} (variants: {', '.join(v.name for v in VARIANTS)})")


def _scale_keys(text: str, keys: Iterable[str], factor: float) -> str:
    for key in keys:

        def repl(m):
            return f"{m.group(1)}{float(m.group(2)) * factor:.9g}"

        text = re.sub(rf"^(\s*{key}\s*=\s*)([-+0-9.eE]+)", repl, text, flags=re.M)
    return text


def plant_text(variant: Variant, base_text: str) -> str:
    """The emulator's plant parameter file for a variant (hil_sim/params/ed7220c.toml edited).
    A b0 mismatch is made on the plant side: its input gain b0 = torque/inertia scales as
    1/inertia, so 'design b0 x2' is the nominal firmware on a plant with twice the inertia."""
    text = base_text
    inertia = variant.inertia * variant.b0_design_over_plant
    if inertia != 1.0:
        text = _scale_keys(text, _INERTIA_KEYS, inertia)
    if variant.friction != 1.0:
        text = _scale_keys(text, _FRICTION_KEYS, variant.friction)
    if variant.payload_kg:
        text = re.sub(
            r"^(\s*payload_kg\s*=\s*)([-+0-9.eE]+)", lambda m: f"{m.group(1)}{variant.payload_kg:g}", text, flags=re.M
        )
    return text


# ------------------------------------------------------------------ the arm for a variant


class Bench:
    """Opens emulated arms for variants (parameter files in a private temp folder)."""

    def __init__(self, config=None, seed: int = 1):
        from hil_sim.params import DEFAULT_PARAMS

        self.config = config or load_config()
        self.seed = seed
        self._tmp = tempfile.TemporaryDirectory(prefix="edarm-bench-")
        self._base_text = pathlib.Path(DEFAULT_PARAMS).read_text()
        self._count = 0

    def close(self):
        self._tmp.cleanup()

    def params_path(self, variant: Variant) -> pathlib.Path:
        path = pathlib.Path(self._tmp.name) / (re.sub(r"[^a-z0-9]+", "_", variant.name.lower()) + ".toml")
        if not path.exists():
            path.write_text(plant_text(variant, self._base_text))
        return path

    @contextlib.contextmanager
    def arm(self, variant: Variant, homed: bool = True):
        """A fresh emulated board with this variant's plant, homed at power-up."""
        import hil_sim.protocol_sim as protocol_sim

        from .arm import connect

        self._count += 1
        name = f"bench{self._count}"
        query = [f"seed={self.seed}", f"params={self.params_path(variant)}", f"homed={int(homed)}"]
        query += [f"fault={f}" for f in variant.url_faults(self.config.board.supply_voltage_v)]
        query += variant.url_options()
        url = f"sim://{name}?" + "&".join(query)
        arm = connect(url, config=self.config)
        try:
            yield arm
        finally:
            arm.close()
            protocol_sim.discard(name)


def emulator(arm):
    emu = getattr(getattr(arm.link, "port", None), "emulator", None)
    if emu is None:
        raise BoardRefused("this experiment injects plant disturbances: it needs the emulator (sim://)")
    return emu


def park_positions(config) -> dict[str, int]:
    return {n: int(config.joint(n).homing.park_counts) for n in JOINTS}


def park(arm, timeout: float = 30.0) -> None:
    """Every demo joint under ADRC at its park pose; a fault on the way is cleared and the park
    tried once more (the experiment that follows records what happens)."""
    for attempt in range(2):
        for n in JOINTS:
            arm.set_controller(n, "adrc")
        try:
            arm.move(park_positions(arm.config), wait=True, timeout=timeout)
            break
        except (BoardRefused, LinkError):
            if attempt:
                raise
            arm.clear()
            arm.link.wait(0.2)
    arm.link.wait(0.3)


def faults_of(arm, joints) -> dict[str, list[str]]:
    st = arm.status()["joints"]
    return {n: st[n]["faults"] for n in joints if st[n]["faults"]}


def recover(arm) -> None:
    """After a fault: clear, and put every joint back under ADRC at its park pose."""
    arm.clear()
    arm.link.wait(0.2)
    park(arm)


# ------------------------------------------------------------------ T* (time-optimal bound)


class TimeOptimal:
    """T* per (variant, joint, delta), memoised: bang-bang on the variant's own plant."""

    def __init__(self, bench: Bench):
        self.bench = bench
        self._memo: dict = {}

    def __call__(self, variant: Variant, joint: str, delta: int) -> float:
        key = (variant.name, joint, int(delta))
        if key not in self._memo:
            from hil_sim.params import load_params

            from .demo import time_optimal_on_plant

            cfg = self.bench.config
            params = load_params(self.bench.params_path(variant), joint_names=cfg.joint_names)
            self._memo[key] = time_optimal_on_plant(
                cfg,
                joint,
                park_positions(cfg),
                delta,
                cfg.joint(joint).adrc.drive_limit,
                params=params,
                supply_v=cfg.board.supply_voltage_v * variant.supply,
            )
        return self._memo[key]


# ------------------------------------------------------------------ PD gains


def zn_gains(arm, joints=JOINTS) -> dict[str, dict]:
    """Ziegler-Nichols PD from the relay experiment on this arm (edarm.demo.ultimate_gain)."""
    from .demo import ultimate_gain

    out = {}
    for n in joints:
        ku, tu, amp = ultimate_gain(arm, n)
        kp, td = ziegler_nichols_pd(ku, tu)
        out[n] = {"ku": ku, "tu_s": tu, "relay_amplitude_counts": amp, "kp": kp, "td_s": td, "source": "relay"}
        park(arm)
    return out


def config_pd_gains(config, joints=JOINTS) -> dict[str, dict]:
    return {n: {"kp": config.joint(n).pd.kp, "td_s": config.joint(n).pd.td, "source": "config"} for n in joints}


def apply_pd(arm, gains: dict[str, dict]) -> None:
    for n, g in gains.items():
        arm.set_pd_gains(n, g["kp"], g["td_s"])


CONTROLLERS = ("adrc", "pd_zn", "pd_config")


def use_controller(arm, joints, controller: str, pd: dict[str, dict[str, dict]]) -> None:
    kind = "adrc" if controller == "adrc" else "pd"
    if kind == "pd":
        apply_pd(arm, {n: pd[controller][n] for n in joints})
    for n in joints:
        arm.set_controller(n, kind)


# ------------------------------------------------------------------ experiments


def step_runs(
    arm,
    variant: Variant,
    deltas: dict[str, int],
    controller: str,
    pd,
    t_star: TimeOptimal,
    kind: str,
    duration: float = STEP_S,
) -> list[dict]:
    """Raw steps on the joints of `deltas` at once; one record per joint."""
    park(arm)
    use_controller(arm, deltas, controller, pd)
    arm.link.wait(0.3)
    mode = "simultaneous" if len(deltas) > 1 else "single"
    records = []
    try:
        results = arm.step_test_many(
            deltas, "adrc" if controller == "adrc" else "pd", duration=duration, rate_hz=RATE_HZ
        )
    except (BoardRefused, LinkError) as exc:
        for n, d in deltas.items():
            records.append(_record(variant, "step", n, controller, kind, mode, d, fault=str(exc)))
        recover(arm)
        return records
    faulted = faults_of(arm, deltas)
    for n, res in results.items():
        ts_star = t_star(variant, n, res.delta)
        m = res.metrics
        settle = m["settling_time_s"]
        rec = _record(
            variant,
            "step",
            n,
            controller,
            kind,
            mode,
            res.delta,
            fault="/".join(faulted.get(n, [])) or None,
            settling_time_s=settle,
            overshoot_pct=m["overshoot_pct"],
            rise_time_s=m["rise_time_s"],
            steady_state_error_counts=m["steady_state_error_counts"],
            steady_state_error_pct=m["steady_state_error_pct"],
            band_counts=m["settling_band_counts"],
            peak_drive=float(np.max(np.abs(res.u))) if res.u.size else 0.0,
            time_optimal_s=ts_star,
            settling_over_optimal=(settle / ts_star if settle is not None and ts_star > 0 else None),
        )
        rec["_trace"] = (res.t, res.y, res.r, res.u)
        records.append(rec)
    if faulted:
        recover(arm)
    return records


def _record(
    variant: Variant, experiment: str, joint: str, controller: str, kind: str, mode: str, delta, fault=None, **values
) -> dict:
    return {
        "variant": variant.name,
        "experiment": experiment,
        "joint": joint,
        "controller": controller,
        "kind": kind,
        "mode": mode,
        "delta_counts": int(delta) if delta is not None else None,
        "fault": fault,
        **values,
    }


def stall_torque_nm(config, joint: str, supply_v: float | None = None) -> float:
    """Torque at the joint with full drive and the motor stalled (the emulator's plant model)."""
    from hil_sim.optimal import joint_facts

    return joint_facts(config, joint, supply_v=supply_v)["stall_torque_nm"]


def disturbance_run(arm, variant: Variant, joint: str, controller: str, pd, disturbance: str) -> dict:
    """Hold at park, then a disturbance: 'torque' (a step of TORQUE_FRACTION of the stall
    torque, pushing the joint down/negative) or 'pickup' (PICKUP_KG more at the gripper).
    Peak deviation from the hold position, time until back within +-1 count for good."""
    emu = emulator(arm)
    park(arm)
    use_controller(arm, [joint], controller, pd)
    arm.link.wait(0.5)
    if disturbance == "torque":
        nm = -TORQUE_FRACTION * stall_torque_nm(arm.config, joint)
        spec, size = f"torque_step:{joint},nm={nm:.3f}", f"{nm:.1f} N*m"
    else:
        kg = variant.payload_kg + PICKUP_KG
        spec, size = f"payload,kg={kg:g}", f"+{PICKUP_KG:g} kg"
    with arm.recording(RATE_HZ) as rec:
        arm.link.wait(0.2)
        t_inject = arm.link.clock()
        fault = emu.inject(spec)
        arm.link.wait(HOLD_S)
    emu.end_fault(fault)
    data = rec.arrays()
    t, y, r = data["t"], data[joint]["pos"], data[joint]["ref"]
    t_abs = t - t[-1] + arm.link.clock() if t.size else t
    after = t_abs >= t_inject - 1e-9
    hold = float(r[after][0]) if np.any(after) else float(r[-1])
    dev = np.abs(y[after] - hold)
    peak = float(dev.max()) if dev.size else float("nan")
    outside = np.nonzero(dev > RECOVERY_BAND_COUNTS)[0]
    ta = t_abs[after]
    if outside.size == 0:
        back = 0.0
    elif outside[-1] == dev.size - 1:
        back = None
    else:
        back = float(ta[outside[-1] + 1] - t_inject)
    faulted = faults_of(arm, [joint])
    rec_out = _record(
        variant,
        "disturbance",
        joint,
        controller,
        disturbance,
        "hold",
        None,
        fault="/".join(faulted.get(joint, [])) or None,
        size=size,
        peak_deviation_counts=peak,
        back_within_1_count_s=back,
        final_error_counts=float(hold - y[-1]) if y.size else None,
    )
    rec_out["_trace"] = (ta - t_inject, y[after] - hold, np.zeros(int(np.sum(after))), data[joint]["drive"][after])
    if faulted:
        recover(arm)
    else:
        park(arm)
    return rec_out


def lspb_path(start: float, delta: float, vmax: float, amax: float, dt: float) -> list[tuple[float, float]]:
    """Rest-to-rest LSPB from start to start + delta and back, sampled every dt: [(t, position)]."""

    def one(p0, d):
        s = abs(d)
        sign = 1.0 if d >= 0 else -1.0
        if s <= vmax * vmax / amax:
            ta, v = math.sqrt(s / amax), math.sqrt(s * amax)
            tf = 2 * ta
        else:
            ta, v = vmax / amax, vmax
            tf = s / vmax + ta
        out = []
        n = int(math.ceil(tf / dt))
        for k in range(1, n + 1):
            tt = min(k * dt, tf)
            if tt < ta:
                x = 0.5 * amax * tt * tt
            elif tt <= tf - ta:
                x = 0.5 * amax * ta * ta + v * (tt - ta)
            else:
                x = s - 0.5 * amax * (tf - tt) ** 2
            out.append(p0 + sign * x)
        return out

    go = one(start, delta)
    back = one(start + delta, -delta)
    pts = go + [start + delta] * int(round(0.2 / dt)) + back
    return [(dt, p) for p in pts]


def tracking_run(arm, variant: Variant, joint: str, controller: str, pd) -> dict:
    """An LSPB path (half the joint's speed and acceleration limits) streamed through the
    setpoint queue every 10 ms; RMS and peak of reference - position while it runs."""
    park(arm)
    use_controller(arm, [joint], controller, pd)
    arm.link.wait(0.3)
    m = arm.config.joint(joint).motion
    start = arm.positions()[joint]
    delta = int(round(PAPER_STEP_DEG * arm.config.joint(joint).counts_per_unit))
    path = lspb_path(start, delta, 0.5 * m.max_speed_cps, 0.5 * m.max_accel_cps2, 0.01)
    points = [(dt, {joint: int(round(p))}) for dt, p in path]
    fault = None
    with arm.recording(RATE_HZ) as rec:
        try:
            arm.stream(points, wait=True)
        except (BoardRefused, LinkError) as exc:
            fault = str(exc)
        arm.link.wait(0.2)
    data = rec.arrays()
    y, r = data[joint]["pos"], data[joint]["ref"]
    moving = np.nonzero(np.abs(r - r[0]) > 0)[0]
    sl = slice(max(0, moving[0] - 1), moving[-1] + 1) if moving.size else slice(0, 0)
    err = (r - y)[sl]
    faulted = faults_of(arm, [joint])
    rec_out = _record(
        variant,
        "tracking",
        joint,
        controller,
        "lspb queue",
        "single",
        delta,
        fault=fault or "/".join(faulted.get(joint, [])) or None,
        rms_error_counts=float(np.sqrt(np.mean(err**2))) if err.size else None,
        peak_error_counts=float(np.max(np.abs(err))) if err.size else None,
    )
    rec_out["_trace"] = (data["t"][sl] - (data["t"][sl][0] if err.size else 0), y[sl], r[sl], data[joint]["drive"][sl])
    if faulted or fault:
        recover(arm)
    return rec_out


def move_run(arm, variant: Variant, joints=JOINTS) -> list[dict]:
    """A profiled move of every joint at once at the configured limits (ADRC), up and back:
    a FOLLOWING fault here means the profile asked more than the plant can give."""
    park(arm)
    start = park_positions(arm.config)
    out = []
    for sign in (1, -1):
        targets = {
            n: start[n] + sign * int(round(PAPER_STEP_DEG * 2 * arm.config.joint(n).counts_per_unit)) for n in joints
        }
        try:
            arm.move(targets, wait=True)
            fault = None
        except (BoardRefused, LinkError) as exc:
            fault = str(exc)
        faulted = faults_of(arm, joints)
        for n in joints:
            out.append(
                _record(
                    variant,
                    "move",
                    n,
                    "adrc",
                    "profiled move",
                    "simultaneous",
                    targets[n] - start[n],
                    fault=("/".join(faulted.get(n, [])) or (fault if fault and n in fault else None)),
                )
            )
        if faulted or fault:
            recover(arm)
        else:
            park(arm)
    return out


# ------------------------------------------------------------------ the whole set


def step_plan(config) -> tuple[dict[str, int], list[int]]:
    large = {n: int(round(PAPER_STEP_DEG * config.joint(n).counts_per_unit)) for n in JOINTS}
    return large, list(SMALL_STEPS)


def run_variant(
    bench: Bench, variant: Variant, pd: dict, t_star: TimeOptimal, full: bool, log: Callable[[str], None]
) -> list[dict]:
    records: list[dict] = []
    cfg = bench.config
    large, small = step_plan(cfg)
    controllers = CONTROLLERS if full else ("adrc", "pd_zn")
    try:
        ctx = bench.arm(variant)
        arm = ctx.__enter__()
    except Exception as exc:  # homing at power-up failed on this plant: that is a finding
        log(f"   {variant.name}: homing failed: {exc}")
        return [_record(variant, "homing", n, "adrc", "power-up", "all", None, fault=str(exc)) for n in JOINTS]
    try:
        records += [_record(variant, "homing", n, "adrc", "power-up", "all", None, fault=None) for n in JOINTS]
        for controller in controllers:
            for n in JOINTS:
                for sign in (1, -1):
                    records += step_runs(arm, variant, {n: sign * large[n]}, controller, pd, t_star, "large")
                for d in small:
                    for sign in (1, -1) if full else (1,):
                        records += step_runs(arm, variant, {n: sign * d}, controller, pd, t_star, "small", duration=0.6)
            records += step_runs(arm, variant, dict(large), controller, pd, t_star, "large")
        for n in JOINTS if full else ("base", "shoulder", "elbow"):
            for controller in ("adrc", "pd_zn"):
                records.append(disturbance_run(arm, variant, n, controller, pd, "torque"))
                if n in GRAVITY_JOINTS:
                    records.append(disturbance_run(arm, variant, n, controller, pd, "pickup"))
                records.append(tracking_run(arm, variant, n, controller, pd))
        records += move_run(arm, variant)
    finally:
        ctx.__exit__(None, None, None)
    return records


def run_bench(
    variants: Iterable[str] | None = None, full: bool = False, seed: int = 1, log: Callable[[str], None] = print
) -> dict:
    wall0 = time.perf_counter()
    bench = Bench(seed=seed)
    try:
        t_star = TimeOptimal(bench)
        names = list(variants) if variants else ([v.name for v in VARIANTS] if full else list(DEFAULT_VARIANTS))
        chosen = [variant_by_name(n) for n in names]
        log("PD gains: Ziegler-Nichols from the relay experiment on the nominal arm; config PD as configured")
        with bench.arm(variant_by_name("nominal")) as arm:
            park(arm)
            pd = {"pd_zn": zn_gains(arm), "pd_config": config_pd_gains(bench.config)}
        records = []
        for v in chosen:
            t0 = time.perf_counter()
            recs = run_variant(bench, v, pd, t_star, full, log)
            records += recs
            log(f"   {v.name:<16} {len(recs):>4} runs  {time.perf_counter() - t0:5.1f} s")
    finally:
        bench.close()
    return {
        "variants": [dataclasses.asdict(v) for v in chosen],
        "pd_gains": pd,
        "records": records,
        "wall_s": time.perf_counter() - wall0,
    }


# ------------------------------------------------------------------ the figures


def _public(records):
    return [{k: v for k, v in r.items() if not k.startswith("_")} for r in records]


def _max(values):
    vals = [v for v in values if v is not None and not (isinstance(v, float) and math.isnan(v))]
    return max(vals) if vals else None


def figures(result: dict) -> list[dict]:
    """The must-show figures, one line each: name, value, limit, pass."""
    recs = result["records"]
    out = []

    def add(name, value, limit, ok, detail=""):
        out.append({"figure": name, "value": value, "limit": limit, "pass": bool(ok), "detail": detail})

    adrc_steps = [r for r in recs if r["experiment"] == "step" and r["controller"] == "adrc"]
    faults = [r for r in recs if r.get("fault") and r["controller"] == "adrc" and r["experiment"] != "tracking"]
    worst_sse = _max(
        abs(r["steady_state_error_counts"]) for r in adrc_steps if r.get("steady_state_error_counts") is not None
    )
    add(
        "ADRC worst |steady-state error| (counts), every step",
        worst_sse,
        SSE_MAX,
        worst_sse is not None and worst_sse <= SSE_MAX,
    )
    worst_os = _max(r.get("overshoot_pct") for r in adrc_steps)
    add(
        "ADRC worst overshoot about the reference (%)",
        worst_os,
        OVERSHOOT_MAX_PCT,
        worst_os is not None and worst_os <= OVERSHOOT_MAX_PCT,
        _worst_where(adrc_steps, "overshoot_pct"),
    )
    large = [r for r in adrc_steps if r["kind"] == "large"]
    small = [r for r in adrc_steps if r["kind"] == "small"]
    wl = _max(
        r.get("settling_over_optimal", math.inf) if r.get("settling_over_optimal") is not None else math.inf
        for r in large
    )
    add(
        "ADRC worst large-step settling / T*",
        wl,
        LARGE_TS_OVER_TSTAR,
        wl is not None and wl <= LARGE_TS_OVER_TSTAR,
        _worst_where(large, "settling_over_optimal"),
    )
    ws = _max(r.get("settling_over_optimal") if r.get("settling_over_optimal") is not None else math.inf for r in small)
    add(
        "ADRC worst small-step (5/20/50 counts) settling / T*",
        ws,
        SMALL_TS_OVER_TSTAR,
        ws is not None and ws <= SMALL_TS_OVER_TSTAR,
        _worst_where(small, "settling_over_optimal"),
    )
    add(
        "ADRC runs that ended in a fault (steps, holds, moves, homing)",
        len(faults),
        0,
        not faults,
        "; ".join(f"{r['variant']}/{r['joint']}/{r['experiment']}: {r['fault']}" for r in faults[:4]),
    )
    moves = [r for r in recs if r["experiment"] == "move"]
    mf = [r for r in moves if r.get("fault")]
    add(
        "profiled moves that tripped a fault (FOLLOWING)",
        len(mf),
        0,
        not mf and moves,
        "; ".join(f"{r['variant']}/{r['joint']}" for r in mf[:6]),
    )
    dist = [r for r in recs if r["experiment"] == "disturbance"]
    worse, slow = [], []
    for r in dist:
        if r["controller"] != "adrc":
            continue
        pdr = next(
            (
                p
                for p in dist
                if p["controller"] == "pd_zn"
                and p["variant"] == r["variant"]
                and p["joint"] == r["joint"]
                and p["kind"] == r["kind"]
            ),
            None,
        )
        if pdr is not None and r["peak_deviation_counts"] > pdr["peak_deviation_counts"]:
            worse.append(
                f"{r['variant']}/{r['joint']}/{r['kind']}: {r['peak_deviation_counts']:.0f} vs "
                f"PD {pdr['peak_deviation_counts']:.0f}"
            )
        if r["back_within_1_count_s"] is None or r["back_within_1_count_s"] > BACK_WITHIN_S:
            slow.append(f"{r['variant']}/{r['joint']}/{r['kind']}: {r['back_within_1_count_s']}")
    add(
        "disturbances where ADRC's peak deviation exceeds the Z-N PD's",
        len(worse),
        0,
        not worse and dist,
        "; ".join(worse[:6]),
    )
    add(
        f"disturbances where ADRC is not back within +-1 count in {BACK_WITHIN_S} s",
        len(slow),
        0,
        not slow and dist,
        "; ".join(slow[:6]),
    )
    trk = [r for r in recs if r["experiment"] == "tracking"]
    tw = []
    for r in trk:
        if r["controller"] != "adrc":
            continue
        pdr = next(
            (
                p
                for p in trk
                if p["controller"] == "pd_zn" and p["variant"] == r["variant"] and p["joint"] == r["joint"]
            ),
            None,
        )
        if pdr is not None and (r["rms_error_counts"] or 0) > (pdr["rms_error_counts"] or 0):
            tw.append(f"{r['variant']}/{r['joint']}: {r['rms_error_counts']:.1f} vs PD {pdr['rms_error_counts']:.1f}")
    add(
        "LSPB paths where ADRC's RMS tracking error exceeds the Z-N PD's", len(tw), 0, not tw and trk, "; ".join(tw[:6])
    )
    return out


def _worst_where(recs, key):
    best = None
    for r in recs:
        v = r.get(key)
        if v is None:
            v = math.inf
        if best is None or v > best[0]:
            best = (v, r)
    if best is None:
        return ""
    r = best[1]
    return f"{r['variant']} / {r['joint']} / {r['mode']} step {r['delta_counts']:+d}"


def _fmt(v, spec):
    if v is None:
        return "-"
    if isinstance(v, float) and math.isinf(v):
        return "never"
    return format(v, spec)


def figures_text(figs: list[dict]) -> str:
    lines = []
    for f in figs:
        v = f["value"]
        # 4 digits: a ratio of 1.3034 against the 1.3 limit must not print as "1.3 ... FAIL"
        val = _fmt(v, ".4g") if isinstance(v, float) else str(v)
        lines.append(
            f"{'PASS' if f['pass'] else 'FAIL'}  {f['figure']}: {val} (limit {f['limit']})"
            + (f"  [{f['detail']}]" if f["detail"] else "")
        )
    return "\n".join(lines)


def robustness_table(records: list[dict]) -> str:
    """Per variant and controller: worst |sse|, overshoot, large and small Ts/T*, disturbance
    peak and recovery, tracking RMS, faults."""
    head = (
        f"{'variant':<16}{'ctl':<10}{'|sse|':>6}{'OS %':>7}{'Ts/T* L':>8}{'Ts/T* S':>8}"
        f"{'dist pk':>8}{'back s':>7}{'trk rms':>8}{'faults':>7}"
    )
    rows = [head, "-" * len(head)]
    variants = list(dict.fromkeys(r["variant"] for r in records))
    for v in variants:
        for c in CONTROLLERS:
            mine = [r for r in records if r["variant"] == v and r["controller"] == c]
            if not mine:
                continue
            steps = [r for r in mine if r["experiment"] == "step"]
            dist = [r for r in mine if r["experiment"] == "disturbance"]
            trk = [r for r in mine if r["experiment"] == "tracking"]

            def worst(rs, key):
                vals = [r.get(key) for r in rs]
                if any(x is None for x in vals) and rs:
                    return math.inf
                return _max(abs(x) for x in vals) if vals else None

            rows.append(
                f"{v:<16}{c:<10}{_fmt(worst(steps, 'steady_state_error_counts'), '.0f'):>6}"
                f"{_fmt(_max(r.get('overshoot_pct') for r in steps), '.1f'):>7}"
                f"{_fmt(worst([r for r in steps if r['kind'] == 'large'], 'settling_over_optimal'), '.2f'):>8}"
                f"{_fmt(worst([r for r in steps if r['kind'] == 'small'], 'settling_over_optimal'), '.2f'):>8}"
                f"{_fmt(_max(r['peak_deviation_counts'] for r in dist), '.0f'):>8}"
                f"{_fmt(worst(dist, 'back_within_1_count_s'), '.2f'):>7}"
                f"{_fmt(_max(r.get('rms_error_counts') for r in trk), '.1f'):>8}"
                f"{sum(1 for r in mine if r.get('fault')):>7}"
            )
    return "\n".join(rows)


def robustness_figure(records: list[dict], path) -> None:
    """Per variant, ADRC against Z-N PD: worst step settling / T*, disturbance peak, tracking
    RMS (bars; a missing bar = never settled / faulted)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from .plotting import atomic_path

    variants = list(dict.fromkeys(r["variant"] for r in records))
    panels = (
        ("large-step settling / T*", "step", "large", "settling_over_optimal"),
        ("small-step settling / T*", "step", "small", "settling_over_optimal"),
        ("disturbance peak (counts)", "disturbance", None, "peak_deviation_counts"),
        ("LSPB tracking RMS (counts)", "tracking", None, "rms_error_counts"),
    )
    fig, axes = plt.subplots(1, len(panels), figsize=(15, 4.2))
    x = np.arange(len(variants))
    for ax, (title, exp, kind, key) in zip(axes, panels):
        for i, (ctl, colour) in enumerate((("adrc", "tab:blue"), ("pd_zn", "tab:orange"))):
            vals = []
            for v in variants:
                rs = [
                    r
                    for r in records
                    if r["variant"] == v
                    and r["controller"] == ctl
                    and r["experiment"] == exp
                    and (kind is None or r["kind"] == kind)
                ]
                xs = [r.get(key) for r in rs]
                vals.append(np.nan if not xs or any(a is None for a in xs) else max(xs))
            ax.bar(x + (i - 0.5) * 0.4, vals, 0.4, color=colour, label="ADRC" if ctl == "adrc" else "Z-N PD")
        ax.set_title(title)
        ax.set_xticks(x)
        ax.set_xticklabels(variants, rotation=35, ha="right", fontsize=8)
        ax.grid(True, axis="y", alpha=0.3)
    axes[0].axhline(LARGE_TS_OVER_TSTAR, color="k", lw=0.8, ls="--")
    axes[1].axhline(SMALL_TS_OVER_TSTAR, color="k", lw=0.8, ls="--")
    axes[0].legend(fontsize=8)
    fig.tight_layout()
    with atomic_path(str(path)) as tmp:
        fig.savefig(tmp, dpi=90, format="png")
    plt.close(fig)


def write_robustness(out_dir, full: bool = False, log: Callable[[str], None] = print) -> bool:
    """The demo's robustness part: run, print the table and figures, write robustness.json
    (one record per run, variant named) and robustness.png. True if every figure passes."""
    from .plotting import atomic_path

    out = pathlib.Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    log("")
    log("5. ADRC against PD off the happy path (plant variants, python -m edarm.control_bench):")
    result = run_bench(full=full, log=log)
    figs = figures(result)
    log("")
    log(robustness_table(result["records"]))
    log("")
    log(figures_text(figs))
    with atomic_path(str(out / "robustness.json")) as tmp:
        pathlib.Path(tmp).write_text(
            json.dumps(
                {
                    "figures": figs,
                    "records": _public(result["records"]),
                    "pd_gains": result["pd_gains"],
                    "wall_s": result["wall_s"],
                },
                indent=2,
                default=float,
            )
            + "\n"
        )
    robustness_figure(result["records"], out / "robustness.png")
    return all(f["pass"] for f in figs)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m edarm.control_bench", description=__doc__.splitlines()[0])
    p.add_argument("--full", action="store_true", help="every variant, every controller, both step directions")
    p.add_argument(
        "--variant",
        action="append",
        # argparse %-formats help strings: "supply -20%" needs its % doubled
        help="only this variant (repeatable): " + ", ".join(v.name for v in VARIANTS).replace("%", "%%"),
    )
    p.add_argument("--json", action="store_true", help="print the records and figures as JSON")
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--plot", metavar="PNG", help="write the ADRC-versus-PD bar chart here")
    args = p.parse_args(argv)
    log = (lambda s: print(s, file=sys.stderr)) if args.json else print
    try:
        result = run_bench(args.variant, full=args.full, seed=args.seed, log=log)
    except KeyError as exc:
        print(f"control_bench: {exc.args[0]}", file=sys.stderr)
        return 2
    figs = figures(result)
    if args.plot:
        robustness_figure(result["records"], args.plot)
    if args.json:
        json.dump(
            {
                "figures": figs,
                "records": _public(result["records"]),
                "pd_gains": result["pd_gains"],
                "wall_s": result["wall_s"],
            },
            sys.stdout,
            indent=2,
            default=float,
        )
        print()
    else:
        print()
        print(robustness_table(result["records"]))
        print()
        print(figures_text(figs))
        print(f"\nwall time {result['wall_s']:.1f} s")
    return 0 if all(f["pass"] for f in figs) else 1


if __name__ == "__main__":
    sys.exit(main())
