"""Continuous ESO -> discrete observer coefficients (docs/design.md#3-discretization).

Everything is in joint counts: y = position (counts), u = drive (-1..1), plant
q'' = f + b0*u, extended state [q, q', f]. The discrete observer is written in one
"predict + correct" form for both methods so the firmware has a single code path:

    z[k]   = x[k] + lc*(y[k] - x1[k])                 (estimate used by the control law)
    x[k+1] = phi*x[k] + gamma_u*u[k] + gamma_y*y[k]   (u = the drive really applied)

Tustin: lc = 0 and x is the estimate.  ZOH-current (Miklosovic, Radke & Gao 2006; Herbst):
x is the predicted state, z the current (corrected) estimate.
"""

from __future__ import annotations

from dataclasses import dataclass

import control
import numpy as np
import scipy.linalg
import scipy.signal

A_EXT = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, 0.0]])
C_EXT = np.array([[1.0, 0.0, 0.0]])

TUSTIN = "tustin"
ZOH_CURRENT = "zoh_current"
METHOD_CODES = {TUSTIN: 0, ZOH_CURRENT: 1}  # header enum Discretization


@dataclass(frozen=True)
class EsoCoefficients:
    phi: np.ndarray  # 3x3
    gamma_u: np.ndarray  # 3
    gamma_y: np.ndarray  # 3
    lc: np.ndarray  # 3 (zeros for Tustin)
    method: str

    @property
    def correction_matrix(self) -> np.ndarray:
        """Matrix whose eigenvalues are the observer's error poles: phi itself."""
        return self.phi


def eso_beta(omega_o: float) -> np.ndarray:
    """Bandwidth parameterization (paper eq. 4.26): (s + ω0)^3 => β = [3ω0, 3ω0², ω0³]."""
    return np.array([3.0 * omega_o, 3.0 * omega_o**2, omega_o**3])


def extended_plant(b0: float):
    """A, B (3x1), C of the extended double integrator in counts."""
    return A_EXT.copy(), np.array([[0.0], [b0], [0.0]]), C_EXT.copy()


def tustin_eso(omega_o: float, b0: float, T: float) -> EsoCoefficients:
    """Bilinear transform of z' = (A - βC) z + B u + β y, inputs [u, y] held over the sample."""
    A, B, C = extended_plant(b0)
    L = eso_beta(omega_o).reshape(3, 1)
    Ao = A - L @ C
    Bo = np.hstack([B, L])
    Ad, Bd, _, _, _ = scipy.signal.cont2discrete((Ao, Bo, np.eye(3), np.zeros((3, 2))), T, method="bilinear")
    return EsoCoefficients(phi=Ad, gamma_u=Bd[:, 0].copy(), gamma_y=Bd[:, 1].copy(), lc=np.zeros(3), method=TUSTIN)


def zoh_plant(b0: float, T: float):
    """Exact ZOH discretization of the extended plant: Ad = expm(A T), Bd = ∫ expm(A τ) dτ B."""
    A, B, _ = extended_plant(b0)
    n = A.shape[0]
    # Van Loan block trick: expm([[A, B], [0, 0]] T) = [[Ad, Bd], [0, I]].
    M = np.zeros((n + 1, n + 1))
    M[:n, :n] = A * T
    M[:n, n:] = B * T
    E = scipy.linalg.expm(M)
    return E[:n, :n], E[:n, n]


def zoh_current_eso(omega_o: float, b0: float, T: float) -> EsoCoefficients:
    """ZOH plant with a current estimator: triple pole of (I - Lc C) Ad at exp(-ω0 T)."""
    Ad, Bd = zoh_plant(b0, T)
    pole = np.exp(-omega_o * T)
    # eig((I - Lc C) Ad) = eig(Ad - Lc (C Ad)): an observer-gain problem for (Ad, C Ad).
    # Ackermann handles the repeated pole that place() refuses.
    CAd = C_EXT @ Ad
    Lc = np.asarray(control.acker(Ad.T, CAd.T, [pole, pole, pole])).reshape(3)
    phi = Ad @ (np.eye(3) - np.outer(Lc, C_EXT[0]))
    return EsoCoefficients(phi=phi, gamma_u=Bd.copy(), gamma_y=Ad @ Lc, lc=Lc, method=ZOH_CURRENT)


def discretize_eso(omega_o: float, b0: float, T: float, method: str) -> EsoCoefficients:
    if method == TUSTIN:
        return tustin_eso(omega_o, b0, T)
    if method == ZOH_CURRENT:
        return zoh_current_eso(omega_o, b0, T)
    raise ValueError(f"unknown discretization method {method!r}")


def expected_observer_pole(omega_o: float, T: float, method: str) -> float:
    """Where each method maps the continuous triple pole s = -ω0."""
    if method == TUSTIN:
        return (1.0 - omega_o * T / 2.0) / (1.0 + omega_o * T / 2.0)
    return float(np.exp(-omega_o * T))


def observer_poles(eso: EsoCoefficients) -> np.ndarray:
    """Eigenvalues of phi. A triple root is ill-conditioned (eig() scatters it by ~eps^(1/3)),
    so when phi's characteristic polynomial is (z - p)^3 to round-off, return p three times
    with p = trace/3 (the exact mean of the eigenvalues)."""
    eig = np.linalg.eigvals(eso.phi)
    p = float(np.trace(eso.phi)) / 3.0
    char = np.poly(eso.phi)
    triple = np.poly([p, p, p])
    if np.allclose(char, triple, rtol=0.0, atol=1e-12 * max(1.0, float(np.max(np.abs(char))))):
        return np.array([p, p, p], dtype=complex)
    return np.sort_complex(eig)
