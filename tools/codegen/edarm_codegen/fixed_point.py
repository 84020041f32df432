"""The firmware's fixed-point control path: formats, coefficient quantization, the generated
header section, and the bit-exact Python model (the oracle of firmware/core/controller_q.cpp).

Formats (Qn = value * 2^n in an int32):
  y                      whole encoder counts (int32)
  r, r_dot               Q8  counts, counts/s          (POS_Q)
  r_ddot                 Q4  counts/s^2                (ACC_Q)
  drive u                Q16, 65536 = full supply      (U_Q)
  observer x0            Q16 counts, RELATIVE to the last measurement y_base (offset form)
  observer x1, x2        Q8 counts/s, Q4 counts/s^2    (X_Q)
Every product is int32 x int32 -> int64; a row of the observer sums four of them (each
coefficient |c| < 2^29, so the sum stays below 2^62) and is rounded back with
roundShift(acc, s) = (acc + 2^(s-1)) >> s (floor shift: round half up). Each row and the law
have their own shift, chosen here as large as the 2^29 bound allows, so every coefficient
keeps >= 16 significant bits (checked: `quantize` raises QuantizationError otherwise).

Saturation (never wrap): states, estimates, errors and the law's terms saturate to int32
(sat32); the per-tick count change dy = y - y_base is clamped to +-MAX_DY (a bigger jump is
an encoder fault the supervisor latches); the drive is clamped to +-drive_limit. Positions
must stay within +-MAX_POSITION counts so that r and y fit Q8 in an int32; the design check
(`check_fixed_point`) refuses encoder ranges, b0 or gains outside what the formats hold.

Per tick, ADRC (the float law of reference.py, in these formats):
  dy = clamp(y - y_base), innov = sat32(dy*2^16 - x0)
  z_i = sat32(x_i + narrow(lc_i*innov, lc_shift_i))     (ZOH-current; Tustin: z = x)
  ep = sat32(r - y_base*2^8 - roundShift(z0, 8))            Q8
  ev = sat32(r_dot - z1)  Q8,   ea = sat32(r_ddot - z2)  Q4
  law = narrow(kp_u*ep + kd_u*ev + inv_b0_u*ea, law_shift), narrow = sat32(roundShift())
  still = ticks y unchanged (0 when it changes; motion_sign = sign of that change)
  tracking differentiator (reference.py step 1b) in tick units: x1 = position - target in
       Q32 counts (int64), v = velocity*T in Q32 counts/tick (int64), d = td_accel*T^2 in Q32
       counts; when r_dot = r_ddot = 0 and d > 0: a new target r shifts x1 by
       (target - r)*2^24; done and stuck off (still >= settle and |r - y| > release when
       holding, >= band when not) restarts it at x1 = y*2^32 - r*2^24, v = 0; not done:
       acc = fhan_q(x1, v, d); shift = narrow(x1, 24), rv = narrow(v*rate, 24) (Q8),
       ra = narrow(acc*rate^2, 28) (Q4) replace (0, r_dot, r_ddot); x1 += v; v += acc; done
       (x1 = v = 0) once |x1| < TD_DONE_POSITION and |v| < td_done_velocity.
       Otherwise x1 = 0, v = round_shift(r_dot*inv_rate, 16) (inv_rate = 2^40/rate), not done.
  ep = sat32(r - y_base*2^8 - roundShift(z0, 8) + shift)
  load estimate (Q24): if still <= LOAD_TICKS and |z1| < LOAD_SPEED:
       sample = sat32(sat32(narrow(-inv_b0_u*z2, law_shift - 8) - motion_sign*(hold_friction << 8))
                      - round_shift(z1*inv_speed, 4)) (back-EMF, Q28 -> Q24; inv_speed =
                      inv_speed_q = round(2^20 / no-load speed), 0 unbounded),
       load = sat32(load + narrow(LOAD_GAIN*sat32(sample - load), 16)); observer reset: load = u_last << 8
  without shaping (d = 0) a resting reference counts as shaped (done)
  hold latch (reference.py, integer compares): resting = r_dot = r_ddot = 0 and done; release if
       holding and (not resting or r != r_hold or |r - y*2^8| > hold_release); engage if not
       holding, |r - y*2^8| < hold_band and either arrived (r_dot = r_ddot = 0, r = td_target,
       |r - y*2^8| < ARRIVED_BAND) or resting, still >= hold_settle_ticks and
       |u_last - narrow(-inv_b0_u*z2, law_shift)| < HOLD_AGREEMENT: r_hold = r,
       u_hold = clamp(roundShift(load, 8)), the shaping (if not done) ends on r (done).
       While holding v = z1, or 0 if z1 points against motion_sign (the D term only brakes),
       u = clamp(sat32(u_hold + narrow(kp_u*(r - y*2^8) - kd_u*v, law_shift))),
       else clamp(law, +-drive_limit)
  commit, ZOH-current (predictor form: phi = A - A*L*e1', A the integrator chain, checked by
          quantize): w0 = sat32(z0 - dy*2^16); y_base = y;
          x0' = sat32(w0 + narrow(a01*z1 + a02*z2 + g0*u, s0)); x1' = sat32(z1 + narrow(a12*z2 + g1*u, s1));
          x2' = z2   (a01 = phi01, a02 = phi02, a12 = phi12, g = gamma_u, in the row formats)
  commit, Tustin: d0 = sat32(x0 - dy*2^16); y_base = y;
          x_i' = narrow(phi_i0*d0 + phi_i1*x1 + phi_i2*x2 + gamma_u_i*u, shift_i)
fhan_q(x1, v, d) (Han's fhan times T^2, a0 = v): y = x1 + v; a = v + y if |y| < d, else
       m = d + 8|y|, j = (bits(m) - 32) >> 1 if bits(m) > 33 else 0,
       a1 = isqrt(d*(m >> 2j)) << j, a = v +- ((a1 - d) >> 1) (sign of y);
       return -a if |a| < d else -d*sign(a)
PD:  e = sat32(r - y*2^8), u0 = roundShift(pd_kp*e + pd_kd*sat32(e - e_prev), PD_SHIFT)
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass

from .reference import (
    ADRC,
    HOLD_AGREEMENT_DRIVE,
    LOAD_FILTER,
    LOAD_SPEED_CPS,
    LOAD_TICKS,
    OFF,
    PD,
    SHAPING_DONE_COUNTS,
    SHAPING_DONE_CPS,
    ControllerCoefficients,
)

POS_Q, ACC_Q, U_Q = 8, 4, 16
X_Q = (16, 8, 4)
PD_SHIFT = 20  # pd_kp, pd_kd in Q(U_Q - POS_Q + PD_SHIFT) = Q28: |gain| < 2
COEF_LIMIT = 1 << 29
MIN_SIGNIFICANT_BITS = 16
MAX_DY = (1 << 15) - 1  # counts per tick the observer accepts (x0 is Q16 in an int32)
MAX_POSITION = (1 << 21) - 1  # |count|: r - y_base*2^8 - z0/2^8 stays inside an int32
MAX_SHIFT = 31  # the firmware's narrow() takes shifts 1..31
I32_MIN, I32_MAX = -(1 << 31), (1 << 31) - 1
RELAY = "relay"
TD_Q = 32  # tracking differentiator: position, velocity per tick in Q32 counts
TD_DONE_POSITION = int(SHAPING_DONE_COUNTS * 2.0**TD_Q + 0.5)  # the float law's constants in Q
HOLD_AGREEMENT = int(HOLD_AGREEMENT_DRIVE * 2.0**U_Q + 0.5)
LOAD_SPEED = int(LOAD_SPEED_CPS * 2.0**POS_Q + 0.5)  # |z2| bound of the load estimate, Q8
LOAD_GAIN = int(LOAD_FILTER * 2.0**16 + 0.5)  # its filter gain, Q16
ARRIVED_BAND = 1 << (POS_Q - 1)  # |r - y| < 0.5 count: arrived (Q8)
LOAD_Q = 24  # the load estimate's format
MIN_RATE_HZ = 513  # inv_rate = 2^40/rate must fit an int32
MAX_RATE_HZ = 46340  # rate^2 must fit an int32


class QuantizationError(ValueError):
    """A design whose coefficients the fixed-point formats cannot hold."""


def sat32(a: int) -> int:
    return I32_MAX if a > I32_MAX else (I32_MIN if a < I32_MIN else a)


def round_shift(a: int, s: int) -> int:
    return (a + (1 << (s - 1))) >> s


def clamp(a: int, lo: int, hi: int) -> int:
    return hi if a > hi else (lo if a < lo else a)


def clamp_position(y: int) -> int:
    return clamp(y, -MAX_POSITION, MAX_POSITION)


def _round(v: float) -> int:
    """Nearest integer, half away from zero (coefficient quantization, done here only)."""
    return int(math.copysign(math.floor(abs(v) + 0.5), v))


def _f32(v: float) -> float:
    return struct.unpack("f", struct.pack("f", v))[0]


def _shift_for(values, what: str) -> int:
    """Largest shift s <= MAX_SHIFT with every |v * 2^s| < 2^29; raises if a nonzero value would keep
    fewer than MIN_SIGNIFICANT_BITS."""
    peak = max(abs(v) for v in values)
    if peak == 0.0:
        return 1
    if not math.isfinite(peak):
        raise QuantizationError(f"{what}: non-finite coefficient")
    s = min(MAX_SHIFT, math.floor(math.log2(COEF_LIMIT / peak)))
    while s > 1 and _round(peak * 2.0**s) >= COEF_LIMIT:
        s -= 1
    if s < 1:
        raise QuantizationError(f"{what}: coefficient {peak:.6g} too large for the fixed-point format")
    for v in values:
        if v != 0.0 and abs(v) * 2.0**s < 2.0 ** (MIN_SIGNIFICANT_BITS - 1):
            raise QuantizationError(
                f"{what}: coefficient {v:.6g} keeps fewer than {MIN_SIGNIFICANT_BITS} bits "
                f"beside {peak:.6g} (shift {s})"
            )
    return s


def _shift_for_row(values, what: str) -> int:
    """Like _shift_for, but tiny entries of a row may lose bits (their products are tiny)."""
    peak = max(abs(v) for v in values)
    if peak == 0.0:
        return 1
    s = min(MAX_SHIFT, math.floor(math.log2(COEF_LIMIT / peak)))
    while s > 1 and _round(peak * 2.0**s) >= COEF_LIMIT:
        s -= 1
    if s < MIN_SIGNIFICANT_BITS - 1 - math.floor(math.log2(peak)) - 1 or s < 1:
        raise QuantizationError(f"{what}: row peak {peak:.6g} cannot be held")
    return s


@dataclass(frozen=True)
class QGains:
    """What the generated header's QJointGains holds for one joint (all ints)."""

    method: int
    kp_u: int
    kd_u: int
    inv_b0_u: int
    law_shift: int
    b0: int
    drive_limit: int
    hold_band: int  # Q8
    hold_release: int  # Q8
    hold_settle_ticks: int
    hold_friction: int  # Q16
    td_d: int  # td_accel*T^2, Q32 counts (0: no shaping)
    td_done_velocity: int  # SHAPING_DONE_CPS*T, Q32 counts per tick
    td_speed: int  # td_speed*T, Q32 counts per tick (td_v's format), int64 (0: no speed bound)
    rate: int  # 1/T, ticks per second
    rate2: int
    inv_rate: int  # round(2^40 / rate)
    phi: tuple  # 3 x 3
    gamma_u: tuple
    shift: tuple
    lc: tuple
    lc_shift: tuple
    predict: tuple  # ZOH-current: (a01, a02, g0, a12, g1, s0, s1); zeros for Tustin
    pd_kp: int
    pd_kd: int

    def flat(self) -> list[int]:
        """Header order (see render_q_section)."""
        out = [
            self.kp_u,
            self.kd_u,
            self.inv_b0_u,
            self.b0,
            self.drive_limit,
            self.hold_band,
            self.hold_release,
            self.hold_friction,
            self.td_d,
            self.td_done_velocity,
            self.td_speed,
            self.rate,
            self.rate2,
            self.inv_rate,
            self.hold_settle_ticks,
            self.law_shift,
            self.method,
        ]
        for row in self.phi:
            out.extend(row)
        out.extend(self.gamma_u)
        out.extend(self.shift)
        out.extend(self.lc)
        out.extend(self.lc_shift)
        out.extend(self.predict)
        return out + [self.pd_kp, self.pd_kd]


def pd_gain_q(kp: float, kd_discrete: float) -> tuple[int, int]:
    """The firmware's conversion (JointControllerQ::setPdGains), mirrored in float32:
    int32(f32(f32(g) * 2^28) + 0.5), truncating; |g| must be < 2 (refused otherwise)."""
    scale = float(1 << (U_Q - POS_Q + PD_SHIFT))
    out = []
    for g in (kp, kd_discrete):
        g = _f32(g)
        if not (0.0 <= g < 2.0):
            raise QuantizationError(f"PD gain {g:g} outside 0..2 (drive per count)")
        out.append(int(_f32(_f32(g * scale) + 0.5)))
    return out[0], out[1]


def quantize(c: ControllerCoefficients, what: str = "joint") -> QGains:
    """Fixed-point coefficients of one joint's float design (the float64 values, not float32)."""
    F = X_Q
    shifts, phi_q, gu_q = [], [], []
    for i in range(3):
        row = [c.phi[i][j] * 2.0 ** (F[i] - F[j]) for j in range(3)] + [c.gamma_u[i] * 2.0 ** (F[i] - U_Q)]
        s = _shift_for_row(row, f"{what}: observer row {i}")
        shifts.append(s)
        q = [_round(v * 2.0**s) for v in row]
        phi_q.append(tuple(q[:3]))
        gu_q.append(q[3])
    predict = (0, 0, 0, 0, 0, 1, 1)
    if c.method == 1:
        predict = _predictor(c, what)
    lc_q, lc_s = [], []
    for i in range(3):
        v = c.lc[i] * 2.0 ** (F[i] - X_Q[0])
        s = _shift_for([v], f"{what}: lc{i}")
        lc_s.append(s)
        lc_q.append(_round(v * 2.0**s))
    law = [
        c.kp * c.inv_b0 * 2.0 ** (U_Q - POS_Q),
        c.kd * c.inv_b0 * 2.0 ** (U_Q - POS_Q),
        c.inv_b0 * 2.0 ** (U_Q - ACC_Q),
    ]
    ls = _shift_for(law, f"{what}: control law")
    if ls <= LOAD_Q - U_Q:
        raise QuantizationError(f"{what}: control law shift {ls} leaves no room for the Q{LOAD_Q} load estimate")
    if not 0.0 < c.drive_limit <= 1.0:
        raise QuantizationError(f"{what}: drive_limit {c.drive_limit:g} outside (0, 1]")
    b0 = _round(c.b0)
    if not 1 <= b0 < (1 << 24):
        raise QuantizationError(f"{what}: b0 {c.b0:g} outside 1..2^24 counts/s^2")
    pd_kp, pd_kd = pd_gain_q(c.pd_kp, c.pd_kd_discrete)
    if not 1 <= int(c.hold_settle_ticks) <= 0xFFFF:
        raise QuantizationError(f"{what}: hold_settle_ticks {c.hold_settle_ticks} outside 1..65535")
    rate = _round(1.0 / c.sample_period_s)
    if abs(rate * c.sample_period_s - 1.0) > 1e-9 or not MIN_RATE_HZ <= rate <= MAX_RATE_HZ:
        raise QuantizationError(
            f"{what}: sample rate 1/{c.sample_period_s:g} s is not a whole number of Hz in {MIN_RATE_HZ}..{MAX_RATE_HZ}"
        )
    td_d = _round(c.td_accel * c.sample_period_s**2 * 2.0**TD_Q) if c.td_accel > 0.0 else 0
    if td_d and not (1 << 10) <= td_d < (1 << 31):
        raise QuantizationError(
            f"{what}: td_accel {c.td_accel:g} counts/s^2 outside what the tracking "
            f"differentiator's Q32 format holds at {rate} Hz"
        )
    td_speed = _round(c.td_speed * c.sample_period_s * 2.0**TD_Q) if c.td_speed > 0.0 else 0
    if td_speed and not (1 << 16) <= td_speed < (1 << 40):
        raise QuantizationError(
            f"{what}: td_speed {c.td_speed:g} counts/s outside what the tracking "
            f"differentiator's Q{TD_Q} format holds at {rate} Hz"
        )
    if td_speed and LOAD_SPEED * inv_speed_q(td_speed, rate) >= 1 << 31:
        # the load estimate's back-EMF term z1*inv_speed_q must stay an int32 for |z1| <
        # LOAD_SPEED: td_speed above ~37.5 counts/s
        raise QuantizationError(
            f"{what}: td_speed {c.td_speed:g} counts/s too slow for the load estimate's back-EMF term (0: no bound)"
        )
    if not 0.0 <= c.hold_friction_drive <= 1.0:
        raise QuantizationError(f"{what}: hold_friction_drive {c.hold_friction_drive:g} outside 0..1")
    return QGains(
        method=int(c.method),
        kp_u=_round(law[0] * 2.0**ls),
        kd_u=_round(law[1] * 2.0**ls),
        inv_b0_u=_round(law[2] * 2.0**ls),
        law_shift=ls,
        b0=b0,
        drive_limit=_round(c.drive_limit * 2.0**U_Q),
        hold_band=_round(c.hold_band_counts * 2.0**POS_Q),
        hold_release=_round(c.hold_release_counts * 2.0**POS_Q),
        hold_settle_ticks=int(c.hold_settle_ticks),
        hold_friction=_round(c.hold_friction_drive * 2.0**U_Q),
        td_d=td_d,
        td_done_velocity=_round(SHAPING_DONE_CPS * c.sample_period_s * 2.0**TD_Q),
        td_speed=td_speed,
        rate=rate,
        rate2=rate * rate,
        inv_rate=_round(2.0**40 / rate),
        phi=tuple(phi_q),
        gamma_u=tuple(gu_q),
        shift=tuple(shifts),
        lc=tuple(lc_q),
        lc_shift=tuple(lc_s),
        predict=predict,
        pd_kp=pd_kp,
        pd_kd=pd_kd,
    )


def _predictor(c: ControllerCoefficients, what: str) -> tuple:
    """The ZOH-current observer's update as x' = A*z + B*u (z = x + L*innov, this tick's
    estimate): its phi must be A - A*L*e1' with A = [[1, a01, a02], [0, 1, a12], [0, 0, 1]] and
    gamma_u[2] = 0, which is how the design builds it (A*L = gamma_y)."""
    phi, gy, gu = c.phi, c.gamma_y, c.gamma_u

    def close(a, b):
        return abs(a - b) <= 1e-6 * max(1.0, abs(a), abs(b))

    ok = (
        close(phi[1][1], 1.0)
        and close(phi[2][2], 1.0)
        and close(phi[2][1], 0.0)
        and close(gu[2], 0.0)
        and close(phi[1][0], -gy[1])
        and close(phi[2][0], -gy[2])
        and close(phi[0][0], 1.0 - gy[0])
    )
    if not ok:
        raise QuantizationError(f"{what}: ZOH-current observer is not in predictor form (phi != A - A*L*e1')")
    F = X_Q
    row0 = [phi[0][1] * 2.0 ** (F[0] - F[1]), phi[0][2] * 2.0 ** (F[0] - F[2]), gu[0] * 2.0 ** (F[0] - U_Q)]
    s0 = _shift_for_row(row0, f"{what}: observer predictor row 0")
    row1 = [phi[1][2] * 2.0 ** (F[1] - F[2]), gu[1] * 2.0 ** (F[1] - U_Q)]
    s1 = _shift_for_row(row1, f"{what}: observer predictor row 1")
    q0 = [_round(v * 2.0**s0) for v in row0]
    q1 = [_round(v * 2.0**s1) for v in row1]
    return (q0[0], q0[1], q0[2], q1[0], q1[1], s0, s1)


def fixed_point_problem(joint, d) -> tuple[str, str] | None:
    """(field, reason) if the fixed-point path cannot run this joint's design, else None
    (part of the design check: edarm-design emits no header for such a config)."""
    lo, hi = joint.encoder_range
    if max(abs(lo), abs(hi)) > MAX_POSITION:
        return "encoder_range", (
            f"{lo}..{hi} beyond +-{MAX_POSITION} counts, what the fixed-point reference (Q8 in an int32) holds"
        )
    try:
        quantize(ControllerCoefficients.from_design(d), "fixed point")
    except QuantizationError as exc:
        field = "adrc.b0" if "b0" in str(exc) else ("pd" if "PD" in str(exc) else "adrc.omega_o")
        return field, str(exc)
    return None


def inv_speed_q(td_speed: int, rate: int) -> int:
    """round(2^20 / no-load speed in counts/s) from td_speed (Q32 counts per tick) and the rate:
    the load estimate's back-EMF coefficient (controller_q.cpp configure); 0 without a bound."""
    d = td_speed * rate
    return ((1 << 52) + d // 2) // d if d > 0 else 0


def narrow(a: int, s: int) -> int:
    """fixed_point.h narrow(): round half up by s bits, saturate to int32."""
    return sat32(round_shift(a, s))


def speed_bounded_q(acc: int, v: int, vmax: int) -> int:
    """fhan_q's acc cut so that v + acc stays within +-vmax (Q32 counts per tick; 0: no bound):
    only speeding up is cut. The firmware's speedBoundedQ, operation for operation."""
    if vmax > 0:
        if acc > 0 and v + acc > vmax:
            return 0 if v >= vmax else vmax - v
        if acc < 0 and v + acc < -vmax:
            return 0 if v <= -vmax else -vmax - v
    return acc


def fhan_q(x1: int, v: int, d: int) -> int:
    """Han's fhan in tick units (module docstring; controller_q.cpp fhanQ, operation for operation)."""
    y = x1 + v
    if abs(y) < d:
        a = v + y
    else:
        m = d + 8 * abs(y)
        bits = m.bit_length()
        j = (bits - 32) >> 1 if bits > 33 else 0
        a1 = math.isqrt(d * (m >> (2 * j))) << j
        half = (a1 - d) >> 1
        a = v + half if y > 0 else v - half
    if abs(a) < d:
        return -a
    return -d if a > 0 else d


def to_q(value: float, q: int) -> int:
    """A float quantity in Qq, rounded half away from zero and saturated (host side only)."""
    return sat32(_round(value * 2.0**q))


# ---------------------------------------------------------------- the bit-exact model


class QController:
    """One joint's fixed-point controller, operation for operation as controller_q.cpp.
    Inputs and outputs are ints in the formats above."""

    def __init__(self, g: QGains):
        self.g = g
        self.mode = OFF
        self.x = [0, 0, 0]
        self.z = [0, 0, 0]  # z0 relative to y_base (Q16), z1 Q8, z2 Q4
        self.y_base = 0
        self.z_base = 0  # the y_base z0 was relative to when compute() ran
        self.e_prev = 0
        self.u_last = 0
        self.pd_kp, self.pd_kd = g.pd_kp, g.pd_kd
        self.relay_amplitude = 0
        self.relay_hysteresis = 0
        self.relay_sign = 1
        self.holding = False
        self.still = 0
        self.y_prev = 0
        self.r_hold = 0
        self.u_hold = 0
        self.saturated = False
        self.td_x1 = 0  # tracking differentiator: position - target (Q32 counts),
        self.td_v = 0  # velocity (Q32 counts per tick), target (Q8), done
        self.td_target = 0
        self.td_done = True
        self.motion_sign = 0
        self.load = 0  # load estimate, Q24
        # back-EMF in the load estimate: round(2^20 / no-load speed) (controller_q.cpp configure)
        self.inv_speed = inv_speed_q(g.td_speed, g.rate)

    def _start_shaping(self, target: int, x1: int, v: int) -> None:
        self.td_target, self.td_x1, self.td_v, self.td_done = target, x1, v, False

    def set_pd_gains(self, kp: float, td: float, T: float) -> None:
        self.pd_kp, self.pd_kd = pd_gain_q(kp, _f32(_f32(_f32(kp) * _f32(td)) / _f32(T)))

    def forget_drive(self, y: int) -> None:
        self.u_last = 0
        self.reset_observer(y)

    def reset_observer(self, y: int) -> None:
        self.y_base = clamp_position(y)
        self.holding, self.still, self.y_prev = False, 0, self.y_base
        self.x = [0, 0, sat32(-round_shift(self.g.b0 * self.u_last, U_Q - X_Q[2]))]
        self.load = self.u_last << (LOAD_Q - U_Q)

    def select(self, mode: str, r: int, y: int) -> None:
        self.mode = mode
        self.holding, self.still, self.y_prev = False, 0, clamp_position(y)
        if mode == ADRC:
            self.reset_observer(y)
            r = clamp(r, -(MAX_POSITION << POS_Q), MAX_POSITION << POS_Q)
            self._start_shaping(r, (self.y_base << 32) - (r << 24), 0)
        elif mode == PD:
            self.e_prev = sat32(r - (y << POS_Q))
        elif mode == RELAY:
            self.relay_sign = -1 if r - (y << POS_Q) < 0 else 1

    def event(self, name: str, r: int, y: int) -> None:
        """The golden run's events (golden.EVENTS)."""
        if name in ("adrc", "pd", "off"):
            self.select(name, r, y)
        elif name == "reset":
            self.reset_observer(y)
        elif name != "none":
            raise ValueError(f"unknown event {name!r}")

    def shift_position(self, delta: int) -> None:
        self.y_base = clamp_position(self.y_base + delta)
        self.z_base = clamp_position(self.z_base + delta)
        self.y_prev = clamp_position(self.y_prev + delta)
        self.r_hold = sat32(self.r_hold + (delta << POS_Q))
        self.td_target = sat32(self.td_target + (delta << POS_Q))

    def _clamp(self, u0: int) -> int:
        lim = self.g.drive_limit
        if u0 > lim:
            self.saturated = True
            return lim
        if u0 < -lim:
            self.saturated = True
            return -lim
        return u0

    def compute(self, r: int, y: int, r_dot: int = 0, r_ddot: int = 0) -> int:
        g = self.g
        self.saturated = False
        if self.mode == ADRC:
            x = self.x
            y = clamp_position(y)
            r = clamp(r, -(MAX_POSITION << POS_Q), MAX_POSITION << POS_Q)
            dy = max(-MAX_DY, min(MAX_DY, y - self.y_base))
            innov = sat32((dy << X_Q[0]) - x[0])
            if g.method == 1:
                self.z = [sat32(x[i] + sat32(round_shift(g.lc[i] * innov, g.lc_shift[i]))) for i in range(3)]
            else:
                self.z = list(x)
            z = self.z
            self.z_base = self.y_base
            abs_err = abs(r - (y << POS_Q))
            if y == self.y_prev:
                self.still = min(self.still + 1, 0xFFFF)
            else:
                self.still = 0
                self.motion_sign = 1 if y > self.y_prev else -1
            self.y_prev = y
            if self.still <= LOAD_TICKS and abs(z[1]) < LOAD_SPEED:
                sample = sat32(
                    sat32(
                        narrow(-(g.inv_b0_u * z[2]), g.law_shift - (LOAD_Q - U_Q))
                        - self.motion_sign * (g.hold_friction << (LOAD_Q - U_Q))
                    )
                    - round_shift(z[1] * self.inv_speed, 4)
                )
                self.load = sat32(self.load + narrow(LOAD_GAIN * sat32(sample - self.load), 16))
            shift, rv, ra = 0, r_dot, r_ddot
            if r_dot == 0 and r_ddot == 0 and g.td_d > 0:
                if r != self.td_target:
                    self.td_x1 += (self.td_target - r) << 24
                    self.td_target, self.td_done = r, False
                stuck_off = self.still >= g.hold_settle_ticks and (
                    abs_err > g.hold_release if self.holding else abs_err >= g.hold_band
                )
                if self.td_done and stuck_off:
                    self._start_shaping(r, (y << 32) - (r << 24), 0)
                if not self.td_done:
                    acc = speed_bounded_q(fhan_q(self.td_x1, self.td_v, g.td_d), self.td_v, g.td_speed)
                    shift = narrow(self.td_x1, 24)
                    rv = narrow(self.td_v * g.rate, 24)
                    ra = narrow(acc * g.rate2, 28)
                    self.td_x1 += self.td_v
                    self.td_v += acc
                    if abs(self.td_x1) < TD_DONE_POSITION and abs(self.td_v) < g.td_done_velocity:
                        self._start_shaping(self.td_target, 0, 0)
                        self.td_done = True
            else:
                self._start_shaping(r, 0, round_shift(r_dot * g.inv_rate, 16))
                if r_dot == 0 and r_ddot == 0:
                    self.td_done = True  # no shaping configured
            ep = sat32(r - (self.y_base << POS_Q) - round_shift(z[0], X_Q[0] - POS_Q) + shift)
            ev = sat32(rv - z[1])
            ea = sat32(ra - z[2])
            resting_input = r_dot == 0 and r_ddot == 0
            resting = resting_input and self.td_done
            if self.holding and (not resting or r != self.r_hold or abs_err > g.hold_release):
                self.holding = False
            if not self.holding and abs_err < g.hold_band:
                engage = resting_input and r == self.td_target and abs_err < ARRIVED_BAND
                if not engage and resting and self.still >= g.hold_settle_ticks:
                    engage = abs(self.u_last - narrow(-(g.inv_b0_u * z[2]), g.law_shift)) < HOLD_AGREEMENT
                if engage:
                    self.holding = True
                    self.r_hold = r
                    self.u_hold = clamp(round_shift(self.load, LOAD_Q - U_Q), -g.drive_limit, g.drive_limit)
                    if not self.td_done:
                        self._start_shaping(r, 0, 0)
                        self.td_done = True
            if self.holding:
                v = 0 if z[1] * self.motion_sign < 0 else z[1]  # braking only (controller_q.cpp)
                return self._clamp(sat32(self.u_hold + narrow(g.kp_u * (r - (y << POS_Q)) - g.kd_u * v, g.law_shift)))
            return self._clamp(narrow(g.kp_u * ep + g.kd_u * ev + g.inv_b0_u * ea, g.law_shift))
        self.z = [0, 0, 0]
        if self.mode == PD:
            e = sat32(r - (y << POS_Q))
            u0 = sat32(round_shift(self.pd_kp * e + self.pd_kd * sat32(e - self.e_prev), PD_SHIFT))
            self.e_prev = e
            return self._clamp(u0)
        if self.mode == RELAY:
            e = r - (y << POS_Q)
            if e > self.relay_hysteresis:
                self.relay_sign = 1
            elif e < -self.relay_hysteresis:
                self.relay_sign = -1
            return self._clamp(self.relay_sign * self.relay_amplitude)
        return 0

    def commit(self, u: int, y: int) -> None:
        self.u_last = u
        if self.mode != ADRC:
            self.z = [0, 0, 0]
            return
        g, x = self.g, self.x
        y = clamp_position(y)
        dy = max(-MAX_DY, min(MAX_DY, y - self.y_base))
        self.y_base = y
        if g.method == 1:
            a01, a02, g0, a12, g1, s0, s1 = g.predict
            z = self.z
            w0 = sat32(z[0] - (dy << X_Q[0]))
            self.x = [
                sat32(w0 + narrow(a01 * z[1] + a02 * z[2] + g0 * u, s0)),
                sat32(z[1] + narrow(a12 * z[2] + g1 * u, s1)),
                z[2],
            ]
            return
        d = (sat32(x[0] - (dy << X_Q[0])), x[1], x[2])
        self.x = [
            narrow(g.phi[i][0] * d[0] + g.phi[i][1] * d[1] + g.phi[i][2] * d[2] + g.gamma_u[i] * u, g.shift[i])
            for i in range(3)
        ]

    def estimate(self) -> tuple[float, float, float]:
        """z in float units (counts, counts/s, counts/s^2), absolute position."""
        return (self.z_base + self.z[0] / 2.0 ** X_Q[0], self.z[1] / 2.0 ** X_Q[1], self.z[2] / 2.0 ** X_Q[2])


# ---------------------------------------------------------------- generated header


def render_q_section(designs) -> str:
    """The fixed-point part of edarm_gains.h: formats, structs and kJointsQ (joint order)."""
    blocks = []
    for d in designs:
        q = quantize(ControllerCoefficients.from_design(d), d.name)
        phi = "{" + ", ".join("{" + ", ".join(str(v) for v in row) + "}" for row in q.phi) + "}"

        def vec(v):
            return "{" + ", ".join(str(int(x)) for x in v) + "}"

        blocks.append(
            f"    // [{d.name}] law shift {q.law_shift}, observer row shifts {q.shift}\n"
            f"    {{ {{ {q.kp_u}, {q.kd_u}, {q.inv_b0_u}, {q.b0}, {q.drive_limit}, {q.hold_band}, {q.hold_release}, "
            f"{q.hold_friction}, {q.td_d}, {q.td_done_velocity}, {q.td_speed}LL, {q.rate}, {q.rate2}, {q.inv_rate}, "
            f"{q.hold_settle_ticks}, {q.law_shift}, {q.method},\n      {{ {phi}, {vec(q.gamma_u)}, {vec(q.lc)}, {vec(q.shift)}, {vec(q.lc_shift)},\n"
            f"        {{ {', '.join(str(v) for v in q.predict)} }} }} }},\n"
            f"      {{ {q.pd_kp}, {q.pd_kd} }} }}"
        )
    body = ",\n".join(blocks)
    return f"""\
// Fixed-point control path (firmware/core/controller_q.h; formats, rounding and saturation
// specified in tools/codegen/edarm_codegen/fixed_point.py): Qn = value * 2^n in an int32.
static const uint8_t kQPos = {POS_Q};      // r (counts), r_dot (counts/s)
static const uint8_t kQAcc = {ACC_Q};      // r_ddot, z3 (counts/s^2)
static const uint8_t kQDrive = {U_Q};    // drive: 1 << kQDrive = full supply
static const uint8_t kQX0 = {X_Q[0]}, kQX1 = {X_Q[1]}, kQX2 = {X_Q[2]};   // observer states (x0 relative to y)
static const uint8_t kQPdShift = {PD_SHIFT};
static const int32_t kQMaxDy = {MAX_DY};   // counts per tick the observer accepts
static const int32_t kQMaxPosition = {MAX_POSITION};   // |count| the formats hold (ADRC clamps beyond)
static const int32_t kQTdDonePosition = {TD_DONE_POSITION};   // tracking differentiator done within (Q32 counts)
static const int32_t kQHoldAgreement = {HOLD_AGREEMENT};   // hold latch: |u_last + z3/b0| below (Q16)
static const int32_t kQArrivedBand = {ARRIVED_BAND};   // hold latch: arrived within (Q8)
static const uint16_t kQLoadTicks = {LOAD_TICKS};   // load estimate: learnt while still <= this,
static const int32_t kQLoadSpeed = {LOAD_SPEED};   //   |z2| < this (Q8),
static const int32_t kQLoadFilter = {LOAD_GAIN};   //   filter gain (Q16); the estimate is Q24
// ZOH-current observer update in predictor form x' = A*z + B*u (fixed_point.py):
struct QPredict {{ int32_t a01, a02, g0, a12, g1; uint8_t s0, s1; }};
struct QEso {{ int32_t phi[3][3]; int32_t gamma_u[3]; int32_t lc[3]; uint8_t shift[3]; uint8_t lc_shift[3];
              QPredict predict; }};
struct QAdrc {{ int32_t kp_u, kd_u, inv_b0_u, b0, drive_limit, hold_band, hold_release;   // hold bands in Q8
               int32_t hold_friction;                 // Q16
               int32_t td_d, td_done_velocity;        // td_accel*T^2, 50 counts/s*T: Q32 counts (per tick)
               int64_t td_speed;                      // td_speed*T: Q32 counts per tick (0: unbounded)
               int32_t rate, rate2, inv_rate;         // 1/T, 1/T^2, 2^40*T
               uint16_t hold_settle_ticks; uint8_t law_shift, method; QEso eso; }};
struct QPd {{ int32_t kp, kd; }};   // Q(kQDrive - kQPos + kQPdShift)
struct QJointGains {{ QAdrc adrc; QPd pd; }};

static const QJointGains kJointsQ[kJointCount] = {{
{body}
}};
"""
