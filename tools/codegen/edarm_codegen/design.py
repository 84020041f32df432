"""Gain design: continuous ESO/ADRC and PD gains, their discrete form, and loop analysis.

ADRC (paper ch. 4.5): β = [3ω0, 3ω0², ω0³], kp = ωc², kd = 2ωc, u = (kp(r - z1) - kd z2 - z3)/b0.
PD (paper eq. 4.12, Table 4.1): Kp = 0.8 Ku, Td = Tu/8, backward Euler: kd_discrete = Kp Td / T.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import control
import numpy as np

from edarm_config import Config, ConfigError, JointConfig
from .discretize import METHOD_CODES, EsoCoefficients, discretize_eso, eso_beta, expected_observer_pole, observer_poles

# 2 % settling time of the critically damped loop ωc²/(s + ωc)²: 1 - (1 + x) e^-x = 0.98 at x = 5.834.
CRITICAL_SETTLING_X = 5.834
SETTLING_BAND = 0.02


def control_gains(omega_c: float) -> tuple[float, float]:
    """Critically damped PD on the ESO-compensated double integrator (paper eq. 4.28–4.33)."""
    return omega_c**2, 2.0 * omega_c


def predicted_settling_s(omega_c: float) -> float:
    return CRITICAL_SETTLING_X / omega_c


@dataclass(frozen=True)
class JointDesign:
    name: str
    method: str
    T: float
    omega_o: float
    omega_c: float
    b0: float
    beta: np.ndarray
    kp: float
    kd: float
    inv_b0: float
    hold_band_counts: float
    hold_release_counts: float
    hold_settle_ticks: int
    hold_friction_drive: float
    td_accel: float
    td_speed: float
    drive_limit: float
    eso: EsoCoefficients
    observer_poles: np.ndarray
    expected_pole: float
    pd_kp: float
    pd_td: float
    pd_kd_discrete: float

    @property
    def method_code(self) -> int:
        return METHOD_CODES[self.method]

    @property
    def omega_o_T(self) -> float:
        return self.omega_o * self.T

    @property
    def predicted_settling_s(self) -> float:
        return predicted_settling_s(self.omega_c)

    def closed_loop(self, b0_plant: float | None = None) -> control.StateSpace:
        """Linear discrete closed loop on the double-integrator plant (no dead band, no
        saturation, no quantization): input r (counts), outputs [y, u]. b0_plant lets the
        plant's true gain differ from the design's b0 (robustness)."""
        return nominal_closed_loop(self, self.b0 if b0_plant is None else b0_plant)

    def to_json(self) -> dict:
        return {
            "name": self.name,
            "method": self.method,
            "omega_o": self.omega_o,
            "omega_c": self.omega_c,
            "b0": self.b0,
            "beta": [float(b) for b in self.beta],
            "kp": self.kp,
            "kd": self.kd,
            "observer_poles": [[float(p.real), float(p.imag)] for p in self.observer_poles],
            "omega_o_T": self.omega_o_T,
            "predicted_settling_s": self.predicted_settling_s,
            "pd": {"kp": self.pd_kp, "td": self.pd_td},
        }

    def analysis(self) -> dict:
        """Discrete linear loop: settling/overshoot, phase margin, stable b0 range."""
        m = margins(self)
        s = linear_step_metrics(self)
        return {
            "discrete_settling_s": s["settling_s"],
            "discrete_overshoot_pct": s["overshoot_pct"],
            "phase_margin_deg": m["phase_margin_deg"],
            "crossover_rad_s": m["crossover_rad_s"],
            "b0_ratio_stable": list(m["b0_ratio_stable"]),
        }


def design_joint(joint: JointConfig, T: float) -> JointDesign:
    a = joint.adrc
    eso = discretize_eso(a.omega_o, a.b0, T, a.method)
    kp, kd = control_gains(a.omega_c)
    return JointDesign(
        name=joint.name,
        method=a.method,
        T=T,
        omega_o=a.omega_o,
        omega_c=a.omega_c,
        b0=a.b0,
        beta=eso_beta(a.omega_o),
        kp=kp,
        kd=kd,
        inv_b0=1.0 / a.b0,
        hold_band_counts=a.hold_band_counts,
        hold_release_counts=a.hold_release_counts,
        hold_settle_ticks=max(1, int(round(a.hold_settle_ms * 1e-3 / T))),
        hold_friction_drive=a.hold_friction_drive,
        td_accel=a.td_accel_cps2,
        td_speed=a.td_speed_cps,
        drive_limit=a.drive_limit,
        eso=eso,
        observer_poles=observer_poles(eso),
        expected_pole=expected_observer_pole(a.omega_o, T, a.method),
        pd_kp=joint.pd.kp,
        pd_td=joint.pd.td,
        pd_kd_discrete=joint.pd.kp * joint.pd.td / T,
    )


def design_config(cfg: Config) -> tuple[JointDesign, ...]:
    return tuple(design_joint(j, cfg.board.sample_period_s) for j in cfg.joints)


def nominal_closed_loop(d: JointDesign, b0_plant: float) -> control.StateSpace:
    """State [q, q', x1, x2, x3]; plant = ZOH double integrator with gain b0_plant."""
    T = d.T
    Ap = np.array([[1.0, T], [0.0, 1.0]])
    Bp = b0_plant * np.array([T * T / 2.0, T])
    e1 = np.array([1.0, 0.0, 0.0])
    K = np.array([d.kp, d.kd, 1.0])
    lc = d.eso.lc
    # z = Mx x + lc q ;  u = inv_b0 (kp r - K z)
    Mx = np.eye(3) - np.outer(lc, e1)
    u_x = -d.inv_b0 * (K @ Mx)  # 3
    u_q = -d.inv_b0 * float(K @ lc)  # scalar
    u_r = d.inv_b0 * d.kp
    A = np.zeros((5, 5))
    A[0:2, 0:2] = Ap
    A[0:2, 0] += Bp * u_q
    A[0:2, 2:5] = np.outer(Bp, u_x)
    A[2:5, 0] = d.eso.gamma_y + d.eso.gamma_u * u_q
    A[2:5, 2:5] = d.eso.phi + np.outer(d.eso.gamma_u, u_x)
    B = np.zeros((5, 1))
    B[0:2, 0] = Bp * u_r
    B[2:5, 0] = d.eso.gamma_u * u_r
    C = np.zeros((2, 5))
    C[0, 0] = 1.0
    C[1, 0] = u_q
    C[1, 2:5] = u_x
    D = np.array([[0.0], [u_r]])
    return control.ss(A, B, C, D, T)


def step_metrics(t: np.ndarray, y: np.ndarray, y0: float, y_final: float) -> dict:
    """2 % settling time and overshoot (%) of a step from y0 to y_final, via control.step_info
    (which assumes the response starts at 0, so the start value is subtracted)."""
    info = control.step_info(
        np.asarray(y) - y0, T=np.asarray(t), yfinal=y_final - y0, SettlingTimeThreshold=SETTLING_BAND
    )
    return {
        "settling_s": float(info["SettlingTime"]),
        "overshoot_pct": float(info["Overshoot"]),
        "rise_s": float(info["RiseTime"]),
        "peak": float(info["Peak"]) + y0,
    }


def linear_step_metrics(d: JointDesign, b0_plant: float | None = None, duration_s: float | None = None) -> dict:
    sys = d.closed_loop(b0_plant)
    n = int(round((duration_s or 4.0 * d.predicted_settling_s) / d.T)) + 1
    t = np.arange(n) * d.T
    resp = control.forced_response(sys, T=t, U=np.ones(n))
    return step_metrics(t, resp.outputs[0], 0.0, 1.0)


def spectral_radius(matrix: np.ndarray) -> float:
    return float(np.max(np.abs(np.linalg.eigvals(matrix))))


def discrete_design_problem(joint: JointConfig, T: float) -> tuple[str, str] | None:
    """(field, reason) if the discrete observer is unstable or rings, or the nominal loop is
    unstable; None if the design is usable. Called by config validation."""
    d = design_joint(joint, T)
    poles = d.observer_poles
    worst = poles[np.argmax(np.abs(poles))]
    if abs(worst) >= 1.0:
        return "adrc.omega_o", f"discrete {d.method} observer is unstable: pole at |z| = {abs(worst):.6g} >= 1"
    for p in poles:
        if p.real <= 0.0 or abs(p.imag) > 1e-6:
            return "adrc.omega_o", (
                f"discrete {d.method} observer rings: pole at z = {p.real:.4g}{p.imag:+.4g}j (want real and in (0, 1))"
            )
    rho = spectral_radius(d.closed_loop().A)
    if rho >= 1.0:
        return "adrc.omega_c", f"nominal discrete closed loop is unstable (spectral radius {rho:.6g} >= 1)"
    from .fixed_point import fixed_point_problem  # the firmware runs the design in fixed point

    return fixed_point_problem(joint, d)


def loop_gain(d: JointDesign, b0_plant: float | None = None) -> control.StateSpace:
    """Discrete loop transfer L(z) broken at the plant input (r = 0): inject the applied drive
    u_in, read back what the controller asks for, L = -u_ctrl/u_in. Its margins are the
    design's robustness to b0 error (gain margin) and delay (phase margin)."""
    T = d.T
    b0p = d.b0 if b0_plant is None else b0_plant
    Ap = np.array([[1.0, T], [0.0, 1.0]])
    Bp = b0p * np.array([T * T / 2.0, T])
    e1 = np.array([1.0, 0.0, 0.0])
    K = np.array([d.kp, d.kd, 1.0])
    lc = d.eso.lc
    Mx = np.eye(3) - np.outer(lc, e1)
    A = np.zeros((5, 5))
    A[0:2, 0:2] = Ap
    A[2:5, 0] = d.eso.gamma_y
    A[2:5, 2:5] = d.eso.phi
    B = np.zeros((5, 1))
    B[0:2, 0] = Bp
    B[2:5, 0] = d.eso.gamma_u
    C = np.zeros((1, 5))
    C[0, 0] = d.inv_b0 * float(K @ lc)  # -u_ctrl = inv_b0 * K (Mx x + lc y)
    C[0, 2:5] = d.inv_b0 * (K @ Mx)
    return control.ss(A, B, C, np.zeros((1, 1)), T)


def margins(d: JointDesign) -> dict:
    """Phase margin and crossover of L(z), and the range of plant gain b0_true/b0 over which
    the linear discrete loop stays stable (the loop is conditionally stable: it has both a
    lower and an upper gain margin)."""
    gms, pms, _, wpcs, wgcs = control.stability_margins(loop_gain(d), returnall=True)[:5]
    i = int(np.argmin(np.abs(pms))) if len(pms) else None
    return {
        "phase_margin_deg": float(pms[i]) if i is not None else float("inf"),
        "crossover_rad_s": float(wgcs[i]) if i is not None else float("nan"),
        "b0_ratio_stable": b0_stability_range(d),
    }


def b0_stability_range(d: JointDesign, lo: float = 1e-3, hi: float = 1e3) -> tuple[float, float]:
    """(min, max) of b0_true/b0 with a stable nominal loop, by bisection on the spectral radius
    around the design point (ratio 1 is stable for every validated design)."""

    def stable(ratio):
        return spectral_radius(nominal_closed_loop(d, d.b0 * ratio).A) < 1.0

    def edge(a, b):  # stable at a, unstable at b (or b is the search limit)
        if stable(b):
            return b
        for _ in range(60):
            m = float(np.sqrt(a * b))
            a, b = (m, b) if stable(m) else (a, m)
        return a

    return edge(1.0, lo), edge(1.0, hi)


def check_discrete_designs(cfg: Config) -> None:
    """Refuse designs whose discrete observer (computed from the real matrices) has a pole
    outside (0, 1), or whose nominal discrete closed loop is unstable. Needs scipy/control,
    whose import takes seconds, so load_config only runs it when asked (edarm-design always
    does: nothing is emitted from such a design). The exact analytic checks (Tustin
    ω0·T < 2, ωc·T < 1) run on every load."""
    for i, j in enumerate(cfg.joints):
        problem = discrete_design_problem(j, cfg.board.sample_period_s)
        if problem is not None:
            field, reason = problem
            raise ConfigError(cfg.path, f"joint[{i}].{field}", reason)


# ------------------------------------------------------------------ the design rule
# docs/design.md, "Choosing wc and w0": the observer is OMEGA_RATIO times faster than the loop,
# and the loop as fast as the robustness margin allows:
#   * quantization: a one-count change of the measurement moves the drive by at most
#     MAX_DRIVE_PER_COUNT (the hold latch keeps a resting joint quiet; this bounds the jitter
#     while it moves);
#   * b0 error: the linear discrete loop stays stable with at least MIN_PHASE_MARGIN_DEG of
#     phase margin for every true b0 in B0_RATIO_RANGE times the design's;
#   * the observer stays a good discretization: w0*T <= MAX_OMEGA_O_T.
OMEGA_RATIO = 5.0
MAX_DRIVE_PER_COUNT = 1.0
B0_RATIO_RANGE = (0.5, 2.0)
MIN_PHASE_MARGIN_DEG = 30.0
MAX_OMEGA_O_T = 0.35
TD_ACCEL_SHARE = 0.5  # raw steps shaped to half the drive's acceleration (the rest: load, friction)


def drive_per_count(d: JointDesign, ticks: int = 4) -> float:
    """Largest |change of drive| over the first `ticks` ticks after the measurement steps by one
    count, the reference and the drive fed back held (controller alone, linear, no latch)."""
    from .reference import ControllerCoefficients, ReferenceController

    coeffs = dataclasses.replace(
        ControllerCoefficients.from_design(d),
        drive_limit=float("inf"),
        hold_band_counts=0.0,
        hold_release_counts=0.0,
        td_accel=0.0,
        td_speed=0.0,
    )
    c = ReferenceController(coeffs)
    c.enable_adrc(0.0, 0.0)
    u0 = c.compute(0.0, 0.0, r_dot=0.0)
    c.commit(u0, 0.0)
    worst = 0.0
    for _ in range(ticks):
        u = c.compute(0.0, 1.0)
        worst = max(worst, abs(u - u0))
        c.commit(u0, 1.0)  # the plant's drive unchanged: the controller's own response
    return worst


def phase_margin_at(d: JointDesign, ratio: float) -> float:
    """Phase margin (deg) of the loop with the plant's b0 = ratio * design b0; -inf if unstable."""
    if spectral_radius(nominal_closed_loop(d, d.b0 * ratio).A) >= 1.0:
        return float("-inf")
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # python-control's note when it falls back to 'frd'
        _, pms, _, _, _ = control.stability_margins(loop_gain(d, d.b0 * ratio), returnall=True)[:5]
    return float(np.min(np.abs(pms))) if len(pms) else float("inf")


def margin_report(d: JointDesign) -> dict:
    lo, hi = B0_RATIO_RANGE
    return {
        "drive_per_count": drive_per_count(d),
        "omega_o_T": d.omega_o_T,
        "phase_margin_deg": {f"{r:g}": phase_margin_at(d, r) for r in (lo, 1.0, hi)},
    }


def margin_problem(d: JointDesign) -> str | None:
    """Why this design fails the stated robustness margin, or None."""
    rep = margin_report(d)
    if rep["drive_per_count"] > MAX_DRIVE_PER_COUNT * (1 + 1e-9):
        return (
            f"one count of measurement moves the drive by {rep['drive_per_count']:.3g} > "
            f"{MAX_DRIVE_PER_COUNT:g} (lower omega_c/omega_o, or identify a larger b0)"
        )
    for r, pm in rep["phase_margin_deg"].items():
        if pm < MIN_PHASE_MARGIN_DEG:
            return (
                f"phase margin {pm:.1f} deg < {MIN_PHASE_MARGIN_DEG:g} deg when the true b0 is {r} x the "
                "design's (lower omega_c)"
            )
    return None


def choose_bandwidths(joint: JointConfig, T: float) -> tuple[float, float]:
    """(omega_c, omega_o): the largest whole-number omega_c (omega_o = OMEGA_RATIO*omega_c) that
    meets the margin for this joint's b0 and method at sample period T (every omega_c up to the
    omega_o*T bound is checked: the phase margin is not monotonic)."""

    def design(wc):
        a = dataclasses.replace(joint.adrc, omega_c=wc, omega_o=OMEGA_RATIO * wc)
        return design_joint(dataclasses.replace(joint, adrc=a), T)

    # The drive per count only grows with omega_c: find the fastest that meets it, then walk
    # down to the first that also meets the phase margins (they are nearly flat in omega_c).
    wc_max = math.floor(MAX_OMEGA_O_T / (OMEGA_RATIO * T) + 1e-9)
    wc = 1
    while wc < wc_max and drive_per_count(design(float(wc + 1))) <= MAX_DRIVE_PER_COUNT * (1 + 1e-9):
        wc += 1
    while wc >= 1:
        if margin_problem(design(float(wc))) is None:
            return float(wc), OMEGA_RATIO * wc
        wc -= 1
    raise ConfigError("<design>", f"{joint.name}.adrc", "no omega_c >= 1 rad/s meets the robustness margin")


def check_margins(cfg: Config) -> None:
    """Refuse a config whose gains fail the stated robustness margin (edarm-design exits 2)."""
    for i, j in enumerate(cfg.joints):
        problem = margin_problem(design_joint(j, cfg.board.sample_period_s))
        if problem is not None:
            raise ConfigError(cfg.path, f"joint[{i}].adrc ({j.name})", problem)
