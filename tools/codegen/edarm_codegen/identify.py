"""Identify b0 (and a constant load, and Coulomb friction) from a logged run:
`edarm-design identify LOG.csv [--joint NAME]`.

The log is the tool's one telemetry CSV: what `edarm record` and `edarm identify JOINT` write,
a header row with `t` (s) and, per joint, `<joint>.pos` (counts) and `<joint>.drive` (-1..1,
the applied drive); `--joint` picks one when the file holds several. Single-joint files with
`t` or `time`, `position` and `drive` columns (what `edarm step --csv` writes) are read too.

Model (the one the ESO assumes): q'' = b0*u + f with f constant over the window. With the
drive held between samples, the position is exactly
    q(t_k) = q0 + v0*t_k + f*t_k²/2 + b0*W(t_k),   W = double integral of u,
which is linear in (q0, v0, f, b0): one least-squares solve, no differentiation of the
noisy, whole-count position.
"""

from __future__ import annotations

import csv
import math
import pathlib
from dataclasses import dataclass

import numpy as np

REQUIRED = ("time", "position", "drive")
# A fit whose residual is above this fraction of the motion it explains is refused.
MAX_RESIDUAL_FRACTION = 0.2


class LogError(ValueError):
    """Bad log file: str() = "<file>: <where>: <reason>"."""


@dataclass(frozen=True)
class Identification:
    b0: float
    load_cps2: float
    v0: float
    rms_residual_counts: float
    samples: int
    drive_span: float  # max |u| in the window: a tiny span cannot identify b0
    friction_cps2: float = 0.0  # Coulomb friction (against the motion), when fitted
    damping_per_s: float = 0.0  # q'' loses this times q' (back-EMF, viscous), when fitted
    motion_counts: float = 0.0  # rms of the position about its mean: what the fit explains

    @property
    def friction_drive(self) -> float:
        """The Coulomb friction in drive units (what [joint.adrc] hold_friction_drive takes)."""
        return self.friction_cps2 / self.b0 if self.b0 > 0 else float("nan")

    def to_json(self) -> dict:
        return {**self.__dict__, "friction_drive": self.friction_drive}


def _columns(header: list[str], joint: str | None, p) -> tuple[list[int], str | None]:
    """Column indexes of (time, position, drive) and the joint they belong to."""
    time_col = "t" if "t" in header else ("time" if "time" in header else None)
    joints = [h[:-4] for h in header if h.endswith(".pos") and h[:-4] + ".drive" in header]
    if joints:
        if joint is None:
            if len(joints) > 1:
                raise LogError(f"{p}: --joint: the log holds {', '.join(joints)}; say which joint to identify")
            joint = joints[0]
        elif joint not in joints:
            raise LogError(f"{p}: --joint: no columns {joint}.pos and {joint}.drive (joints: {', '.join(joints)})")
        want = [time_col, f"{joint}.pos", f"{joint}.drive"]
        if time_col is None:
            raise LogError(f"{p}: line 1: missing column t (have: {', '.join(header)})")
        return [header.index(c) for c in want], joint
    missing = [c for c in REQUIRED if c not in header and not (c == "time" and time_col)]
    if missing:
        raise LogError(
            f"{p}: line 1: missing column(s) {', '.join(missing)} (have: {', '.join(header)}); "
            "expected t, <joint>.pos, <joint>.drive as `edarm record` writes"
        )
    return [header.index(time_col), header.index("position"), header.index("drive")], joint


def read_log(path, joint: str | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    p = pathlib.Path(path)
    try:
        text = p.read_text()
    except OSError as exc:
        raise LogError(f"{p}: <file>: cannot read: {exc.strerror or exc}") from None
    rows = list(csv.reader(line for line in text.splitlines() if line.strip() and not line.startswith("#")))
    if not rows:
        raise LogError(f"{p}: <file>: empty")
    header = [h.strip() for h in rows[0]]
    idx, _ = _columns(header, joint, p)
    names = [header[i] for i in idx]
    data = []
    for n, row in enumerate(rows[1:], 2):
        try:
            vals = [float(row[i]) for i in idx]
        except (ValueError, IndexError):
            raise LogError(f"{p}: line {n}: expected numbers in {', '.join(names)}") from None
        if not all(math.isfinite(v) for v in vals):
            raise LogError(f"{p}: line {n}: non-finite value")
        data.append(vals)
    if len(data) < 10:
        raise LogError(f"{p}: <file>: need at least 10 samples, got {len(data)}")
    arr = np.array(data)
    t, q, u = arr[:, 0], arr[:, 1], arr[:, 2]
    if np.any(np.diff(t) <= 0):
        raise LogError(f"{p}: time: must increase strictly")
    return t, q, u


def _double_integral(t: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Exact double integral of a piecewise-constant x (x[k] held on [t_k, t_k+1))."""
    dt = np.diff(t)
    v_int = np.concatenate([[0.0], np.cumsum(x[:-1] * dt)])
    return np.concatenate([[0.0], np.cumsum(v_int[:-1] * dt + 0.5 * x[:-1] * dt * dt)])


SEGMENT_S = 0.06  # with friction: each window of this length gets its own q0, v0


def identify_b0(t: np.ndarray, q: np.ndarray, u: np.ndarray, friction: bool = False) -> Identification:
    """Least squares on q(t) = q0 + v0 t + f t²/2 + b0 W[u] (W = double integral): b0 and the
    constant load f. With friction=True also the Coulomb friction fc (- fc W[sign q']) and the
    speed damping a (- a ∫(q - q0): back-EMF and viscous friction), which a relay's reversals
    make visible; then the log is cut into SEGMENT_S windows, each with its own q0, v0
    (multiple shooting), so that model error cannot accumulate over the whole log."""
    t = np.asarray(t, float) - float(t[0])
    q = np.asarray(q, float)
    u = np.asarray(u, float)
    if not friction:
        A = np.column_stack([np.ones_like(t), t, 0.5 * t * t, _double_integral(t, u)])
        coef, *_ = np.linalg.lstsq(A, q, rcond=None)
        resid = q - A @ coef
        return Identification(
            b0=float(coef[3]),
            load_cps2=float(coef[2]),
            v0=float(coef[1]),
            rms_residual_counts=float(np.sqrt(np.mean(resid**2))),
            samples=len(t),
            drive_span=float(np.max(np.abs(u))),
            motion_counts=float(np.std(q - q.mean())),
        )
    v = np.gradient(q, t)
    seg = np.floor(t / SEGMENT_S).astype(int)
    nseg = int(seg.max()) + 1
    rows, target = [], []
    for k in range(nseg):
        idx = np.nonzero(seg == k)[0]
        if idx.size < 4:
            continue
        ts, qs = t[idx] - t[idx[0]], q[idx]
        dq = qs - qs[0]
        shared = np.column_stack(
            [
                0.5 * ts * ts,
                _double_integral(ts, u[idx]),
                -_double_integral(ts, np.sign(v[idx])),
                -np.concatenate([[0.0], np.cumsum(0.5 * (dq[1:] + dq[:-1]) * np.diff(ts))]),
            ]
        )
        own = np.zeros((idx.size, 2 * nseg))
        own[:, 2 * k] = 1.0
        own[:, 2 * k + 1] = ts
        rows.append(np.hstack([shared, own]))
        target.append(qs)
    A = np.vstack(rows)
    y = np.concatenate(target)
    keep = np.any(A != 0, axis=0)
    coef_k, *_ = np.linalg.lstsq(A[:, keep], y, rcond=None)
    coef = np.zeros(A.shape[1])
    coef[keep] = coef_k
    resid = y - A @ coef
    return Identification(
        b0=float(coef[1]),
        load_cps2=float(coef[0]),
        v0=float(coef[5]) if keep[5] else 0.0,
        rms_residual_counts=float(np.sqrt(np.mean(resid**2))),
        samples=len(t),
        drive_span=float(np.max(np.abs(u))),
        friction_cps2=float(coef[2]),
        damping_per_s=float(coef[3]),
        motion_counts=float(np.std(q - q.mean())),
    )


def check_identification(res: Identification, what: str) -> None:
    """Refuse what cannot be trusted: ValueError naming `what` (the joint or the log) and why."""
    if res.drive_span < 0.05:
        raise ValueError(f"{what}: the drive never exceeded {res.drive_span:.3g}: b0 is not identifiable")
    if not res.b0 > 0:
        raise ValueError(f"{what}: identified b0 = {res.b0:.4g} <= 0 (motor or encoder reversed, or no motion)")
    if res.motion_counts < 2.0:
        raise ValueError(f"{what}: the joint hardly moved ({res.motion_counts:.2g} counts rms): no fit possible")
    if res.rms_residual_counts > MAX_RESIDUAL_FRACTION * res.motion_counts:
        raise ValueError(
            f"{what}: poor fit: residual {res.rms_residual_counts:.3g} counts rms is more than "
            f"{MAX_RESIDUAL_FRACTION:.0%} of the motion ({res.motion_counts:.3g} counts rms); "
            "the model q'' = b0*u + f does not explain this log"
        )


@dataclass(frozen=True)
class RelayResult:
    ku: float  # ultimate gain, drive per count
    tu: float  # ultimate period, s
    amplitude_counts: float
    relay_amplitude: float
    cycles: int

    def to_json(self) -> dict:
        return dict(self.__dict__)


def relay_autotune(t: np.ndarray, q: np.ndarray, u: np.ndarray, settle_cycles: int = 2) -> RelayResult:
    """Ultimate gain and period from a relay-feedback experiment (Åström–Hägglund): the
    relay drives u = ±d about a set point; once the joint oscillates steadily with position
    amplitude a and period Tu, the describing function gives Ku = 4d/(πa).

    The first `settle_cycles` periods are discarded as transient."""
    t = np.asarray(t, float)
    q = np.asarray(q, float)
    u = np.asarray(u, float)
    d = 0.5 * (float(np.max(u)) - float(np.min(u)))
    if d <= 0:
        raise ValueError("the drive never switches: not a relay experiment")
    # Relay switching instants (drive sign changes, rising edges) give the period robustly.
    s = np.sign(u - 0.5 * (np.max(u) + np.min(u)))
    rising = np.nonzero((s[1:] > 0) & (s[:-1] <= 0))[0] + 1
    if len(rising) < settle_cycles + 3:
        raise ValueError(f"need at least {settle_cycles + 3} relay cycles, found {len(rising)}")
    edges = rising[settle_cycles:]
    periods = np.diff(t[edges])
    window = slice(edges[0], edges[-1])
    qw = q[window]
    a = 0.5 * (float(np.max(qw)) - float(np.min(qw)))
    if a <= 0:
        raise ValueError("the position does not oscillate")
    return RelayResult(
        ku=4.0 * d / (math.pi * a),
        tu=float(np.mean(periods)),
        amplitude_counts=a,
        relay_amplitude=d,
        cycles=len(periods),
    )


# Profile limits from an identification at rated payload (docs/design.md, "Feasible profiles").
MIN_SUPPLY_FRACTION = 0.8  # the supply may sag 20 %
SPEED_MARGIN = 0.8  # cruise at 80 % of the speed the drive left over reaches
ACCEL_SHARE = 0.5  # accelerate with half of the drive left over


def feasible_motion(res: Identification, supply_v: float, bridge_drop_v: float = 2.0) -> dict:
    """max_speed_cps / max_accel_cps2 a profiled move may ask of this joint, from an
    identification made at rated payload: the drive that lifts the load (|load| + friction, in
    drive units at the nominal supply) is scaled to the minimum supply, what is left drives the
    speed (full drive reaches b0/damping counts/s at the nominal supply) and the acceleration."""
    sigma = (MIN_SUPPLY_FRACTION * supply_v - bridge_drop_v) / (supply_v - bridge_drop_v)
    need = (abs(res.load_cps2) + max(res.friction_cps2, 0.0)) / res.b0 / sigma  # of the sagged supply
    left = max(0.0, 1.0 - need)
    v_noload = res.b0 / res.damping_per_s if res.damping_per_s > 0 else float("nan")
    return {
        "supply_fraction": sigma,
        "drive_needed": need,
        "drive_left": left,
        "max_speed_cps": SPEED_MARGIN * left * sigma * v_noload,
        "max_accel_cps2": ACCEL_SHARE * left * sigma * res.b0,
    }
