"""The speed bound of the reference shaping (tracking differentiator): a raw step is shaped to
|r_dot| <= td_speed and |r_ddot| <= td_accel, and lands on the target without passing it, in
the float reference law and in the fixed-point law the board runs."""

import dataclasses

import pytest

from edarm_config import load_config
from edarm_codegen import fixed_point as fp
from edarm_codegen.design import design_joint
from edarm_codegen.reference import ControllerCoefficients, ReferenceController, speed_bounded
from codegen_helpers import DEFAULT_CONFIG

START = 1000


@pytest.fixture(scope="module")
def elbow():
    cfg = load_config(DEFAULT_CONFIG)
    j = next(j for j in cfg.joints if j.name == "elbow")
    return ControllerCoefficients.from_design(design_joint(j, cfg.board.sample_period_s))


def test_the_shipped_config_bounds_every_joints_shaping():
    cfg = load_config(DEFAULT_CONFIG)
    for j in cfg.joints:
        assert 0.0 < j.adrc.td_speed_cps, j.name


def _float_profile(c, step, float32):
    """Shaped reference (position, speed) per tick, the measurement held at the start (the
    shaping is open loop until it ends)."""
    ctl = ReferenceController(c, float32=float32, offset_form=True)
    ctl.enable_adrc(START)
    target = START + step
    out = []
    for _ in range(5000):
        ctl.compute(target, START)
        out.append((ctl.td_whole + ctl.td_frac, ctl.td_x2))
        ctl.commit(0.0, START)
        if ctl.td_done:
            return target, out
    raise AssertionError("the shaping never ended")


def _q_profile(c, step):
    ctl = fp.QController(fp.quantize(c))
    ctl.select("adrc", START << fp.POS_Q, START)
    target = (START + step) << fp.POS_Q
    out = []
    for _ in range(5000):
        ctl.compute(target, START)
        out.append(
            (ctl.td_target / 2.0**fp.POS_Q + ctl.td_x1 / 2.0**fp.TD_Q, ctl.td_v / 2.0**fp.TD_Q / c.sample_period_s)
        )
        ctl.commit(0, START)
        if ctl.td_done:
            return START + step, out
    raise AssertionError("the shaping never ended")


PROFILES = {
    "float64": lambda c, s: _float_profile(c, s, False),
    "float32": lambda c, s: _float_profile(c, s, True),
    "fixed_point": _q_profile,
}


@pytest.mark.parametrize("form", sorted(PROFILES))
@pytest.mark.parametrize("step", [-2700, -270, 270, 900, 2700])
def test_large_steps_cruise_at_the_bound_and_land_without_overshoot(elbow, form, step):
    target, prof = PROFILES[form](elbow, step)
    vmax = elbow.td_speed
    speeds = [abs(v) for _, v in prof]
    assert max(speeds) <= vmax * (1 + 1e-6) + 1e-6
    assert max(speeds) > 0.999 * vmax  # these steps are long enough to reach it
    sign = 1 if step > 0 else -1
    assert max(sign * (p - target) for p, _ in prof) <= 1e-6  # never past the target
    assert prof[-1][0] == pytest.approx(target, abs=0.06)
    # the time-optimal trapezoid (cruise at vmax, |a| <= td_accel) takes |step|/vmax + vmax/a
    t_opt = abs(step) / vmax + vmax / elbow.td_accel
    assert len(prof) * elbow.sample_period_s <= t_opt + 0.02


@pytest.mark.parametrize("form", sorted(PROFILES))
def test_short_steps_are_not_slowed_by_the_bound(elbow, form):
    """Below the speed the bound cuts (a triangle peaking under td_speed) the profile is fhan's."""
    step = 50
    assert (elbow.td_accel * step) ** 0.5 < elbow.td_speed
    _, bounded = PROFILES[form](elbow, step)
    _, free = PROFILES[form](dataclasses.replace(elbow, td_speed=0.0), step)
    assert bounded == free


def test_without_a_bound_fhan_alone_overshoots_the_speed(elbow):
    _, prof = _float_profile(dataclasses.replace(elbow, td_speed=0.0), 2700, False)
    assert max(abs(v) for _, v in prof) > 1.5 * elbow.td_speed


def test_only_speeding_up_is_cut():
    T = 0.001
    assert speed_bounded(20000.0, 1000.0, 1010.0, T) == pytest.approx(10000.0)  # to the bound
    assert speed_bounded(20000.0, 1010.0, 1010.0, T) == 0.0  # cruise
    assert speed_bounded(20000.0, 1200.0, 1010.0, T) == 0.0  # above: no more
    assert speed_bounded(-20000.0, 1200.0, 1010.0, T) == -20000.0  # braking: never cut
    assert speed_bounded(-20000.0, -1000.0, 1010.0, T) == pytest.approx(-10000.0)
    assert speed_bounded(5000.0, 0.0, 0.0, T) == 5000.0  # 0: no bound
    assert fp.speed_bounded_q(7, 10, 12) == 2 and fp.speed_bounded_q(7, 12, 12) == 0
    assert fp.speed_bounded_q(-7, 12, 12) == -7 and fp.speed_bounded_q(-7, -10, 12) == -2
    assert fp.speed_bounded_q(7, 10, 0) == 7
