"""`edarm fk / ik / goto / traj`: JSON shapes, fk→ik round trip through the CLI, exit codes,
trajectory files, and goto/traj end to end against the emulator (sim://)."""

import json
import math

import numpy as np
import pytest

from edarm.cli import main
from edarm_config.errors import EXIT_USAGE
from edarm.kinematics import ARM_JOINTS
from edarm.trajectory import TrajectoryError, plan_points_file, read_points_file

from edarm_config import load_config


def run(capsys, *argv):
    rc = main(list(argv))
    out = capsys.readouterr()
    return rc, out.out, out.err


def test_fk_json_shape(capsys):
    rc, out, _ = run(capsys, "fk", "10", "20", "-30", "25", "40", "--json")
    assert rc == 0
    d = json.loads(out)
    assert set(d) >= {"position_mm", "rotation", "pitch_deg", "roll_deg"}
    assert len(d["position_mm"]) == 3 and np.array(d["rotation"]).shape == (3, 3)
    assert d["pitch_deg"] == pytest.approx(15.0) and d["roll_deg"] == pytest.approx(40.0)


@pytest.mark.parametrize("q", [[10, 20, -30, 25, 40], [-120, 110, 30, -20, 170], [30, 120, 20, 10, -50]])
def test_ik_of_fk_output_gives_back_the_joints(capsys, q):
    _, out, _ = run(capsys, "fk", *map(str, q), "--json")
    d = json.loads(out)
    x, y, z = d["position_mm"]
    rc, out, _ = run(
        capsys,
        "ik",
        repr(x),
        repr(y),
        repr(z),
        "--pitch",
        repr(d["pitch_deg"]),
        "--roll",
        repr(d["roll_deg"]),
        "--json",
    )
    assert rc == 0
    sols = json.loads(out)["solutions"]
    assert {"branch", "joints_deg", "within_limits", "counts"} <= set(sols[0])
    assert set(sols[0]["counts"]) == set(ARM_JOINTS)
    errs = [max(abs((a - b + 180) % 360 - 180) for a, b in zip(s["joints_deg"], q)) for s in sols]
    assert min(errs) < 1e-6
    assert sols[int(np.argmin(errs))]["within_limits"]


def test_fk_counts_input(capsys):
    cfg = load_config()
    mids = [str(sum(cfg.joint(n).encoder_range) // 2) for n in ARM_JOINTS]
    rc, out, _ = run(capsys, "fk", *mids, "--counts", "--json")
    assert rc == 0
    d = json.loads(out)
    assert d["joints_deg"][0] == pytest.approx(0.0) and d["joints_deg"][2] == pytest.approx(0.0)


def test_ik_unreachable_exits_2_with_one_line(capsys):
    rc, out, err = run(capsys, "ik", "900", "0", "385", "--json")
    assert rc == EXIT_USAGE
    assert json.loads(out) == {"solutions": []}
    assert err.count("\n") == 1 and "out of reach" in err


def test_fk_bad_number_exits_2(capsys):
    rc, _, err = run(capsys, "fk", "1", "2", "x", "4", "5")
    assert rc == EXIT_USAGE and "'x' is not a number" in err


def test_goto_dry_run_plans_without_a_board(capsys):
    rc, out, _ = run(
        capsys,
        "goto",
        "300",
        "0",
        "400",
        "--pitch",
        "-90",
        "--dry-run",
        "--from",
        "0",
        "30",
        "-60",
        "-60",
        "0",
        "--json",
    )
    assert rc == 0
    d = json.loads(out)
    assert d["branch"] == "front-up" and d["mode"] == "joint" and d["duration_s"] > 0
    from edarm.kinematics import load_kinematics

    kin = load_kinematics()
    np.testing.assert_allclose(kin.fk(d["joints_deg"])[:3, 3], [300, 0, 400], atol=1e-9)


def test_goto_linear_problem_is_refused_before_moving(capsys):
    rc, _, err = run(
        capsys,
        "goto",
        "-300",
        "200",
        "200",
        "--pitch",
        "-90",
        "--linear",
        "--dry-run",
        "--from",
        "-146.31",
        "29.93",
        "-69.37",
        "-50.56",
        "0",
    )
    assert rc == EXIT_USAGE and "leaves the workspace" in err


def test_goto_from_needs_dry_run(capsys):
    rc, _, err = run(capsys, "goto", "300", "0", "400", "--from", "0", "30", "-60", "-60", "0")
    assert rc == EXIT_USAGE and "--dry-run" in err


# ------------------------------------------------------------------ trajectory files


def write(tmp_path, name, text):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_csv_joint_file(tmp_path, kin):
    p = write(
        tmp_path,
        "j.csv",
        "# demo\nbase,shoulder,elbow,wrist_pitch,wrist_roll,gripper\n0,30,-60,-60,0,20\n20, 40, -50, -60, 10, 40\n",
    )
    pf = read_points_file(p)
    assert pf.space == "joint" and pf.names == ARM_JOINTS + ("gripper",) and pf.values.shape == (2, 6)
    cfg = load_config()
    start = {"base": 0, "shoulder": 0, "elbow": 0, "wrist_pitch": 0, "wrist_roll": 0, "gripper": 10}
    plan = plan_points_file(pf, kin, cfg, start, 0.02)
    np.testing.assert_allclose(plan.q[0], [0, 0, 0, 0, 0, 10], atol=1e-9)
    np.testing.assert_allclose(plan.q[-1], [20, 40, -50, -60, 10, 40], atol=1e-9)


def test_csv_cartesian_file_with_times_and_lines(tmp_path, kin):
    # times within the joints' speed limits (the shoulder and elbow are slow: feasible at rated payload)
    p = write(tmp_path, "c.csv", "x,y,z,pitch,t\n300,-100,300,-90,0\n300,100,300,,12\n250,100,250,-60,20\n")
    pf = read_points_file(p)
    assert pf.space == "cartesian" and math.isnan(pf.values[1, 3])
    cfg = load_config()
    start = dict(zip(ARM_JOINTS, [0, 30, -60, -60, 0]))
    plan = plan_points_file(pf, kin, cfg, start, 0.02, linear=True)
    end = kin.fk_pose(plan.q[-1])
    np.testing.assert_allclose(end.position, [250, 100, 250], atol=1e-6)
    assert float(end.pitch_deg) == pytest.approx(-60)
    # the middle point kept the previous pitch, and the timed lines take their 12 s and 8 s
    assert plan.duration >= 20.0


def test_toml_file(tmp_path, kin):
    p = write(
        tmp_path,
        "t.toml",
        'profile = "lspb"\n[[point]]\njoints = [0, 30, -60, -60, 0]\n[[point]]\njoints = [10, 35, -50, -60, 0]\n',
    )
    pf = read_points_file(p)
    assert pf.profile == "lspb" and pf.values.shape == (2, 5)


@pytest.mark.parametrize(
    "name, text, msg",
    [
        ("a.csv", "x,y,q\n1,2,3\n", "unknown column 'q'"),
        ("b.csv", "x,y,z,base\n1,2,3,4\n", "mixes joint and Cartesian"),
        ("c.csv", "x,y,z\n1,2\n", r"c\.csv:2: expected 3 values"),
        ("d.csv", "x,y,z\n1,2,abc\n", "column 'z': 'abc' is not a number"),
        ("e.csv", "x,y,z,t\n300,0,300,1\n300,0,310,1\n", "strictly increasing"),
        ("f.csv", "base,shoulder,elbow\n1,2,3\n", "without column 'wrist_pitch'"),
        ("g.toml", "[[point]]\njoints = [1, 2]\n", "joints must be a list of 5 numbers"),
        ("h.toml", "[[point]]\njoints = [0,0,0,0,0]\n[[point]]\nposition = [1,2,3]\n", "mixes joint and Cartesian"),
        ("i.toml", 'profile = "bang"\n[[point]]\njoints = [0,0,0,0,0]\n', "profile must be one of"),
        ("j.txt", "x,y,z\n", "use .csv or .toml"),
        ("k.csv", "# only a comment\n", "empty file"),
    ],
)
def test_bad_files_name_the_problem(tmp_path, name, text, msg):
    with pytest.raises(TrajectoryError, match=msg) as exc:
        read_points_file(write(tmp_path, name, text))
    assert "\n" not in str(exc.value)


def test_traj_dry_run_cli(tmp_path, capsys):
    p = write(tmp_path, "c.csv", "x,y,z,pitch\n300,-100,300,-90\n300,100,300,-90\n")
    rc, out, _ = run(capsys, "traj", str(p), "--linear", "--dry-run", "--from", "0", "30", "-60", "-60", "0", "--json")
    assert rc == 0
    d = json.loads(out)
    assert d["setpoints"] > 10 and d["joints"] == list(ARM_JOINTS)


def test_traj_point_outside_limits_exits_2(tmp_path, capsys):
    p = write(tmp_path, "j.csv", "base,shoulder,elbow,wrist_pitch,wrist_roll\n170,0,0,0,0\n")
    rc, _, err = run(capsys, "traj", str(p), "--dry-run", "--from", "0", "30", "-60", "-60", "0")
    assert rc == EXIT_USAGE and "base 170.00 deg outside [-155, 155]" in err


# ------------------------------------------------------------------ against the emulator


def _sim_or_skip(name):
    pytest.importorskip("hil_sim.protocol_sim", reason="emulator package hil_sim missing")
    from edarm.arm import connect
    from edarm_config.errors import LinkError

    try:
        arm = connect(f"sim://{name}?seed=7")
    except (LinkError, OSError) as exc:
        pytest.skip(f"emulator not available ({exc}); build it with `make sil`")
    return arm


@pytest.mark.parametrize("mode", [[], ["--linear"], ["--linear", "--timing", "adaptive"]])
def test_goto_on_the_emulator_reaches_the_target_within_encoder_resolution(capsys, kin, mode):
    name = f"kin-goto-e2e{len(mode)}"
    cfg = load_config()
    with _sim_or_skip(name) as arm:
        arm.home()
    target = np.array([300.0, 80.0, 350.0])
    rc, out, err = run(
        capsys, "--port", f"sim://{name}?seed=7", "goto", *map(str, target), "--pitch", "-90", *mode, "--json"
    )
    assert rc == 0, err
    goal_counts = json.loads(out)["counts"]
    from edarm.arm import connect

    with connect(f"sim://{name}?seed=7") as arm:
        pos = arm.positions()
    q = kin.from_counts([pos[n] for n in ARM_JOINTS])
    reached = kin.fk(q)[:3, 3]
    # The controller holds a joint anywhere inside its dead band; the target itself was
    # rounded to whole counts: "encoder resolution" = dead band + half a count, per joint.
    slack = [cfg.joint(n).adrc.hold_release_counts + 0.5 for n in ARM_JOINTS]
    for n, s in zip(ARM_JOINTS, slack):
        assert abs(pos[n] - goal_counts[n]) <= s, (n, pos[n], goal_counts[n])
    bound = kin.cartesian_resolution_mm(q, counts=max(slack))
    assert np.linalg.norm(reached - target) <= bound, (reached, target, bound)
    assert bound < 2.0  # a couple of counts is a millimetre or two at this pose, not more


def test_traj_on_the_emulator_with_plot(tmp_path, capsys):
    name = "kin-traj-e2e"
    with _sim_or_skip(name) as arm:
        arm.home()
    f = write(tmp_path, "c.csv", "x,y,z,pitch\n300,-60,350,-90\n300,60,350,-90\n")
    png = tmp_path / "traj.png"
    rc, out, err = run(
        capsys, "--port", f"sim://{name}?seed=7", "traj", str(f), "--linear", "--plot", str(png), "--json"
    )
    assert rc == 0, err
    d = json.loads(out)
    np.testing.assert_allclose(d["final_measured"], d["final_planned"], atol=0.2)
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


# ------------------------------------------------------------------ goto planning


def test_plan_goto_duration_is_a_floor_and_limits_hold(kin):
    from edarm.commands.kinematics import plan_goto, stream_limits

    cfg = load_config()
    q0 = np.array([0.0, 30.0, -60.0, -60.0, 0.0])
    fast, info = plan_goto(kin, cfg, q0, [300, 100, 300], pitch=-90, duration=0.1)
    slow, _ = plan_goto(kin, cfg, q0, [300, 100, 300], pitch=-90, duration=30.0)
    assert fast.duration > 0.1 and slow.duration == pytest.approx(30.0)
    vmax, _ = stream_limits(cfg, ARM_JOINTS, 50.0)
    for plan in (fast, slow):
        rates = np.abs(np.diff(plan.q, axis=0)) / np.diff(plan.t)[:, None]
        assert np.all(rates <= vmax * (1 + 1e-6))
        np.testing.assert_allclose(kin.fk(plan.q[-1])[:3, 3], [300, 100, 300], atol=1e-9)
    assert info["roll_deg"] == pytest.approx(0.0, abs=1e-9)


def test_streamed_counts_respect_the_firmware_speed_check(kin):
    """Every segment after rounding to counts stays within max_speed_cps * dt + 0.5 (board.cpp)."""
    from edarm.commands.kinematics import _stream_points, plan_goto

    cfg = load_config()
    q0 = np.array([-100.0, 10.0, 20.0, -60.0, -150.0])
    plan, info = plan_goto(kin, cfg, q0, [250, 250, 300], pitch=-60, roll=150)
    points = _stream_points(cfg, plan)
    prev = kin.counts_dict(q0)
    for dt, counts in points:
        for n, c in counts.items():
            assert abs(c - prev[n]) <= cfg.joint(n).motion.max_speed_cps * round(dt * 1000) / 1000 + 0.5
        prev = counts
    assert points[-1][1] == info["counts"]


def test_goto_linear_with_the_other_elbow_is_refused(kin):
    from edarm.commands.kinematics import plan_goto
    from edarm.trajectory import BranchError

    cfg = load_config()
    _, q_up = kin.solve([300, 0, 600], 0, elbow="up")
    with pytest.raises(BranchError, match="--elbow down with --linear: the arm is front-up"):
        plan_goto(kin, cfg, q_up, [300, 50, 600], elbow="down", linear=True)
    plan, info = plan_goto(kin, cfg, q_up, [300, 0, 600], pitch=0, elbow="down")  # joint space may switch
    assert info["branch"] == "front-down" and plan.q[-1][2] > 0


def test_ik_text_output(capsys):
    rc, out, _ = run(capsys, "ik", "300", "0", "600")
    assert rc == 0 and out.splitlines()[0].split()[:2] == ["branch", "base"]
    assert "front-up" in out and "counts" in out


def test_goto_refuses_an_unhomed_arm(capsys):
    name = "kin-unhomed"
    _sim_or_skip(name).close()
    rc, _, err = run(capsys, "--port", f"sim://{name}?seed=7", "goto", "300", "0", "400", "--pitch", "-90")
    assert rc == 1 and "is not homed" in err and "edarm home" in err


@pytest.mark.parametrize("rate", [50.0, 30.0, 7.0])
def test_stream_durations_are_whole_ms_without_drift(kin, rate):
    from edarm.commands.kinematics import _stream_points, plan_goto

    cfg = load_config()
    plan, _ = plan_goto(kin, cfg, np.array([0.0, 30.0, -60.0, -60.0, 0.0]), [300, 100, 300], pitch=-90, rate_hz=rate)
    points = _stream_points(cfg, plan)
    ms = [round(d * 1000) for d, _ in points]
    assert all(m >= 1 and abs(d * 1000 - m) < 1e-9 for m, (d, _) in zip(ms, points))
    assert sum(ms) == round(plan.duration * 1000)


def test_stream_refuses_a_too_fast_plan():
    from edarm.commands.kinematics import _stream_points
    from edarm.trajectory import SampledPlan

    cfg = load_config()
    plan = SampledPlan(ARM_JOINTS, np.array([0.0, 0.02]), np.array([[0.0] * 5, [10.0, 0, 0, 0, 0]]))
    limit = cfg.joint("base").motion.max_speed_cps
    with pytest.raises(TrajectoryError, match=f"moves base 484 counts in 20 ms, faster than its {limit:g} counts/s"):
        _stream_points(cfg, plan)
