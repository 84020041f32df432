"""The robustness bench behind `edarm demo --robustness` and `make bench-control`: the plant
variants are what they say, the figures judge what they claim, and one variant runs end to end."""

import pytest

from edarm import control_bench as cb


def test_variant_params_scale_what_they_name():
    base = (
        "rotor_inertia_kg_m2 = 1.0e-5\ncoulomb_nm = 0.008\nstiction_nm = 0.012\npayload_kg = 0.0\njoint_inertia = 0.2\n"
    )
    heavy = cb.plant_text(cb.variant_by_name("inertia x1.5"), base)
    assert "rotor_inertia_kg_m2 = 1.5e-05" in heavy and "joint_inertia = 0.3" in heavy and "coulomb_nm = 0.008" in heavy
    sticky = cb.plant_text(cb.variant_by_name("friction x2"), base)
    assert (
        "coulomb_nm = 0.016" in sticky and "stiction_nm = 0.024" in sticky and "rotor_inertia_kg_m2 = 1.0e-5" in sticky
    )
    assert "payload_kg = 1" in cb.plant_text(cb.variant_by_name("payload 1 kg"), base)
    # design b0 twice the plant's = the plant's inertia doubled
    assert "rotor_inertia_kg_m2 = 2e-05" in cb.plant_text(cb.variant_by_name("b0 design x2"), base)
    assert cb.variant_by_name("supply -20%").url_faults(24.0) == ["supply_sag,v=19.2"]
    with pytest.raises(KeyError):
        cb.variant_by_name("nope")


def test_backlash_variant_reaches_the_emulated_plant():
    v = cb.variant_by_name("backlash")
    assert v.url_options() == ["backlash_counts=8"] and cb.variant_by_name("nominal").url_options() == []
    bench = cb.Bench()
    try:
        with bench.arm(v) as arm:
            plant = cb.emulator(arm).plant
            play = [plant.joint_params(n).backlash for n in cb.JOINTS]
            assert all(p > 0 for p in play)  # 8 motor counts of play, in joint radians
    finally:
        bench.close()


def _rec(**kw):
    base = dict(
        variant="v",
        experiment="step",
        joint="base",
        controller="adrc",
        kind="large",
        mode="single",
        delta_counts=100,
        fault=None,
        settling_time_s=0.1,
        overshoot_pct=0.0,
        steady_state_error_counts=0.0,
        settling_over_optimal=1.0,
    )
    base.update(kw)
    return base


def test_figures_fail_what_misses_and_pass_what_meets():
    good = [
        _rec(),
        _rec(kind="small", delta_counts=5, settling_over_optimal=2.0),
        _rec(experiment="disturbance", kind="torque", peak_deviation_counts=2.0, back_within_1_count_s=0.1),
        _rec(
            experiment="disturbance",
            kind="torque",
            controller="pd_zn",
            peak_deviation_counts=3.0,
            back_within_1_count_s=None,
        ),
        _rec(experiment="tracking", rms_error_counts=1.0),
        _rec(experiment="tracking", controller="pd_zn", rms_error_counts=2.0),
        _rec(experiment="move"),
    ]
    assert all(f["pass"] for f in cb.figures({"records": good}))
    bad = good + [_rec(settling_over_optimal=None, settling_time_s=None), _rec(experiment="move", fault="FOLLOWING")]
    failed = {f["figure"] for f in cb.figures({"records": bad}) if not f["pass"]}
    assert any("large-step" in f for f in failed) and any("profiled moves" in f for f in failed)


def test_lspb_path_is_rest_to_rest_within_limits():
    path = cb.lspb_path(1000.0, 400.0, 300.0, 3000.0, 0.01)
    pos = [p for _, p in path]
    assert pos[-1] == pytest.approx(1000.0) and max(pos) == pytest.approx(1400.0)
    speeds = [abs(b - a) / 0.01 for a, b in zip(pos, pos[1:])]
    assert max(speeds) <= 300.0 * 1.0001


@pytest.mark.slow
def test_one_variant_end_to_end_holds_and_never_faults():
    """Nominal plant: every ADRC run ends without a fault, profiled moves never trip
    FOLLOWING, steady state within a count (the figures a user quotes come from this code)."""
    result = cb.run_bench(["nominal"], log=lambda s: None)
    figs = {f["figure"]: f for f in cb.figures(result)}
    assert figs["ADRC runs that ended in a fault (steps, holds, moves, homing)"]["pass"]
    assert figs["profiled moves that tripped a fault (FOLLOWING)"]["pass"]
    assert figs["ADRC worst |steady-state error| (counts), every step"]["pass"]
    assert figs["LSPB paths where ADRC's RMS tracking error exceeds the Z-N PD's"]["pass"]
