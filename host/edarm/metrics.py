"""Step-response metrics, measured about the REFERENCE (not the final value).

A response that stops short of its target has not settled, however still it is: settling
and overshoot are computed against the reference's final value, with a band of
max(2 % of the step, 1 count) (the encoder resolution floors the band). Rise time is
10-90 % of the commanded step.
"""

from __future__ import annotations


import numpy as np

SETTLING_BAND = 0.02  # 2 % of the commanded step ...
SETTLING_FLOOR_COUNTS = 1.0  # ... but never tighter than one encoder count
RISE_LIMITS = (0.1, 0.9)  # 10-90 % rise time
STEADY_FRACTION = 0.1  # final 10 % of the record = "steady state"


def settling_band(delta: float) -> float:
    return max(SETTLING_BAND * abs(delta), SETTLING_FLOOR_COUNTS)


def _first_at_least(t, x, level):
    idx = np.nonzero(x >= level)[0]
    return float(t[idx[0]]) if idx.size else None


def step_metrics(t, y, r, delta: float | None = None) -> dict:
    """Metrics of a recorded step response.

    t: seconds, y: measured position (counts), r: reference (counts), all the same length,
    the step at (or just before) t[0]. delta: commanded step size (counts); by default the
    reference's final value minus the measured start.

    Returns rise_time_s (10-90 % of delta), settling_time_s (from t[0] until y stays within
    settling_band(delta) of the reference's final value; None if it never does by the end of
    the record), overshoot_pct (largest excursion past the reference, % of |delta|),
    steady_state_error_counts (reference minus mean final position, signed),
    steady_state_error_pct (|error| as a percentage of |delta|), settling_band_counts and
    final_position_counts.
    """
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    r = np.asarray(r, dtype=float)
    if t.ndim != 1 or t.size < 3 or y.shape != t.shape or r.shape != t.shape:
        raise ValueError("step_metrics needs t, y, r of the same length (at least 3 samples)")
    y0 = y[0]
    if delta is None:
        delta = float(r[-1] - y0)
    if delta == 0:
        raise ValueError("step_metrics: the step size is 0")
    tail = max(1, int(round(t.size * STEADY_FRACTION)))
    y_final = float(np.mean(y[-tail:]))
    target = float(r[-1])
    error = float(np.mean(r[-tail:])) - y_final

    sign = 1.0 if delta > 0 else -1.0
    t0 = t - t[0]
    progress = (y - y0) * sign  # along the commanded direction
    rise_lo = _first_at_least(t0, progress, RISE_LIMITS[0] * abs(delta))
    rise_hi = _first_at_least(t0, progress, RISE_LIMITS[1] * abs(delta))
    rise = rise_hi - rise_lo if rise_lo is not None and rise_hi is not None else None
    band = settling_band(delta)
    outside = np.nonzero(np.abs(y - target) > band)[0]
    if outside.size == 0:
        settling = 0.0
    elif outside[-1] == t.size - 1:
        settling = None  # still outside at the end of the record
    else:
        settling = float(t0[outside[-1] + 1])
    past = float(np.max((y - target) * sign))
    overshoot = 100.0 * max(past, 0.0) / abs(delta) if progress.max() > 0 else None
    return {
        "delta_counts": float(delta),
        "rise_time_s": rise,
        "settling_time_s": settling,
        "overshoot_pct": overshoot,
        "steady_state_error_counts": error,
        "steady_state_error_pct": 100.0 * abs(error) / abs(delta),
        "settling_band_counts": band,
        "final_position_counts": y_final,
    }
