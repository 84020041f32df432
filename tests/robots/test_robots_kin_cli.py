"""`edarm kin bench` and `edarm kin demo` through the real CLI entry point."""

import json

import numpy as np
import pytest

from edarm import cli


def test_kin_bench_json_has_every_robot_and_the_documented_keys(capsys):
    rc = cli.main(["kin", "bench", "--poses", "15", "--extra-poses", "0", "--no-rtb", "--json"])
    assert rc == 0
    out = json.loads(capsys.readouterr().out)
    keys = {
        "robot",
        "solver",
        "poses",
        "success_rate",
        "max_position_error_m",
        "max_orientation_error_rad",
        "mean_solve_us",
    }
    robots = {r["robot"] for r in out["robots"]}
    assert robots == {"ed7220c", "schunk_lwa", "iik6", "comau_track", "ruu4"}
    for row in out["robots"]:
        assert keys <= set(row)
        assert row["poses"] == 15
    closed = [
        r
        for r in out["robots"]
        if r["solver"].startswith(("algebraic-theta2", "iik-bisection", "closed-form")) or r["robot"] == "ruu4"
    ]
    for row in closed:
        assert row["success_rate"] == 1.0 and row["max_position_error_m"] <= 1e-9


def test_kin_bench_refusal_and_completeness_rows(capsys):
    from edarm.robots import bench

    rng = np.random.default_rng(3)
    rows = bench.refusal_rows(8, rng) + bench.completeness_rows(6, rng)
    names = {(r["robot"], r["solver"]) for r in rows}
    assert ("ed7220c", "closed-form: out of reach refused") in names
    assert ("iik6", "iik-bisection: reachable only outside limits refused") in names
    assert ("comau_track", "two-stage-clik-dls: out of reach refused") in names
    for r in rows:
        if "refused" in r["solver"]:
            assert r["success_rate"] == 1.0, r  # nothing is "solved" that has no answer
        else:
            assert r["found"] == r["exist"] and r["exist"] >= r["poses"], r  # complete


def test_kin_bench_rejects_bad_pose_count(capsys):
    assert cli.main(["kin", "bench", "--poses", "0"]) == 2
    assert "--poses" in capsys.readouterr().err


def test_kin_demo_writes_plots_and_summary(tmp_path, capsys):
    rc = cli.main(["kin", "demo", "ruu4", "--out", str(tmp_path)])
    assert rc == 0
    names = {p.name for p in tmp_path.iterdir()}
    assert {"ruu4_workspace_sections.png", "ruu4_workspace_xz.png", "ruu4_summary.json"} <= names
    assert not any(n.startswith(".") for n in names), "temporary files left behind"
    summary = json.loads((tmp_path / "ruu4_summary.json").read_text())
    assert summary["cell_counts"]["z=0.1"]["singular"] > 0


def test_kin_demo_unknown_robot_is_a_usage_error(capsys):
    assert cli.main(["kin", "demo", "puma", "--out", "/tmp/x"]) == 2
    assert "invalid choice: 'puma'" in capsys.readouterr().err


@pytest.mark.slow
def test_roboticstoolbox_comparison_solves_the_same_chains():
    from edarm.robots import bench, comau_track, iik6
    import numpy as np

    if bench.rtb_interpreter() is None:
        pytest.skip(
            "roboticstoolbox-python not found: python3 -m venv /tmp/rtb && "
            "/tmp/rtb/bin/pip install roboticstoolbox-python (or set EDARM_RTB_PYTHON)"
        )
    rng = np.random.default_rng(50)
    sets = []
    for name, ch in (("iik6", iik6.make_chain()), ("comau_track", comau_track.make_chain())):
        sets.append((name, ch, ch.random_q(rng, 5), ch.random_q(rng, 5)))
    rows, note = bench.bench_rtb(sets)
    assert "roboticstoolbox-python" in note and "failed" not in note
    # The script refuses to run if its FK of a chain differs from ours, so rows mean the
    # chains (modified DH, prismatic track) were transcribed identically.
    assert {(r["robot"], r["solver"]) for r in rows} == {
        (n, f"rtb-{m}") for n in ("iik6", "comau_track") for m in ("ik_LM", "ik_NR")
    }
    assert all(r["poses"] == 5 for r in rows)


def test_kin_urdf_writes_the_file_or_stdout(tmp_path, capsys):
    out = tmp_path / "ed.urdf"
    assert cli.main(["kin", "urdf", "--out", str(out)]) == 0
    assert out.read_text().startswith('<?xml version="1.0"?>') and "wrist_roll" in out.read_text()
    capsys.readouterr()
    assert cli.main(["kin", "urdf"]) == 0
    assert '<robot name="ed7220c">' in capsys.readouterr().out
    assert cli.main(["kin", "urdf", "--out", str(tmp_path / "no" / "dir.urdf")]) == 2


def test_kin_bench_says_rtb_not_installed_and_reports_the_backend(monkeypatch, capsys):
    from edarm.robots import bench

    monkeypatch.setenv("EDARM_RTB_PYTHON", "/nonexistent/python")
    assert bench.rtb_interpreter() is None
    rows, note = bench.bench_rtb([])
    assert rows == [] and note.startswith("RTB not installed")
    rc = cli.main(["kin", "bench", "--poses", "5", "--extra-poses", "0", "--robot", "schunk_lwa", "--robot", "iik6"])
    assert rc == 0
    out = capsys.readouterr().out
    assert "rtb: RTB not installed" in out
    assert "LWA, IIK and Newton solvers: compiled C (ctypes)" in out
    assert "algebraic-theta2 (batched)" in out and "iik-bisection (batched)" in out


def test_kin_bench_ratio_is_over_ik_lm_of_the_same_robot():
    from edarm.robots import bench

    rows = [
        {"robot": "iik6", "solver": "iik-bisection", "mean_solve_us": 30.0, "max_position_error_m": 0.0},
        {"robot": "iik6", "solver": "rtb-ik_LM", "mean_solve_us": 120.0, "max_position_error_m": 0.0},
        {"robot": "schunk_lwa", "solver": "algebraic-theta2", "mean_solve_us": 50.0, "max_position_error_m": 0.0},
    ]
    out = bench.add_ratios({"robots": rows})
    assert out["robots"][0]["vs_rtb_ik_LM"] == 0.25
    assert "vs_rtb_ik_LM" not in out["robots"][1] and "vs_rtb_ik_LM" not in out["robots"][2]
