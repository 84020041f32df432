"""Python reference of the firmware's discrete joint controller (docs/design.md#the-control-law-the-firmware-runs), sample by sample.

This is the test oracle the C++ controller is checked against (tests/golden/controller_run.csv).
It is written with plain Python floats and explicit loops, in the same operation order as the
C++ code is expected to use, so it is bit-for-bit deterministic on every machine.
`float32=True` rounds every intermediate to float32, which approximates the firmware's
arithmetic and lets the golden generator check that its comparison tolerance is enough.

Per tick:
  ADRC  1. z = x + lc*(y - x1)
        1b. reference shaping: if r_dot = r_ddot = 0 (a hold or a raw step) and td_accel > 0,
           Han's tracking differentiator, until done: x1 = position - r (r = its target; a new
           target restarts it from where it is; so does a joint stuck off the target: done, the
           count unchanged >= settle ticks and |r - y| > release (holding) or >= hold_band (not)
           restart it from (y, 0)); a = fhan(x1, x2, td_accel, T); use (r + x1, x2, a) as the
           reference; then position += T*x2, x2 += T*a; done (position = r, x2 = 0 exactly)
           once |x1| < 0.05 and |x2| < 50.
           The position is kept as whole counts + a fraction in [0, 1) (float32 precision).
           Otherwise shaping restarts at (r, r_dot): the profile is used as given.
        2. law = (kp*(r_shaped - z1) + kd*(r_dot - z2) + (r_ddot - z3)) * inv_b0
           (r_dot, r_ddot: from a profile or queue, or the shaped ones)
        3. load estimate (still = ticks the measurement y has not changed, 0 when it changes;
           counted before step 1b): if still <= 2 and |z2| < 300 counts/s,
           load += 0.03*((-z3*inv_b0 - motion_sign*hold_friction_drive - z2/td_speed) - load)
           (motion_sign = sign of the last change of y, 0 before any; z2/td_speed: the back-EMF's
           share, 0 when td_speed = 0).
           hold latch. Resting = r_dot = r_ddot = 0 and the shaping done.
           Release if holding and (not resting or r != r_hold or |r - y| > release).
           Engage if not holding, |r - y| < hold_band and either arrived (r_dot = r_ddot = 0,
           r = the shaping's target and |r - y| < 0.5: the count is on the reference, even while
           the shaping runs) or resting, still >= settle and |u_last + z3*inv_b0| < 0.05:
           r_hold = r, u_hold = clamp(load); the shaping, if not done, ends on r (done).
           Without shaping (td_accel = 0) a resting reference counts as shaped.
           u = clamp(u_hold + (kp*(r - y) - kd*v)*inv_b0) while holding, else clamp(law);
           v = z2, or 0 when z2 points against motion_sign (the hold's D term only brakes)
           (the board may override u; pass the applied value)
        4. x = phi*x + gamma_u*u_applied + gamma_y*y
  PD    e = r - y; u0 = kp*e + kd_discrete*(e - e_prev); e_prev = e; u = clamp(u0)
  Off   u = 0; the observer is not updated outside ADRC.
  Bumpless ADRC enable / observer reset: x = [y, 0, -b0*u_last] (u_last = last applied drive),
  load = u_last;
  the hold latch is released and its still-counter restarts. Enabling ADRC also starts the
  shaping at the measurement: target r, position y, velocity 0 (an observer reset leaves it).
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass

OFF, ADRC, PD = "off", "adrc", "pd"

# Reference shaping ends within this of the target, this slow (fhan's last ticks).
SHAPING_DONE_COUNTS = 0.05
SHAPING_DONE_CPS = 50.0
# The hold latch engages at rest off the reference only once |u_applied + z3/b0| < this.
HOLD_AGREEMENT_DRIVE = 0.05
# Load estimate: learnt while the count changed within LOAD_TICKS ticks and |z2| < LOAD_SPEED_CPS,
# first order with gain LOAD_FILTER (float32 0.03 in the firmware).
LOAD_TICKS = 2
LOAD_SPEED_CPS = 300.0
LOAD_FILTER = 0.03

# Comparison tolerances for float32 firmware vs this float64 reference (open loop replay).
U_ABS_TOL = 1e-4
U_REL_TOL = 1e-4
STATE_REL_TOL = 1e-4


def state_tolerance(coeffs: ControllerCoefficients, z_ref) -> tuple:
    """|dz_i| allowed: 1e-4 relative, plus an absolute floor equal to U_ABS_TOL of drive mapped
    back through the control law u = (kp*(r - z1) - kd*z2 - z3)/b0, i.e. b0*U_ABS_TOL/(kp, kd, 1).
    (A pure relative bound is meaningless for z2 and z3, which cross zero; and an error of
    b0*du in z3 is what a du bias in the logged drive alone produces.)"""
    floor = coeffs.b0 * U_ABS_TOL
    return (
        STATE_REL_TOL * abs(z_ref[0]) + floor / coeffs.kp,
        STATE_REL_TOL * abs(z_ref[1]) + floor / coeffs.kd,
        STATE_REL_TOL * abs(z_ref[2]) + floor,
    )


def _f32(v: float) -> float:
    return struct.unpack("f", struct.pack("f", v))[0]


def _sign(v: float) -> float:
    return 1.0 if v > 0.0 else (-1.0 if v < 0.0 else 0.0)


def fhan(x1: float, x2: float, r: float, h: float, R=None) -> float:
    """Han's time-optimal discrete acceleration (|a| <= r) bringing (x1, x2) to rest at 0
    ("From PID to active disturbance rejection control", J. Han, 2009, eq. 17), in the
    firmware's operation order; R rounds every intermediate (float32 mode) or not."""
    R = R or _ident
    d = R(R(r * h) * h)
    a0 = R(h * x2)
    y = R(x1 + a0)
    a1 = R(math.sqrt(R(d * R(d + R(8.0 * abs(y))))))
    a2 = R(a0 + R(R(_sign(y) * R(a1 - d)) * 0.5))
    sy = R(R(_sign(R(y + d)) - _sign(R(y - d))) * 0.5)
    a = R(R(R(R(a0 + y) - a2) * sy) + a2)
    sa = R(R(_sign(R(a + d)) - _sign(R(a - d))) * 0.5)
    return R(R(R(-r * R(R(a / d) - _sign(a))) * sa) - R(r * _sign(a)))


def speed_bounded(a: float, x2: float, vmax: float, h: float, R=None) -> float:
    """The shaping's acceleration a, cut so that the speed after this tick, x2 + h*a, stays
    within +-vmax (vmax = 0: no bound). Only a speeding up is cut (fhan's braking never is), so
    the shaped move cruises at vmax and still brakes onto the target time-optimally. Same
    operations as the firmware's speedBounded."""
    R = R or _ident
    if vmax > 0.0:
        if a > 0.0 and R(x2 + R(h * a)) > vmax:
            return 0.0 if x2 >= vmax else R(R(vmax - x2) / h)
        if a < 0.0 and R(x2 + R(h * a)) < -vmax:
            return 0.0 if x2 <= -vmax else R(R(-vmax - x2) / h)
    return a


def _ident(v: float) -> float:
    return v


@dataclass(frozen=True)
class ControllerCoefficients:
    """Exactly what the firmware's AdrcGains + PdGains hold for one joint."""

    method: int  # 0 Tustin, 1 ZOH-current
    kp: float
    kd: float
    b0: float
    inv_b0: float
    hold_band_counts: float
    hold_release_counts: float
    hold_settle_ticks: int
    hold_friction_drive: float
    td_accel: float
    sample_period_s: float
    drive_limit: float
    pd_kp: float
    pd_kd_discrete: float
    phi: tuple  # 3 rows of 3
    gamma_u: tuple
    gamma_y: tuple
    lc: tuple
    td_speed: float = 0.0  # |shaped r_dot| <= this (0: no bound)

    FIELDS = (
        "method",
        "kp",
        "kd",
        "b0",
        "inv_b0",
        "hold_band_counts",
        "hold_release_counts",
        "hold_settle_ticks",
        "hold_friction_drive",
        "td_accel",
        "sample_period_s",
        "drive_limit",
        "pd_kp",
        "pd_kd_discrete",
    )
    N_NUMBERS = len(FIELDS) + 19

    @classmethod
    def from_design(cls, d) -> ControllerCoefficients:
        """From a design.JointDesign."""
        e = d.eso
        return cls(
            method=d.method_code,
            kp=float(d.kp),
            kd=float(d.kd),
            b0=float(d.b0),
            inv_b0=float(d.inv_b0),
            hold_band_counts=float(d.hold_band_counts),
            hold_release_counts=float(d.hold_release_counts),
            hold_settle_ticks=int(d.hold_settle_ticks),
            hold_friction_drive=float(d.hold_friction_drive),
            td_accel=float(d.td_accel),
            sample_period_s=float(d.T),
            drive_limit=float(d.drive_limit),
            pd_kp=float(d.pd_kp),
            pd_kd_discrete=float(d.pd_kd_discrete),
            phi=tuple(tuple(float(v) for v in row) for row in e.phi),
            gamma_u=tuple(float(v) for v in e.gamma_u),
            gamma_y=tuple(float(v) for v in e.gamma_y),
            lc=tuple(float(v) for v in e.lc),
            td_speed=float(d.td_speed),
        )

    def numbers(self) -> list[float]:
        """Gains-file order (after the joint column): method kp kd b0 inv_b0 hold_band_counts
        hold_release_counts hold_settle_ticks hold_friction_drive td_accel sample_period_s drive_limit pd_kp
        pd_kd_discrete phi00..phi22 gu0..2 gy0..2 lc0..2 td_speed."""
        out = [float(getattr(self, f)) for f in self.FIELDS]
        for row in self.phi:
            out.extend(row)
        out.extend(self.gamma_u)
        out.extend(self.gamma_y)
        out.extend(self.lc)
        out.append(float(self.td_speed))
        return out

    @classmethod
    def from_numbers(cls, nums) -> ControllerCoefficients:
        nums = [float(v) for v in nums]
        n = cls.N_NUMBERS
        if len(nums) != n:
            raise ValueError(f"expected {n} numbers after the joint index, got {len(nums)}")
        if nums[0] not in (0.0, 1.0):
            raise ValueError(f"method must be 0 or 1, got {nums[0]:g}")
        nf = len(cls.FIELDS)
        head = dict(zip(cls.FIELDS, nums[:nf]))
        head["method"] = int(head["method"])
        if head["hold_settle_ticks"] != int(head["hold_settle_ticks"]) or head["hold_settle_ticks"] < 1:
            raise ValueError(f"hold_settle_ticks must be a whole number >= 1, got {head['hold_settle_ticks']:g}")
        head["hold_settle_ticks"] = int(head["hold_settle_ticks"])
        r = nums[nf:]
        return cls(
            phi=(tuple(r[0:3]), tuple(r[3:6]), tuple(r[6:9])),
            gamma_u=tuple(r[9:12]),
            gamma_y=tuple(r[12:15]),
            lc=tuple(r[15:18]),
            td_speed=r[18],
            **head,
        )

    def rounded_to_float32(self) -> ControllerCoefficients:
        """What the firmware actually holds: every coefficient rounded to float32."""
        nums = self.numbers()
        keep = {0, self.FIELDS.index("hold_settle_ticks")}  # integers in the firmware
        return ControllerCoefficients.from_numbers([v if i in keep else _f32(v) for i, v in enumerate(nums)])


class ReferenceController:
    """One joint's controller state machine. Call an event method (if any), then tick()."""

    def __init__(self, coeffs: ControllerCoefficients, float32: bool = False, offset_form: bool = False):
        self.c = coeffs.rounded_to_float32() if float32 else coeffs
        self.offset_form = offset_form
        self._r = _f32 if float32 else _ident
        self.mode = OFF
        self.x = [0.0, 0.0, 0.0]
        self.z = [0.0, 0.0, 0.0]
        self.e_prev = 0.0
        self.u_last = 0.0
        self.y_base = 0.0  # offset form only: the measurement x[0] is relative to
        self.holding = False  # hold latch
        self.u_hold = 0.0
        self.r_hold = 0.0
        self.still = 0
        self.y_prev = 0.0
        self.td_target = 0.0  # reference shaping (tracking differentiator): target, position
        self.td_whole = 0.0  # as whole counts + a fraction in [0, 1), velocity, done
        self.td_frac = 0.0
        self.td_x2 = 0.0
        self.td_done = True
        self.motion_sign = 0.0  # direction of the last change of the count
        self.load = 0.0  # load estimate: the drive that holds the joint
        # back-EMF: the drive full speed takes, per count/s (1/no-load speed; 0 without a speed bound)
        self.inv_speed = self._r(1.0 / self.c.td_speed) if self.c.td_speed > 0.0 else 0.0

    # ---------------------------------------------------------------- mode changes
    def enable_adrc(self, y: float, r: float | None = None) -> None:
        """Bumpless switch into ADRC (Herbst): observer starts at [y, 0, -b0*u_last]; the
        reference shaping starts at the measurement (r: the reference, default y)."""
        R = self._r
        self.mode = ADRC
        self.reset_observer(y)
        r = float(y) if r is None else R(float(r))
        self._start_shaping(r, float(y), 0.0)

    def _start_shaping(self, target: float, position: float, velocity: float) -> None:
        R = self._r
        self.td_target = target
        self.td_whole = float(math.floor(position))
        self.td_frac = R(position - self.td_whole)
        self.td_x2 = velocity
        self.td_done = False

    def _release_hold(self, y: float) -> None:
        self.holding = False
        self.still = 0
        self.y_prev = float(y)

    def reset_observer(self, y: float) -> None:
        self._release_hold(y)
        R = self._r
        x3 = R(-R(self.c.b0 * self.u_last))
        self.load = self.u_last
        if self.offset_form:
            self.y_base = float(y)
            self.x = [0.0, 0.0, x3]
        else:
            self.x = [R(float(y)), 0.0, x3]

    def enable_pd(self, r: float, y: float) -> None:
        """Switch into PD with e_prev = r - y, so the derivative term does not kick."""
        self.mode = PD
        self._release_hold(y)
        self.e_prev = self._r(float(r) - float(y))

    def set_off(self) -> None:
        self.mode = OFF
        self.holding = False
        self.still = 0

    def event(self, name: str, r: float, y: float) -> None:
        if name == "adrc":
            self.enable_adrc(y, r)
        elif name == "reset":
            self.reset_observer(y)
        elif name == "pd":
            self.enable_pd(r, y)
        elif name == "off":
            self.set_off()
        elif name != "none":
            raise ValueError(f"unknown event {name!r}")

    # ---------------------------------------------------------------- per tick
    def compute(self, r: float, y: float, r_dot: float = 0.0, r_ddot: float = 0.0) -> float:
        """Steps 1-3 (ADRC) or the PD law: the saturated drive to apply this tick."""
        R, c = self._r, self.c
        r, y, r_dot, r_ddot = R(float(r)), float(y), R(float(r_dot)), R(float(r_ddot))
        lim = c.drive_limit

        def clamp(v):
            return min(max(v, -lim), lim)

        if self.mode == ADRC:
            x = self.x
            if self.offset_form:  # x[0] is stored relative to y_base (see commit)
                innov = R(R(y - self.y_base) - x[0])
                z0_rel = R(x[0] + R(c.lc[0] * innov))
                r_minus_z0 = R(R(r - self.y_base) - z0_rel)
                z = [R(self.y_base + z0_rel)] + [R(x[i] + R(c.lc[i] * innov)) for i in (1, 2)]
            else:
                innov = R(y - x[0])
                z = [R(x[i] + R(c.lc[i] * innov)) for i in range(3)]
                r_minus_z0 = R(r - z[0])
            self.z = z
            abs_err = abs(R(r - y))
            if y == self.y_prev:
                self.still = min(self.still + 1, 0xFFFF)
            else:
                self.still = 0
                self.motion_sign = 1.0 if y > self.y_prev else -1.0
            self.y_prev = y
            if self.still <= LOAD_TICKS and abs(z[1]) < LOAD_SPEED_CPS:
                sample = R(
                    R(R(-z[2] * c.inv_b0) - R(self.motion_sign * c.hold_friction_drive)) - R(z[1] * self.inv_speed)
                )
                self.load = R(self.load + R(R(LOAD_FILTER) * R(sample - self.load)))
            shift, rv, ra = 0.0, r_dot, r_ddot
            if r_dot == 0.0 and r_ddot == 0.0 and c.td_accel > 0.0:
                if r != self.td_target:
                    self.td_target, self.td_done = r, False
                stuck_off = self.still >= c.hold_settle_ticks and (
                    abs_err > c.hold_release_counts if self.holding else abs_err >= c.hold_band_counts
                )
                if self.td_done and stuck_off:
                    self._start_shaping(r, y, 0.0)
                if not self.td_done:
                    T = c.sample_period_s
                    x1 = R(R(self.td_whole - self.td_target) + self.td_frac)
                    a = speed_bounded(fhan(x1, self.td_x2, c.td_accel, T, R), self.td_x2, c.td_speed, T, R)
                    shift, rv, ra = x1, self.td_x2, a
                    self.td_frac = R(self.td_frac + R(T * self.td_x2))
                    self.td_x2 = R(self.td_x2 + R(T * a))
                    whole = float(math.floor(self.td_frac))
                    self.td_whole = R(self.td_whole + whole)
                    self.td_frac = R(self.td_frac - whole)
                    left = R(R(self.td_whole - self.td_target) + self.td_frac)
                    if abs(left) < SHAPING_DONE_COUNTS and abs(self.td_x2) < SHAPING_DONE_CPS:
                        self._start_shaping(self.td_target, self.td_target, 0.0)  # on the target, at rest
                        self.td_done = True
            else:
                self._start_shaping(r, r, r_dot)
                if r_dot == 0.0 and r_ddot == 0.0:
                    self.td_done = True  # no shaping configured
            law = R(R(R(R(c.kp * R(r_minus_z0 + shift)) + R(c.kd * R(rv - z[1]))) + R(ra - z[2])) * c.inv_b0)
            resting_input = r_dot == 0.0 and r_ddot == 0.0
            resting = resting_input and self.td_done
            if self.holding and (not resting or r != self.r_hold or abs_err > c.hold_release_counts):
                self.holding = False
            disagreement = R(self.u_last + R(z[2] * c.inv_b0))
            arrived = resting_input and r == self.td_target and abs_err < 0.5
            if (
                not self.holding
                and abs_err < c.hold_band_counts
                and (
                    arrived
                    or (resting and self.still >= c.hold_settle_ticks and abs(disagreement) < HOLD_AGREEMENT_DRIVE)
                )
            ):
                self.holding = True
                self.r_hold = r
                self.u_hold = clamp(self.load)
                if not self.td_done:
                    self._start_shaping(r, r, 0.0)
                    self.td_done = True
            if self.holding:
                v = 0.0 if z[1] * self.motion_sign < 0.0 else z[1]  # braking only (controller.cpp)
                return clamp(R(self.u_hold + R(R(R(c.kp * R(r - y)) - R(c.kd * v)) * c.inv_b0)))
            return clamp(law)
        elif self.mode == PD:
            e = R(r - y)
            u0 = R(R(c.pd_kp * e) + R(c.pd_kd_discrete * R(e - self.e_prev)))
            self.e_prev = e
            self.z = [0.0, 0.0, 0.0]
        else:
            self.z = [0.0, 0.0, 0.0]
            return 0.0
        return clamp(u0)

    def commit(self, u_applied: float, y: float) -> None:
        """Step 4: advance the observer with the drive the board really applied."""
        R, c = self._r, self.c
        u = R(float(u_applied)) if self.mode != OFF else 0.0
        if self.mode == ADRC:
            x, y = self.x, float(y)
            if self.offset_form:
                # The same update written about the measurement. phi*e1 + gamma_y = e1 for
                # both methods (a constant position is tracked exactly), so
                #   x' = y*e1 + phi*(x - y*e1) + gamma_u*u,
                # and x1 is kept relative to y. In float32 this avoids cancelling two ~1e7
                # products (phi20*x1 vs gamma_y2*y) and storing x1 ~ 1e4 with a 1e-3 ulp.
                d = [R(x[0] - R(y - self.y_base)), x[1], x[2]]
                gy_used = (0.0, 0.0, 0.0)
                self.y_base = y
            else:
                d = x
                gy_used = c.gamma_y
            nxt = []
            for i in range(3):  # summation order: phi row, then gamma_u, then gamma_y
                acc = R(c.phi[i][0] * d[0])
                acc = R(acc + R(c.phi[i][1] * d[1]))
                acc = R(acc + R(c.phi[i][2] * d[2]))
                acc = R(acc + R(c.gamma_u[i] * u))
                acc = R(acc + R(gy_used[i] * y))
                nxt.append(acc)
            self.x = nxt
        self.u_last = u

    def observer_state(self) -> list:
        """The observer state x in absolute counts (whatever the internal form)."""
        if self.offset_form:
            return [self.y_base + self.x[0], self.x[1], self.x[2]]
        return list(self.x)

    def tick(self, r: float, y: float, r_dot: float = 0.0, r_ddot: float = 0.0) -> float:
        u = self.compute(r, y, r_dot, r_ddot)
        self.commit(u, y)
        return u
