"""Identify b0 (and a constant load) from a logged run: `edarm-design identify LOG.csv`.

The log is CSV with a header row containing `time` (s), `position` (counts) and `drive`
(-1..1, the applied drive), e.g. what `edarm record` writes for an open-loop pulse.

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

    def to_json(self) -> dict:
        return dict(self.__dict__)


def read_log(path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    p = pathlib.Path(path)
    try:
        text = p.read_text()
    except OSError as exc:
        raise LogError(f"{p}: <file>: cannot read: {exc.strerror or exc}") from None
    rows = list(csv.reader(line for line in text.splitlines() if line.strip() and not line.startswith("#")))
    if not rows:
        raise LogError(f"{p}: <file>: empty")
    header = [h.strip() for h in rows[0]]
    missing = [c for c in REQUIRED if c not in header]
    if missing:
        raise LogError(f"{p}: line 1: missing column(s) {', '.join(missing)} (have: {', '.join(header)})")
    idx = [header.index(c) for c in REQUIRED]
    data = []
    for n, row in enumerate(rows[1:], 2):
        try:
            vals = [float(row[i]) for i in idx]
        except (ValueError, IndexError):
            raise LogError(f"{p}: line {n}: expected numbers in {', '.join(REQUIRED)}") from None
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


def identify_b0(t: np.ndarray, q: np.ndarray, u: np.ndarray) -> Identification:
    t = np.asarray(t, float) - float(t[0])
    q = np.asarray(q, float)
    u = np.asarray(u, float)
    dt = np.diff(t)
    # Exact double integral of a piecewise-constant u (u[k] held on [t_k, t_k+1)).
    v_int = np.concatenate([[0.0], np.cumsum(u[:-1] * dt)])
    w = np.concatenate([[0.0], np.cumsum(v_int[:-1] * dt + 0.5 * u[:-1] * dt * dt)])
    A = np.column_stack([np.ones_like(t), t, 0.5 * t * t, w])
    coef, *_ = np.linalg.lstsq(A, q, rcond=None)
    resid = q - A @ coef
    return Identification(b0=float(coef[3]), load_cps2=float(coef[2]), v0=float(coef[1]),
                          rms_residual_counts=float(np.sqrt(np.mean(resid**2))), samples=len(t),
                          drive_span=float(np.max(np.abs(u))))


@dataclass(frozen=True)
class RelayResult:
    ku: float            # ultimate gain, drive per count
    tu: float            # ultimate period, s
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
    return RelayResult(ku=4.0 * d / (math.pi * a), tu=float(np.mean(periods)), amplitude_counts=a,
                       relay_amplitude=d, cycles=len(periods))
