"""Golden controller run (docs/design.md#the-control-law-the-firmware-runs): tests/golden/controller_run.csv + _gains.txt.

    python -m edarm_codegen.golden -o tests/golden/controller_run.csv

A deterministic, seeded closed-loop run of the reference controller (reference.py) on a
simulated joint, recorded tick by tick so the firmware's C++ controller can be replayed open
loop (y given) against it. Two joints: the default config's base and a variant of the elbow
with the other discretization, a lower drive limit and a wider hold band. The run covers
saturation, the hold latch (engaging on a resting reference, releasing on a reference change
and on a push out of the band), velocity and acceleration feed-forward (LSPB-like segments),
ADRC -> PD -> ADRC -> PD -> off -> ADRC switches and an observer reset.

The coefficients the run uses are exactly those printed in the gains file (9 significant
digits, read back), so the firmware loading that file holds the same numbers.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import pathlib
import random
import sys

from edarm_config import DEFAULT_CONFIG, load_config
from .design import check_discrete_designs, design_joint
from .header import write_atomic
from .reference import (
    ADRC,
    STATE_REL_TOL,
    U_ABS_TOL,
    U_REL_TOL,
    ControllerCoefficients,
    ReferenceController,
    state_tolerance,
)
from .simulate import DoubleIntegratorPlant

SEED = 20261212
TICKS_PER_JOINT = 6000
CSV_COLUMNS = ("k", "joint", "event", "r", "y", "u_applied", "z1", "z2", "z3", "r_dot", "r_ddot")
GAINS_COLUMNS = (
    "joint method kp kd b0 inv_b0 hold_band_counts hold_release_counts hold_settle_ticks drive_limit "
    "pd_kp pd_kd_discrete "
    "phi00 phi01 phi02 phi10 phi11 phi12 phi20 phi21 phi22 gu0 gu1 gu2 gy0 gy1 gy2 lc0 lc1 lc2 td_speed"
)

# Mode switches per joint, at tick k (the event happens before that tick's step).
EVENTS = {0: "adrc", 2500: "pd", 3000: "adrc", 3300: "pd", 3600: "off", 4000: "adrc", 4800: "reset"}


@dataclasses.dataclass(frozen=True)
class GoldenJoint:
    index: int  # joint index in the config (bridge order)
    method: str
    overrides: dict  # AdrcConfig field changes for this run
    b0_plant_ratio: float  # plant's true b0 / design b0 (the ESO absorbs the mismatch)
    gravity_cps2: float  # constant load, counts/s²
    friction_cps2: float  # Coulomb-like friction (smoothed), counts/s²
    stiction_cps2: float  # breakaway at rest, counts/s²
    method_swap: bool = False  # use the other discretization than the config's
    span_fraction: float = 0.2  # raw step, of the soft range: arrives (speed-bounded) within the 0.9 s hold


GOLDEN_JOINTS = (
    GoldenJoint(0, "", {}, 0.7, -1500.0, 600.0, 4000.0, span_fraction=0.08),
    GoldenJoint(
        2,
        "",
        {"drive_limit": 0.8, "hold_band_counts": 2.5, "hold_release_counts": 3.5, "b0": 40000.0},
        1.25,
        2500.0,
        900.0,
        6000.0,
        method_swap=True,
    ),
)
OTHER_METHOD = {"tustin": "zoh_current", "zoh_current": "tustin"}


def _fmt(v: float) -> str:
    return format(float(v), ".9g")


def golden_coefficients(cfg, gj: GoldenJoint) -> ControllerCoefficients:
    j = cfg.joints[gj.index]
    method = OTHER_METHOD[j.adrc.method] if gj.method_swap else j.adrc.method
    adrc = dataclasses.replace(j.adrc, method=method, **gj.overrides)
    d = design_joint(dataclasses.replace(j, adrc=adrc), cfg.board.sample_period_s)
    exact = ControllerCoefficients.from_design(d)
    # Round-trip through the printed text so the run uses exactly the file's numbers.
    printed = [_fmt(v) for v in exact.numbers()]
    return ControllerCoefficients.from_numbers(printed)


def _reference_profile(k: int, start: float, span: float, T: float) -> tuple[float, float, float]:
    """The run's reference for one joint, its velocity r_dot and acceleration r_ddot (what a
    profile feeds the ADRC law): saturating raw step, a hold (the latch engages), a fractional
    target, a 1-count nudge (releases the latch), an LSPB-like accelerate / cruise / decelerate
    move (velocity and acceleration feed-forward), a sine, a PD step, a ramp during off, a jump
    on re-enable, sine + ramp after the reset."""
    t = k * T
    v = a = 0.0
    if k < 100:
        r = start
    elif k < 1000:
        r = start + span  # saturates the drive, then holds
    elif k < 1300:
        r = start + span + 0.4  # fractional target inside the hold band
    elif k < 1500:
        r = start + span + 1.0  # a 1-count nudge releases the latch
    elif k < 2000:
        # accelerate 0.15 s at 4000 counts/s^2, cruise 0.2 s at 600 counts/s, decelerate 0.15 s
        tau, a0, v0 = (k - 1500) * T, 4000.0, 600.0
        p0 = start + span + 1.0
        if tau < 0.15:
            a, v, r = a0, a0 * tau, p0 + 0.5 * a0 * tau * tau
        elif tau < 0.35:
            v, r = v0, p0 + 45.0 + v0 * (tau - 0.15)
        else:
            td = tau - 0.35
            a, v, r = -a0, v0 - a0 * td, p0 + 165.0 + v0 * td - 0.5 * a0 * td * td
    elif k < 2500:
        w = 2 * math.pi * 1.5
        r = start + span + 211.0 + 80.0 * math.sin(w * (t - 2.0))
        v = 80.0 * w * math.cos(w * (t - 2.0))
        a = -80.0 * w * w * math.sin(w * (t - 2.0))
    elif k < 3600:
        r = start + span - 0.25 * span  # PD / ADRC / PD step (PD saturates)
    elif k < 4000:
        r = start + span - 0.25 * span + 300.0 * (t - 3.6)  # ignored: joint is off
        v = 300.0
    elif k < 4800:
        r = start + 0.5 * span  # re-enable with a large error
    else:
        w = 2 * math.pi * 0.8
        r = start + 0.5 * span + 150.0 * math.sin(w * (t - 4.8)) + 40.0 * (t - 4.8)
        v = 150.0 * w * math.cos(w * (t - 4.8)) + 40.0
    # Multiples of 1/16 count (count/s, count/s^2): exact in float32 and printed exactly in 9
    # digits, so the C++ replay reads the very reference the run used.
    return round(r * 16.0) / 16.0, round(v * 16.0) / 16.0, round(a * 16.0) / 16.0


def generate(cfg=None, seed: int = SEED):
    """Return (gains: {joint: ControllerCoefficients}, rows: list of CSV rows as tuples)."""
    cfg = cfg or load_config(DEFAULT_CONFIG)
    T = cfg.board.sample_period_s
    rng = random.Random(seed)
    gains, per_joint = {}, {}
    for gj in GOLDEN_JOINTS:
        j = cfg.joints[gj.index]
        coeffs = golden_coefficients(cfg, gj)
        gains[gj.index] = coeffs
        start = float(j.homing.park_counts)
        span = gj.span_fraction * (j.soft_limits[1] - j.soft_limits[0])
        noise = [rng.uniform(-1.0, 1.0) for _ in range(TICKS_PER_JOINT)]

        def disturbance(t, q, v, gj=gj, noise=noise):
            k = min(int(round(t / T)), TICKS_PER_JOINT - 1)
            return gj.gravity_cps2 - gj.friction_cps2 * math.tanh(v / 50.0) + 300.0 * noise[k]

        plant = DoubleIntegratorPlant(
            b0=coeffs.b0 * gj.b0_plant_ratio,
            T=T,
            q=start + 0.3,
            quantize=True,
            disturbance=disturbance,
            stiction_cps2=gj.stiction_cps2,
        )
        # The run of record is the firmware's own arithmetic: float32, offset-form observer
        # update. (In a float64 run the controller's integrating mode - y held, u from z - keeps
        # whatever rounding differences a long hold latch leaves in z3, ~2x the spec-B floor.)
        ctl = ReferenceController(coeffs, float32=True, offset_form=True)
        rows = []
        for k in range(TICKS_PER_JOINT):
            y = plant.measure()
            r, r_dot, r_ddot = _reference_profile(k, start, span, T)
            event = EVENTS.get(k, "none")
            ctl.event(event, r, y)
            u = ctl.compute(r, y, r_dot, r_ddot)
            ctl.commit(u, y)
            z = ctl.z if ctl.mode == ADRC else (0.0, 0.0, 0.0)
            rows.append(
                (k, gj.index, event, r, y, u, z[0], z[1], z[2], r_dot, r_ddot, int(ctl.holding and ctl.mode == ADRC))
            )
            plant.step(u)
        per_joint[gj.index] = rows
    # Interleave by tick so a replay can run all joints in lockstep.
    merged = [per_joint[gj.index][k] for k in range(TICKS_PER_JOINT) for gj in GOLDEN_JOINTS]
    return gains, merged


def render_csv(rows) -> str:
    lines = [",".join(CSV_COLUMNS)]
    for k, joint, event, r, y, u, z1, z2, z3, r_dot, r_ddot, _holding in rows:
        lines.append(
            f"{k},{joint},{event},{_fmt(r)},{int(y)},{_fmt(u)},{_fmt(z1)},{_fmt(z2)},{_fmt(z3)},"
            f"{_fmt(r_dot)},{_fmt(r_ddot)}"
        )
    return "\n".join(lines) + "\n"


def render_gains(gains, cfg) -> str:
    lines = [
        "# Coefficients used by tests/golden/controller_run.csv (edarm_codegen.golden; do not edit).",
        f"# Base design: {cfg.path.name}, config hash {cfg.config_hash}, T = {cfg.board.sample_period_s:g} s.",
        "# method 0 = Tustin, 1 = ZOH-current. Observer: z = x + lc*(y - x1); x' = phi*x + gu*u + gy*y.",
        "# hold_settle_ticks is an integer; the hold latch is step 3 of the control law (reference.py).",
        f"# Replay tolerance (reference.py): |du| <= {U_ABS_TOL:g} + {U_REL_TOL:g}*|u|;"
        f" |dz_i| <= {STATE_REL_TOL:g}*|z_i| + b0*{U_ABS_TOL:g}/(kp, kd, 1)_i.",
        "# float32 needs the offset observer update x' = y*e1 + phi*(x - y*e1) + gu*u (docs/design.md).",
        "# " + GAINS_COLUMNS,
    ]
    for idx in sorted(gains):
        nums = gains[idx].numbers()
        ticks = ControllerCoefficients.FIELDS.index("hold_settle_ticks")
        lines.append(" ".join([str(idx)] + [str(int(v)) if i in (0, ticks) else _fmt(v) for i, v in enumerate(nums)]))
    return "\n".join(lines) + "\n"


def gains_path_for(csv_path: pathlib.Path) -> pathlib.Path:
    return csv_path.with_name(csv_path.stem + "_gains.txt")


# ------------------------------------------------------------------------- reading + replay


def load_gains(path) -> dict:
    out = {}
    for n, line in enumerate(pathlib.Path(path).read_text().splitlines(), 1):
        line = line.strip()
        if not line or line.startswith("#"):
            continue
        parts = line.split()
        try:
            out[int(parts[0])] = ControllerCoefficients.from_numbers(parts[1:])
        except (ValueError, IndexError) as exc:
            raise ValueError(f"{path}:{n}: {exc}") from None
    return out


def load_run(path) -> list:
    lines = pathlib.Path(path).read_text().splitlines()
    if tuple(lines[0].split(",")) != CSV_COLUMNS:
        raise ValueError(f"{path}:1: header must be {','.join(CSV_COLUMNS)}")
    rows = []
    for line in lines[1:]:
        f = line.split(",")
        rows.append(
            (
                int(f[0]),
                int(f[1]),
                f[2],
                float(f[3]),
                float(f[4]),
                float(f[5]),
                float(f[6]),
                float(f[7]),
                float(f[8]),
                float(f[9]),
                float(f[10]),
            )
        )
    return rows


def replay(rows, gains, float32: bool = True, offset_form: bool = False) -> dict:
    """Replay the run open loop (y from the file) and return the worst deviations as
    fractions of the spec-B tolerance (<= 1 passes)."""
    ctls = {j: ReferenceController(c, float32=float32, offset_form=offset_form) for j, c in gains.items()}
    worst_u = worst_z = 0.0
    for _k, j, event, r, y, u_ref, z1, z2, z3, r_dot, r_ddot in rows:
        z_ref = (z1, z2, z3)
        ctl = ctls[j]
        ctl.event(event, r, y)
        u = ctl.compute(r, y, r_dot, r_ddot)
        ctl.commit(u, y)
        worst_u = max(worst_u, abs(u - u_ref) / (U_ABS_TOL + U_REL_TOL * abs(u_ref)))
        if ctl.mode == ADRC:
            for zi, zr, tol in zip(ctl.z, z_ref, state_tolerance(gains[j], z_ref)):
                worst_z = max(worst_z, abs(zi - zr) / tol)
    return {"u_ratio": worst_u, "z_ratio": worst_z}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m edarm_codegen.golden", description=__doc__.splitlines()[0])
    p.add_argument("-o", "--output", required=True, help="CSV path (the gains file is written beside it)")
    p.add_argument("--config", default=str(DEFAULT_CONFIG))
    args = p.parse_args(argv)
    cfg = load_config(args.config)
    check_discrete_designs(cfg)
    gains, rows = generate(cfg)
    out = pathlib.Path(args.output)
    write_atomic(gains_path_for(out), render_gains(gains, cfg))
    write_atomic(out, render_csv(rows))
    run, g = load_run(out), load_gains(gains_path_for(out))
    print(f"wrote {out} ({len(rows)} rows) and {gains_path_for(out)}")
    for label, kw in (
        ("float32 replay, offset form (phi*(x - y*e1) + gu*u + y*e1)", dict(float32=True, offset_form=True)),
        ("float32 replay, update as written (phi*x + gu*u + gy*y)", dict(float32=True)),
        ("float64 replay", dict(float32=False)),
    ):
        check = replay(run, g, **kw)
        print(
            f"  {label}: worst |du| = {check['u_ratio']:.3g} x tolerance, worst |dz| = {check['z_ratio']:.3g} x tolerance"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
