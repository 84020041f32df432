"""Reference controller semantics (the control law of docs/design.md), one rule per test."""

import pytest

from edarm_config import load_config
from edarm_codegen.design import design_joint
from edarm_codegen.reference import ADRC, LOAD_FILTER, OFF, PD, ControllerCoefficients, ReferenceController
from codegen_helpers import DEFAULT_CONFIG


@pytest.fixture(scope="module")
def coeffs():
    cfg = load_config(DEFAULT_CONFIG)
    return ControllerCoefficients.from_design(design_joint(cfg.joints[0], cfg.board.sample_period_s))


@pytest.mark.parametrize("offset_form", [False, True])
def test_bumpless_enable_from_last_applied_drive(coeffs, offset_form):
    c = ReferenceController(coeffs, offset_form=offset_form)
    c.enable_pd(100.0, 0.0)
    u_pd = c.tick(100.0, 0.0)  # saturates: 0.008*100 + 0.12*0 = 0.8
    assert u_pd == pytest.approx(0.8)
    c.enable_adrc(0.0)
    assert c.observer_state() == pytest.approx([0.0, 0.0, -coeffs.b0 * 0.8])
    u = c.compute(100.0, 0.0)
    # u = (kp*(r - y) + b0*u_last)/b0: the previous drive carries over, plus the law's share.
    assert u == pytest.approx(min(1.0, coeffs.kp * 100.0 / coeffs.b0 + 0.8))


def test_pd_switch_has_no_derivative_kick(coeffs):
    c = ReferenceController(coeffs)
    c.enable_pd(50.0, 10.0)
    assert c.tick(50.0, 10.0) == pytest.approx(coeffs.pd_kp * 40.0)
    assert c.tick(50.0, 12.0) == pytest.approx(coeffs.pd_kp * 38.0 + coeffs.pd_kd_discrete * -2.0)


def test_off_coasts_and_freezes_observer(coeffs):
    c = ReferenceController(coeffs)
    c.enable_adrc(5.0)
    c.tick(500.0, 5.0)
    x = c.observer_state()
    c.set_off()
    assert c.tick(900.0, 7.0) == 0.0 and c.observer_state() == x and c.u_last == 0.0
    c.enable_adrc(7.0)
    assert c.observer_state() == [7.0, 0.0, 0.0]  # re-enable after off: u_last = 0


def test_hold_latch_engages_at_rest_and_keeps_the_load(coeffs):
    c = ReferenceController(coeffs)
    c.u_last = 0.3  # a load held with 0.3 drive ...
    c.enable_adrc(0.0, 0.0)  # ... bumpless: z3 = -b0*0.3, at the target
    us = []
    for _ in range(coeffs.hold_settle_ticks + 5):
        us.append(c.compute(0.0, 0.0))  # at rest on the target, the count never changes
        c.commit(us[-1], 0.0)
    assert c.holding and us[-1] == us[-2] == c.u_hold
    assert 0.25 < c.u_hold < 0.35  # the load estimate (0.3), not 0 as a dead band gives
    assert c.compute(1.0, 0.0) != c.u_hold and not c.holding  # new target: released
    c.commit(c.u_last, 0.0)


def _latched_at(coeffs, y, load):
    """A controller holding at y with the load estimate `load` (bumpless enable from it)."""
    c = ReferenceController(coeffs)
    c.u_last = load
    c.enable_adrc(y, y)
    c.commit(c.compute(y, y), y)  # the count is on the reference: latched at once
    assert c.holding and c.u_hold == pytest.approx(load)
    return c


def test_hold_latch_engages_the_tick_the_count_arrives_even_while_shaping(coeffs):
    c = _latched_at(coeffs, 0.0, 0.0)
    ys = [0.0] * 3 + [1.0] * 4 + [2.0] * 4 + [3.0] * 4 + [4.0] * 4  # ahead of the shaped reference
    for y in ys:
        c.commit(c.compute(5.0, y), y)
        assert not c.holding and not c.td_done
    u = c.compute(5.0, 5.0)  # arrives: latched this tick, shaping ends on r
    assert c.holding and c.td_done and c.r_hold == 5.0
    # latched: the load estimate plus PD on the error (0 here) and the observer's speed (brakes)
    assert u == pytest.approx(max(-1.0, c.u_hold - coeffs.kd * c.z[1] * coeffs.inv_b0))
    assert c.z[1] > 0 and u < c.u_hold  # moving up: the D term brakes
    c.commit(u, 5.0)


def test_hold_latch_releases_a_count_off_to_the_full_law(coeffs):
    c = _latched_at(coeffs, 0.0, 0.2)
    c.commit(c.compute(0.0, 0.0), 0.0)
    assert c.holding
    c.compute(0.0, -1.0)  # pushed a count off: the law takes over
    assert not c.holding


def test_load_estimate_is_learnt_while_moving_not_at_rest(coeffs):
    c = _latched_at(coeffs, 0.0, 0.2)
    for _ in range(3):
        c.commit(c.compute(0.0, 0.0), 0.0)
    before = c.load
    for _ in range(50):  # at rest under stiction z3 mirrors the drive:
        c.commit(0.5, 0.0)  # nothing to learn, whatever is applied
        c.compute(0.0, 0.0)
    assert c.load == before and abs(before - 0.2) < 0.01
    c.compute(0.0, 1.0)  # the count changed, slowly: one filter step
    # -z3/b0 less the kinetic friction along the motion and the back-EMF (z2 / no-load speed)
    assert coeffs.td_speed > 0 and c.z[1] != 0.0
    sample = -c.z[2] * coeffs.inv_b0 - 1.0 * coeffs.hold_friction_drive - c.z[1] / coeffs.td_speed
    assert c.load == pytest.approx(before + LOAD_FILTER * (sample - before))


def test_latched_d_term_only_brakes(coeffs):
    """While latched, an observer speed against the last motion (inside the count the observer
    sees no edge and z2 swings back) gives no D term; along the motion it brakes."""
    c = _latched_at(coeffs, 0.0, 0.1)
    for y in (1.0, 1.0, 2.0, 2.0, 3.0):  # arrive at 3 moving up
        c.commit(c.compute(3.0, y), y)
    assert c.holding and c.motion_sign == 1.0
    x = list(c.x)
    c.x = [3.0, -20.0, x[2]]  # on the count, the observer's speed rung back to -20 counts/s
    u = c.compute(3.0, 3.0)
    assert c.z[1] == pytest.approx(-20.0) and c.holding
    assert u == pytest.approx(c.u_hold)  # -kd*z2 would push the joint on: cut
    c.x = [3.0, 20.0, x[2]]  # along the motion: the D term brakes
    u = c.compute(3.0, 3.0)
    assert u == pytest.approx(c.u_hold - coeffs.kd * 20.0 * coeffs.inv_b0)


def test_hold_latch_never_engages_on_a_moving_reference(coeffs):
    c = ReferenceController(coeffs)
    c.enable_adrc(0.0)
    for _ in range(100):
        c.commit(c.compute(0.0, 0.0, r_dot=5.0), 0.0)
        assert not c.holding


def test_saturation_is_what_the_observer_sees(coeffs):
    a, b = ReferenceController(coeffs), ReferenceController(coeffs)
    for c in (a, b):
        c.enable_adrc(0.0)
    u = a.compute(5000.0, 0.0, r_dot=1.0)  # a profile far ahead: saturates
    assert u == coeffs.drive_limit
    a.commit(u, 0.0)
    b.compute(5000.0, 0.0, r_dot=1.0)
    b.commit(0.25, 0.0)  # the supervisor limited the drive
    assert a.observer_state() != b.observer_state() and b.u_last == 0.25


def test_modes_and_events(coeffs):
    c = ReferenceController(coeffs)
    assert c.mode == OFF
    for ev, mode in (("adrc", ADRC), ("reset", ADRC), ("pd", PD), ("none", PD), ("off", OFF)):
        c.event(ev, 0.0, 0.0)
        assert c.mode == mode
    with pytest.raises(ValueError):
        c.event("bogus", 0.0, 0.0)
