"""Step-response metrics: python-control's step_info plus steady-state error.

step_info assumes the response starts at 0 and rises towards a positive final value, so the
response is shifted by its start value and mirrored for negative steps before it is called.
"""

from __future__ import annotations

import math

import numpy as np

SETTLING_BAND = 0.02        # 2 % settling band (of the step actually made)
RISE_LIMITS = (0.1, 0.9)    # 10-90 % rise time
STEADY_FRACTION = 0.1       # final 10 % of the record = "steady state"


def _finite_or_none(x) -> float | None:
    x = float(x)
    return x if math.isfinite(x) else None


def step_metrics(t, y, r, delta: float | None = None) -> dict:
    """Metrics of a recorded step response.

    t: seconds, y: measured position (counts), r: reference (counts), all the same length,
    the step at (or just before) t[0]. delta: commanded step size (counts); by default the
    reference's final value minus the measured start.

    Returns rise_time_s, settling_time_s (2 % of the final value, relative to the step start),
    overshoot_pct, steady_state_error_counts (reference minus mean final position, signed) and
    steady_state_error_pct (|error| as a percentage of |delta|). Times are None when the
    response never got there (e.g. it did not move).
    """
    import control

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
    r_final = float(np.mean(r[-tail:]))
    error = r_final - y_final

    sign = 1.0 if delta > 0 else -1.0
    shifted = (y - y0) * sign
    moved = (y_final - y0) * sign
    rise = settling = overshoot = None
    if moved > 0:
        info = control.step_info(shifted, t - t[0], final_output=moved,
                                 SettlingTimeThreshold=SETTLING_BAND, RiseTimeLimits=RISE_LIMITS)
        rise = _finite_or_none(info["RiseTime"])
        settling = _finite_or_none(info["SettlingTime"])
        overshoot = _finite_or_none(info["Overshoot"])
    return {
        "delta_counts": float(delta),
        "rise_time_s": rise,
        "settling_time_s": settling,
        "overshoot_pct": overshoot,
        "steady_state_error_counts": error,
        "steady_state_error_pct": 100.0 * abs(error) / abs(delta),
        "final_position_counts": y_final,
    }
