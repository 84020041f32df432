"""The hold latch's load estimate takes the back-EMF off (docs/design.md, "Load estimate"), in
the float reference law and in the fixed-point law the board runs, and the fixed-point term
cannot overflow."""

import dataclasses

import pytest

from edarm_config import load_config
from edarm_codegen import fixed_point as fp
from edarm_codegen.design import design_joint
from edarm_codegen.reference import ControllerCoefficients
from codegen_helpers import DEFAULT_CONFIG


@pytest.fixture(scope="module", params=["base", "elbow"])
def coeffs(request):
    cfg = load_config(DEFAULT_CONFIG)
    j = next(j for j in cfg.joints if j.name == request.param)
    return ControllerCoefficients.from_design(design_joint(j, cfg.board.sample_period_s))


def _q_one_sample(q: fp.QController, z1_cps: float, z2_drive: float) -> float:
    """One learning step of the fixed-point law from load 0 with the observer forced to
    (z1 = speed, z2 = -b0*drive): the filtered sample, in drive units."""
    g = q.g
    q.select("adrc", 0, 0)
    q.load, q.still, q.y_prev, q.motion_sign = 0, 0, -1, 1  # the count just changed, moving up
    q.x = [0, int(z1_cps * 2 ** fp.X_Q[1]), int(-z2_drive * g.b0 * 2 ** fp.X_Q[2])]
    q.compute(0, 0)
    return q.load / 2.0**fp.LOAD_Q / (fp.LOAD_GAIN / 2.0**16)


@pytest.mark.parametrize("speed", [0.0, 100.0, 250.0])
def test_fixed_point_sample_is_drive_less_friction_less_back_emf(coeffs, speed):
    q = fp.QController(fp.quantize(coeffs))
    drive = 0.4
    got = _q_one_sample(q, speed, drive)
    want = drive - coeffs.hold_friction_drive - speed / coeffs.td_speed
    assert got == pytest.approx(want, abs=2e-3)


def test_without_a_speed_bound_there_is_no_back_emf_term(coeffs):
    q = fp.QController(fp.quantize(dataclasses.replace(coeffs, td_speed=0.0)))
    assert q.inv_speed == 0
    assert _q_one_sample(q, 250.0, 0.4) == pytest.approx(0.4 - coeffs.hold_friction_drive, abs=2e-3)


def test_the_back_emf_product_stays_an_int32():
    """z1 * inv_speed with |z1| < LOAD_SPEED: a td_speed that would overflow it is refused."""
    cfg = load_config(DEFAULT_CONFIG)
    c = ControllerCoefficients.from_design(design_joint(cfg.joints[0], cfg.board.sample_period_s))
    with pytest.raises(fp.QuantizationError, match="td_speed"):
        fp.quantize(dataclasses.replace(c, td_speed=30.0))
    q = fp.QController(fp.quantize(dataclasses.replace(c, td_speed=40.0)))
    assert fp.LOAD_SPEED * q.inv_speed < 2**31
