"""Straight lines: no silent branch flip, refusals instead of runaway plans, rates checked
on the streamed setpoints, roll ±180, collisions.  The 10,000-line property test is `slow`."""

import sys
import pathlib

import numpy as np
import pytest

from edarm.cli import main
from edarm.trajectory import (
    BranchError,
    CollisionError,
    JointRateError,
    PathError,
    SampledPlan,
    WorkspaceError,
    cartesian_line,
    check_clear,
    sample_plan,
    setpoint_rates,
)

sys.path.insert(0, str(pathlib.Path(__file__).parent))
from line_property import (
    DT,
    check_lines,
    random_lines,
    refusal_classes,
    verify_planned,  # noqa: E402
    verify_refusal,
)

REPRODUCERS = [
    # the roll would have to turn past its end: used to flip the base 180 deg and then plan ~1e8 s
    [
        "goto",
        "26.949",
        "-25.209",
        "434.035",
        "--pitch",
        "-80.924",
        "--roll",
        "142.053",
        "--linear",
        "--dry-run",
        "--from",
        "-43.68",
        "52.187",
        "84.694",
        "125.537",
        "130.67",
    ],
    # passes the waist axis at the top of the reach with adaptive timing: used to end in a MemoryError
    [
        "goto",
        "-0.574",
        "0.1474",
        "793.4086",
        "--pitch",
        "4.206",
        "--roll",
        "-165.525",
        "--linear",
        "--timing",
        "adaptive",
        "--dry-run",
        "--from",
        "-31.937",
        "34.014",
        "33.271",
        "52.479",
        "12.395",
    ],
]


@pytest.mark.parametrize("argv", REPRODUCERS)
def test_branch_flip_reproducers_are_refused_with_the_joint_and_the_place(argv, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "not in one IK solution" in err and "outside [-155, 155]" in err and "% of the way (tool at" in err, err


def _property_run(kin, limits, lines, verify_per_class, seed):
    """Both timings over `lines`: the setpoint checks of check_lines, the same refusals in both
    timings (only the joint-rate refusal depends on the timing), and a seeded sample of each
    refusal class and of the planned lines checked by the independent follower.  Returns
    (planned per timing, refusal classes)."""
    records = {}
    planned = {}
    for timing in ("uniform", "adaptive"):
        records[timing] = []
        planned[timing], refused = check_lines(kin, limits, lines, timing, record=records[timing])
        assert set(refused) <= {"workspace", "branch", "collision", "joint-rate"}, refused
    kinds = {t: {i: (r.kind if isinstance(r, PathError) else "planned") for i, r in records[t]} for t in records}
    differ = [
        i
        for i in kinds["uniform"]
        if kinds["uniform"][i] != kinds["adaptive"][i]
        and "joint-rate" not in (kinds["uniform"][i], kinds["adaptive"][i])
    ]
    assert not differ, differ
    classes = refusal_classes(records["uniform"])
    rng = np.random.default_rng(seed)
    by_class = {}
    for timing in ("uniform", "adaptive"):
        for i, item in records[timing]:
            key = "planned" if not isinstance(item, PathError) else refusal_classes([(i, item)]).popitem()[0]
            if key != "planned" and timing == "adaptive" and key != "joint-rate":
                continue  # the same refusal as with uniform timing
            by_class.setdefault((key, timing if key in ("planned", "joint-rate") else "uniform"), []).append((i, item))
    checked = {}
    for (key, timing), items in sorted(by_class.items()):
        pick = rng.permutation(len(items))[:verify_per_class]
        for j in pick:
            i, item = items[j]
            if key == "planned":
                verify_planned(kin, lines[i], item)
            else:
                verify_refusal(kin, lines[i], item, limits, timing)
        checked[(key, timing)] = len(pick)
    return planned, classes, checked


def test_random_lines_fast_subset(kin, limits):
    """300 seeded lines (the 10,000-line run below is `slow`); every refusal class is
    sampled and checked by the independent follower."""
    lines = random_lines(kin, 300, seed=3)
    planned, classes, checked = _property_run(kin, limits, lines, verify_per_class=3, seed=3)
    # The floor: half the random lines end in a correct refusal (their goal is only reachable
    # in another solution, or the straight way leaves the workspace; checked above), so
    # ~51 % plan; 45 % leaves room for a changed planner grid, not for a broken planner.
    assert min(planned.values()) >= 0.45 * len(lines), (planned, classes)
    assert {"workspace", "branch: leaves the limits"} <= set(classes), classes
    assert checked[("planned", "uniform")] == 3 and checked[("planned", "adaptive")] == 3


def test_the_refusal_check_rejects_a_wrong_refusal(kin, limits):
    """The independent check can fail: a made-up refusal of a line that plans is rejected."""
    vmax, amax = limits
    line = random_lines(kin, 300, seed=3)[2]
    plan = sample_plan(cartesian_line(kin, *line, vmax, amax), DT, vmax=vmax, amax=amax)
    fake_branch = BranchError(
        "straight line to x: every point is reachable, but not in one IK solution: the arm "
        "starts front-up and following it elbow 131.00 deg outside [-130, 130] 40.0% of the way"
    )
    fake_collision = CollisionError("straight line to x collides 40.0% of the way (tool at 0, 0, 0 mm): table")
    for fake in (
        fake_branch,
        fake_collision,
        WorkspaceError("straight line to x leaves the workspace 40.0% of the way"),
    ):
        with pytest.raises(AssertionError):
            verify_refusal(kin, line, fake, limits, "uniform")
    verify_planned(kin, line, plan)
    with pytest.raises(AssertionError):  # and a plan that ends elsewhere is caught
        verify_planned(kin, line, SampledPlan(plan.names, plan.t, plan.q + 0.01))


@pytest.mark.slow
def test_ten_thousand_random_lines_both_timings(kin, limits):
    """Property test over 10,000 seeded random lines: every plan is one IK solution (by its
    configuration labels) with setpoint speed ≤ vmax and acceleration ≤ amax; every refusal
    is a documented one, the same in both timings, and 40 per class (and 40 planned lines
    per timing) are checked by the independent follower."""
    lines = random_lines(kin, 10_000, seed=11)
    planned, classes, checked = _property_run(kin, limits, lines, verify_per_class=40, seed=11)
    print(f"\nplanned {planned}; refused (uniform) {classes}; independently checked {checked}")
    # Measured: 5,0xx planned (docs/kinematics.md); the floor is 4,500 for the reason in the
    # fast subset.
    assert min(planned.values()) >= 4500, (planned, classes)


def test_line_across_the_waist_axis_is_refused_not_flipped(kin, limits):
    """Pitch and roll are measured from the direction away from the waist axis, so on a line
    across it they turn over: the arm would have to spin base and roll by 180 deg at once."""
    vmax, amax = limits
    _, q0 = kin.solve([60, 0, 800], 90, elbow="down")
    with pytest.raises(
        BranchError,
        match=r"cannot follow it 50\.0% of the way .*[+-]180\.0 deg.* in one step "
        r".*crosses the waist axis",
    ):
        cartesian_line(kin, q0, [-60, 0, 800], 90, None, vmax, amax, timing="adaptive")


def test_line_near_the_waist_axis_is_planned_slowly_inside_the_limits(kin, limits):
    vmax, amax = limits
    _, q0 = kin.solve([8, -150, 750], 90, elbow="down")
    for timing in ("uniform", "adaptive"):
        line = cartesian_line(kin, q0, [8, 150, 750], 90, None, vmax, amax, timing=timing)
        plan = sample_plan(line, DT, vmax=vmax, amax=amax)
        v, a = setpoint_rates(plan.q, DT)
        assert np.all(v <= vmax * (1 + 1e-9)) and np.all(a <= amax * (1 + 1e-9))
        assert abs(plan.q[-1, 0] - plan.q[0, 0]) > 170  # the base swings round


def test_a_line_that_would_take_forever_is_refused_quickly(kin, limits):
    """0.01 mm from the waist axis the base swings 180 deg in a few hundredths of a mm: one
    uniform speed scaling for the whole line would take days (and used to allocate it)."""
    vmax, amax = limits
    _, q0 = kin.solve([0.01, -150, 750], 90, elbow="down")
    with pytest.raises(JointRateError, match=r"would take .* s .*more than 600 s.*0\.0 mm from the waist axis") as exc:
        cartesian_line(kin, q0, [0.01, 150, 750], 90, None, vmax, amax, timing="uniform")
    # and rightly: the follower's joints need more than that with one quintic over the line
    line = (q0, np.array([0.01, 150.0, 750.0]), 90.0, float(kin.fk_pose(q0).roll_deg))
    assert verify_refusal(kin, line, exc.value, limits, "uniform") == "ok"
    # slowing down only there is fine: the base turns at its own speed while the tool waits
    line = cartesian_line(kin, q0, [0.01, 150, 750], 90, None, vmax, amax, timing="adaptive")
    plan = sample_plan(line, DT, vmax=vmax, amax=amax)
    v, a = setpoint_rates(plan.q, DT)
    assert plan.duration < 60 and np.all(v <= vmax * (1 + 1e-9)) and np.all(a <= amax * (1 + 1e-9))


def test_setpoint_check_slows_or_refuses_never_exceeds(kin, limits):
    vmax, amax = limits
    _, q0 = kin.solve([10, -150, 800], 90, elbow="down")
    for timing in ("uniform", "adaptive"):
        line = cartesian_line(kin, q0, [10, 150, 800], 90, None, vmax, amax, timing=timing)
        plan = sample_plan(line, DT, vmax=vmax, amax=amax)
        v, a = setpoint_rates(plan.q, DT)
        assert np.all(v <= vmax * (1 + 1e-9)) and np.all(a <= amax * (1 + 1e-9))
        # the adaptive path speed is continuous between setpoints too (no piecewise-linear s(t))
        if timing == "adaptive":
            t = np.linspace(0, line.duration, 20001)
            _, sd, _ = line.path_parameter(t)
            assert np.abs(np.diff(sd)).max() < 0.01 * np.abs(sd).max()


# ----------------------------------------------------------------------------- roll ±180


def test_roll_plus_180_comes_back_as_plus_180(kin):
    assert kin.ik([300, 0, 400], -90, 180.0).joints_deg[0, 4] == 180.0
    assert kin.ik([300, 0, 400], -90, -180.0).joints_deg[0, 4] == -180.0
    _, q = kin.solve([300, 0, 400], -90, -180.0, current_deg=[0, 60, -80, -70, 179.06])
    assert q[4] == pytest.approx(180.0)  # nearest representative, not the far end


def test_line_to_roll_180_is_not_a_false_branch_error(kin, limits):
    vmax, amax = limits
    _, q0 = kin.solve([300, 0, 400], -90, 170.0)
    line = cartesian_line(kin, q0, [300, 20, 400], -90, 180.0, vmax, amax)
    assert line.q_deg[-1, 4] == pytest.approx(180.0)


def test_joint_space_goto_to_roll_minus_180_takes_the_short_way(capsys):
    from edarm.commands.kinematics import plan_goto
    from edarm.kinematics import load_kinematics
    from edarm_config import load_config

    cfg = load_config()
    kin = load_kinematics()
    _, q0 = kin.solve([300, 0, 400], -90, 179.06)
    plan, info = plan_goto(kin, cfg, q0, [300, 0, 380], pitch=-90, roll=-180.0)
    assert np.abs(plan.q[:, 4] - 179.06).max() < 1.0
    assert info["joints_deg"][4] == pytest.approx(180.0)


# ----------------------------------------------------------------------------- collisions


def test_ik_below_the_table_is_refused(capsys):
    assert main(["ik", "250", "0", "-20", "--pitch", "-90"]) == 2
    err = capsys.readouterr().err
    assert "into the table" in err and "front-up" in err


def test_ik_json_flags_collisions(capsys):
    import json

    assert main(["ik", "250", "0", "20", "--pitch", "-90", "--json"]) == 0
    sols = json.loads(capsys.readouterr().out)["solutions"]
    assert sols[0]["collision_free"] is True


def test_goto_into_the_table_is_refused_before_anything_moves(capsys):
    rc = main(["goto", "250", "0", "-20", "--pitch", "-90", "--dry-run", "--from", "0", "30", "-60", "-60", "0"])
    assert rc == 2 and "into the table" in capsys.readouterr().err


def test_straight_line_into_the_table_is_refused(kin, limits):
    vmax, amax = limits
    _, q0 = kin.solve([250, 0, 60], -90)
    with pytest.raises(PathError, match="table"):
        cartesian_line(kin, q0, [250, 0, -20], -90, None, vmax, amax)


def test_joint_space_plans_are_checked_on_every_setpoint(kin):
    ok = kin.solve([250, 0, 60], -90)[1]
    bad = kin.ik([250, 0, -20], -90, 0.0, collisions=False).joints_deg[0]
    plan = SampledPlan(
        ("base", "shoulder", "elbow", "wrist_pitch", "wrist_roll"), np.array([0.0, 0.02, 0.04]), np.array([ok, bad, ok])
    )
    with pytest.raises(CollisionError, match=r"collides 0\.02 s in .*into the table"):
        check_clear(kin, plan, "the move")


def test_gripper_folded_onto_the_base_column_collides(kin):
    q = np.array([0.0, 100.0, -130.0, -120.0, 0.0])  # arm folded back over the base
    report = kin.collision_report(q)
    assert "base column" in report or "upper arm" in report, report


def test_segment_distance_matches_brute_force():
    from edarm.workspace import _segment_distance

    rng = np.random.default_rng(0)
    P = rng.normal(size=(100, 4, 3))
    d = _segment_distance(P[:, 0], P[:, 1], P[:, 2], P[:, 3])
    t = np.linspace(0, 1, 201)
    A = P[:, None, 0] + t[None, :, None] * (P[:, 1] - P[:, 0])[:, None]
    B = P[:, None, 2] + t[None, :, None] * (P[:, 3] - P[:, 2])[:, None]
    brute = np.sqrt(((A[:, :, None] - B[:, None, :]) ** 2).sum(-1)).min(axis=(1, 2))
    assert np.all(d <= brute + 1e-12) and np.all(brute - d < 2e-2)


def test_workspace_section_is_optional_validated_and_not_in_the_hash():
    try:
        import tomllib
    except ModuleNotFoundError:  # Python 3.10
        import tomli as tomllib

    from edarm_config import DEFAULT_CONFIG, ConfigError, parse_config

    data = tomllib.loads(pathlib.Path(DEFAULT_CONFIG).read_text())
    full = parse_config(data)
    without = dict(data)
    without.pop("workspace")
    bare = parse_config(without)
    assert full.workspace.gripper_radius_mm == 30.0 and bare.workspace is None
    assert full.config_hash == bare.config_hash
    bad = dict(data, workspace=dict(data["workspace"], clearance_mm=-1.0))
    with pytest.raises(ConfigError, match=r"workspace\.clearance_mm: must be >= 0"):
        parse_config(bad)


def test_stream_points_refuse_a_speed_step_like_the_firmware():
    from edarm.commands.kinematics import _stream_points
    from edarm.trajectory import TrajectoryError
    from edarm_config import load_config

    cfg = load_config()
    j = cfg.joint("base")
    q0 = j.to_units(7500)
    n = int(j.motion.max_speed_cps * 0.02) - 1  # inside the speed limit over 20 ms ...
    assert n / 0.02 > j.motion.max_accel_cps2 * 0.01 + 2 / 0.02  # ... but not from rest in one step
    step = j.to_units(7500 + n) - q0
    plan = SampledPlan(("base",), np.array([0.0, 0.02]), np.array([[q0], [q0 + step]]))
    with pytest.raises(TrajectoryError, match="changes base's speed"):
        _stream_points(cfg, plan)
