"""Design numbers the issue asks to show: β, kp/kd, discrete observer poles, ZN, settling."""

import dataclasses
import json
import math

import numpy as np
import pytest

from codegen_helpers import DEFAULT_CONFIG, run_design
from edarm_config import load_config, ziegler_nichols_pd
from edarm_codegen.design import (
    control_gains,
    design_joint,
    linear_step_metrics,
    margins,
    predicted_settling_s,
    step_metrics,
)
from edarm_codegen.discretize import (
    discretize_eso,
    eso_beta,
    expected_observer_pole,
    observer_poles,
    zoh_current_eso,
    zoh_plant,
)
from edarm_codegen.simulate import simulate_step

METHODS = ("tustin", "zoh_current")


@pytest.fixture(scope="module")
def cfg():
    return load_config(DEFAULT_CONFIG)


def joint_with(cfg, **adrc_changes):
    j = cfg.joints[0]
    return dataclasses.replace(j, adrc=dataclasses.replace(j.adrc, **adrc_changes))


def test_beta_and_control_gains_match_paper():
    assert eso_beta(150.0).tolist() == [450.0, 67500.0, 3375000.0]  # paper ch. 4.5.2
    assert control_gains(15.0) == (225.0, 30.0)  # paper ch. 5.3


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("omega_o,T", [(150.0, 1e-3), (400.0, 1e-3), (150.0, 5e-4), (60.0, 2e-3), (900.0, 1e-3)])
def test_observer_triple_pole_to_1e9(method, omega_o, T):
    eso = discretize_eso(omega_o, 50000.0, T, method)
    p = (1 - omega_o * T / 2) / (1 + omega_o * T / 2) if method == "tustin" else math.exp(-omega_o * T)
    assert expected_observer_pole(omega_o, T, method) == pytest.approx(p, abs=1e-15)
    # A triple eigenvalue is ill-conditioned numerically; its characteristic polynomial is not.
    np.testing.assert_allclose(np.poly(eso.phi), np.poly([p, p, p]), rtol=0, atol=1e-9)
    assert np.trace(eso.phi) / 3 == pytest.approx(p, abs=1e-9)
    np.testing.assert_allclose(observer_poles(eso).real, [p, p, p], rtol=0, atol=1e-9)
    assert np.all(observer_poles(eso).imag == 0)


@pytest.mark.parametrize("method", METHODS)
def test_observer_tracks_constant_position_and_input(method):
    """phi e1 + gamma_y = e1 (firmware's offset form relies on it) and the DC gain is exact."""
    b0, T = 50000.0, 1e-3
    eso = discretize_eso(150.0, b0, T, method)
    np.testing.assert_allclose(eso.phi[:, 0] + eso.gamma_y, [1.0, 0.0, 0.0], atol=1e-9)
    # Constant drive u with the position held at y: the estimated disturbance must be -b0*u.
    x = np.zeros(3)
    for _ in range(3000):
        x = eso.phi @ x + eso.gamma_u * 0.3 + eso.gamma_y * 0.0
    z = x + eso.lc * (0.0 - x[0])
    np.testing.assert_allclose(z, [0.0, 0.0, -b0 * 0.3], atol=1e-6 * b0)


def test_zoh_current_gain_matches_closed_form():
    """Lc from Ackermann equals the closed form of Miklosovic/Radke/Gao for a triple pole β = e^-ω0T."""
    w0, b0, T = 150.0, 50000.0, 1e-3
    eso = zoh_current_eso(w0, b0, T)
    beta = math.exp(-w0 * T)
    expected = [1 - beta**3, 1.5 * (1 - beta) ** 2 * (1 + beta) / T, (1 - beta) ** 3 / T**2]
    np.testing.assert_allclose(eso.lc, expected, rtol=1e-9)
    Ad, Bd = zoh_plant(b0, T)
    np.testing.assert_allclose(Bd, [b0 * T * T / 2, b0 * T, 0.0], rtol=1e-12)
    np.testing.assert_allclose(eso.gamma_u, Bd, rtol=1e-12)


@pytest.mark.parametrize(
    "ku,tu,kp,td", [(15, 12, 12, 1.5), (10, 9.6, 8, 1.2), (11.25, 7.2, 9, 0.9), (6.25, 2.4, 5, 0.3)]
)
def test_zn_reproduces_table_4_2(ku, tu, kp, td):
    assert ziegler_nichols_pd(ku, tu) == (pytest.approx(kp), pytest.approx(td))


def test_zn_cli_json():
    res = run_design("zn", "--ku", "15", "--tu", "12", "--json")
    assert res.returncode == 0, res.stderr
    assert json.loads(res.stdout) == {"kp": 12.0, "td": 1.5}
    bad = run_design("zn", "--ku", "-1", "--tu", "12")
    assert bad.returncode == 2 and "--ku" in bad.stderr


@pytest.mark.parametrize("method", METHODS)
def test_nominal_loop_settles_like_critically_damped(cfg, method):
    """Exact b0, no saturation, no hold latch, no reference shaping: 2 % settling within 10 % of
    5.83/ωc, overshoot < 1 %."""
    d = design_joint(joint_with(cfg, method=method), cfg.board.sample_period_s)
    step = 0.5 * d.b0 / d.kp  # drive stays below 0.5
    sim = simulate_step(d, step, 3 * d.predicted_settling_s, drive_limit=math.inf, hold_band_counts=0.0, td_accel=0.0)
    m = step_metrics(sim.t, sim.y, 0.0, step)
    assert max(abs(sim.u)) < 0.6
    ts = predicted_settling_s(d.omega_c)
    assert ts == pytest.approx(5.834 / d.omega_c)
    assert abs(m["settling_s"] - ts) <= 0.10 * ts, m
    assert m["overshoot_pct"] < 1.0, m
    # The linear state-space closed loop (python-control) agrees with the sample-by-sample run.
    lm = linear_step_metrics(d)
    assert lm["settling_s"] == pytest.approx(m["settling_s"], abs=2 * d.T)


@pytest.mark.parametrize("method", METHODS)
def test_saturated_step_is_slower_but_settles(cfg, method):
    """Paper ch. 5: saturation lengthens rise and settling; with whole-count feedback, friction
    and the hold latch the joint still stops within the hold band, without limit cycling."""
    d = design_joint(joint_with(cfg, method=method), cfg.board.sample_period_s)
    # A real joint stops when undriven (friction) and cannot outrun its back-EMF: full drive
    # gives ~1500 counts/s, i.e. a damping of b0/1500 per second.
    friction = lambda t, q, v: -1000.0 * np.sign(v) - d.b0 / 1500.0 * v  # noqa: E731
    sim = simulate_step(d, 1000.0, 2.0, quantize=True, disturbance=friction, stiction_cps2=1500.0)
    m = step_metrics(sim.t, sim.y, 0.0, 1000.0)
    assert np.max(np.abs(sim.u)) == pytest.approx(d.drive_limit)
    assert m["settling_s"] > d.predicted_settling_s
    assert m["overshoot_pct"] < 2.0
    tail = sim.t > 1.6
    assert np.all(np.abs(sim.y[tail] - 1000.0) < d.hold_band_counts)
    assert np.all(sim.u[tail] == sim.u[tail][0])  # the hold latch: no steady-state dither
    # Without the hold latch the same loop keeps dithering on whole-count feedback.
    dither = simulate_step(
        d, 1000.0, 2.0, quantize=True, disturbance=friction, hold_band_counts=0.0, stiction_cps2=1500.0
    )
    assert np.count_nonzero(dither.u[tail]) > 0.5 * np.count_nonzero(tail)


def test_eso_rejects_constant_load_where_pd_cannot(cfg):
    """ADRC with a constant disturbance (gravity) ends at the target; the PD baseline does not."""
    d = design_joint(cfg.joints[0], cfg.board.sample_period_s)
    load = lambda t, q, v: -4000.0  # counts/s², 8 % of full drive  # noqa: E731
    adrc = simulate_step(d, 100.0, 2.0, drive_limit=math.inf, hold_band_counts=0.0, disturbance=load)
    pd = simulate_step(d, 100.0, 2.0, drive_limit=math.inf, hold_band_counts=0.0, disturbance=load, mode="pd")
    assert abs(adrc.y[-1] - 100.0) < 0.01
    assert abs(pd.y[-1] - 100.0) > 5.0


@pytest.mark.parametrize("method", METHODS)
def test_b0_robustness_range_brackets_design(cfg, method):
    d = design_joint(joint_with(cfg, method=method), cfg.board.sample_period_s)
    lo, hi = margins(d)["b0_ratio_stable"]
    assert lo < 0.5 and hi > 2.0
    # Just outside the range the loop really is unstable (the bound is not decorative).
    from edarm_codegen.design import nominal_closed_loop, spectral_radius

    assert spectral_radius(nominal_closed_loop(d, d.b0 * hi * 1.05).A) > 1.0
    assert spectral_radius(nominal_closed_loop(d, d.b0 * lo / 1.05).A) > 1.0


def test_design_json_shape():
    res = run_design("design", DEFAULT_CONFIG, "--json")
    assert res.returncode == 0, res.stderr
    out = json.loads(res.stdout)
    assert out["Ts"] == 0.001
    assert len(out["joints"]) == 6
    j = out["joints"][0]
    for key in ("name", "method", "omega_o", "omega_c", "b0", "beta", "kp", "kd", "observer_poles", "pd"):
        assert key in j
    w0, wc = j["omega_o"], j["omega_c"]
    assert j["beta"] == pytest.approx([3 * w0, 3 * w0**2, w0**3]) and j["kp"] == wc**2 and j["kd"] == 2 * wc
    assert len(j["observer_poles"]) == 3 and all(len(p) == 2 for p in j["observer_poles"])
    expected = (1 - w0 * 5e-4) / (1 + w0 * 5e-4) if j["method"] == "tustin" else math.exp(-w0 * 1e-3)
    assert j["observer_poles"][0][0] == pytest.approx(expected, abs=1e-6)
    assert set(j["pd"]) == {"kp", "td"}
    one = run_design("design", DEFAULT_CONFIG, "--joint", "elbow", "--json")
    assert [x["name"] for x in json.loads(one.stdout)["joints"]] == ["elbow"]
    table = run_design("design", DEFAULT_CONFIG)
    assert table.returncode == 0 and f"{expected:.9f}" in table.stdout and "base" in table.stdout
    nope = run_design("design", DEFAULT_CONFIG, "--joint", "nose")
    assert nope.returncode == 2 and "nose" in nope.stderr and len(nope.stderr.strip().splitlines()) == 1


def test_paper_eq427_is_not_a_discretization():
    from edarm_codegen.paper import analyse_eq427

    a = analyse_eq427()
    assert a["paper_spectral_radius"] > 1.0  # the printed observer is unstable
    assert abs(a["paper_tracking_defect"][1]) > 10.0  # and does not track a constant position
    for fit in a["best_fit"].values():
        assert fit["max_rel_error"] > 0.5  # no T makes the coefficients match
