"""Closed-loop simulation of one joint for the design report: the reference controller
(reference.py) on a double integrator q'' = b0_plant*u + f, with the drive held over each
sample (exact ZOH integration), optional encoder quantization and a disturbance f(t).

This is a design tool, not the emulator (hil_sim runs the real firmware on a physical plant).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from collections.abc import Callable

import numpy as np

from .reference import ControllerCoefficients, ReferenceController


@dataclass
class DoubleIntegratorPlant:
    b0: float  # true input gain, counts/s² per unit drive
    T: float
    q: float = 0.0  # position, counts
    v: float = 0.0  # speed, counts/s
    quantize: bool = False  # encoder returns whole counts (round to nearest)
    disturbance: Callable[[float, float, float], float] | None = None  # f(t, q, v) in counts/s²
    stiction_cps2: float = 0.0  # at rest, |b0*u + f| below this does not move the joint
    t: float = field(default=0.0, init=False)

    def measure(self) -> float:
        return float(math.floor(self.q + 0.5)) if self.quantize else self.q

    def step(self, u: float) -> None:
        a = self.b0 * u + (self.disturbance(self.t, self.q, self.v) if self.disturbance else 0.0)
        if self.v == 0.0 and abs(a) <= self.stiction_cps2:
            self.t += self.T
            return
        nv = self.v + a * self.T
        if self.stiction_cps2 > 0.0 and self.v != 0.0 and (nv > 0.0) != (self.v > 0.0):
            # friction stops the joint at zero speed (it sticks until the force breaks it away)
            self.q += 0.5 * self.v * self.T
            self.v = 0.0
            self.t += self.T
            return
        self.q += self.v * self.T + 0.5 * a * self.T * self.T
        self.v += a * self.T
        self.t += self.T


@dataclass(frozen=True)
class SimResult:
    t: np.ndarray
    r: np.ndarray
    y: np.ndarray
    u: np.ndarray
    z: np.ndarray  # (n, 3) estimate used by the control law


def run_closed_loop(
    coeffs: ControllerCoefficients,
    T: float,
    reference: Callable[[int], float],
    n: int,
    plant: DoubleIntegratorPlant,
    mode: str = "adrc",
) -> SimResult:
    """Run n ticks; reference(k) gives r in counts. The controller starts bumplessly at the
    plant's measured position."""
    ctl = ReferenceController(coeffs)
    y0 = plant.measure()
    if mode == "adrc":
        ctl.enable_adrc(y0)
    elif mode == "pd":
        ctl.enable_pd(reference(0), y0)
    t, r, y, u, z = (np.zeros(n) for _ in range(5))
    z = np.zeros((n, 3))
    for k in range(n):
        yk = plant.measure()
        rk = reference(k)
        uk = ctl.compute(rk, yk)
        ctl.commit(uk, yk)
        t[k], r[k], y[k], u[k], z[k] = k * T, rk, yk, uk, ctl.z
        plant.step(uk)
    return SimResult(t=t, r=r, y=y, u=u, z=z)


def simulate_step(
    design,
    step_counts: float,
    duration_s: float | None = None,
    *,
    b0_plant: float | None = None,
    drive_limit: float | None = None,
    hold_band_counts: float | None = None,
    td_accel: float | None = None,
    quantize: bool = False,
    disturbance=None,
    mode: str = "adrc",
    stiction_cps2: float = 0.0,
) -> SimResult:
    """Step of `step_counts` from rest at 0, reference applied from tick 0.

    drive_limit / hold_band_counts override the design's values (use math.inf and 0.0 for the
    linear, nominal loop: a zero hold band never latches, td_accel = 0 feeds the raw step to the
    law unshaped)."""
    coeffs = ControllerCoefficients.from_design(design)
    changes = {}
    if drive_limit is not None:
        changes["drive_limit"] = float(drive_limit)
    if td_accel is not None:
        changes["td_accel"] = float(td_accel)
    if hold_band_counts is not None:
        changes["hold_band_counts"] = float(hold_band_counts)
        changes["hold_release_counts"] = max(float(hold_band_counts), coeffs.hold_release_counts)
    if changes:
        coeffs = _replace(coeffs, **changes)
    T = design.T
    n = int(round((duration_s if duration_s is not None else 4.0 * design.predicted_settling_s) / T)) + 1
    plant = DoubleIntegratorPlant(
        b0=design.b0 if b0_plant is None else b0_plant,
        T=T,
        quantize=quantize,
        disturbance=disturbance,
        stiction_cps2=stiction_cps2,
    )
    return run_closed_loop(coeffs, T, lambda k: float(step_counts), n, plant, mode=mode)


def _replace(coeffs: ControllerCoefficients, **changes) -> ControllerCoefficients:
    import dataclasses

    return dataclasses.replace(coeffs, **changes)
