"""The main job end to end on the in-process emulator: the figures README.md shows."""

import json
import math

import pytest

from edarm import demo
from edarm.cli import main as edarm_main
from edarm_config import load_config

from edarm_config import DEFAULT_CONFIG


def test_step_sizes_follow_the_paper_and_share_one_angle():
    cfg = load_config(DEFAULT_CONFIG)
    sizes = demo.step_sizes(cfg)
    assert sizes["base"] == 1000
    angle = 1000 / cfg.joint("base").counts_per_unit  # 20.7 deg (paper ch. 5.3)
    assert angle == pytest.approx(20.67, abs=0.01)
    for name, counts in sizes.items():
        j = cfg.joint(name)
        assert counts / j.counts_per_unit == pytest.approx(angle, abs=0.05)
        park = j.homing.park_counts
        assert j.soft_limits[0] <= park + counts <= j.soft_limits[1]


def test_time_optimal_on_plant_is_a_lower_bound_and_grows_with_distance():
    cfg = load_config(DEFAULT_CONFIG)
    start = {j.name: j.homing.park_counts for j in cfg.joints}
    short = demo.time_optimal_on_plant(cfg, "base", start, 200, 1.0)
    long = demo.time_optimal_on_plant(cfg, "base", start, 1000, 1.0)
    assert 0 < short < long
    # No rest-to-rest move beats bang-bang without a speed cap, 2 sqrt(d/a), even with a
    # generous a (twice the config's b0, the assumed acceleration per unit drive).
    assert long >= 2 * math.sqrt(1000 / (2 * cfg.joint("base").adrc.b0))


@pytest.fixture(scope="module")
def demo_result(tmp_path_factory):
    out = tmp_path_factory.mktemp("demo")
    lines = []
    result = demo.run_demo("sim://pytest-demo?seed=1", out, log=lines.append)
    return out, result, lines


def test_demo_adrc_meets_the_issue_targets(demo_result):
    _, result, _ = demo_result
    adrc = [r for r in result["runs"] if r["controller"] == "adrc"]
    assert len(adrc) == 8  # 4 joints x (single, simultaneous)
    for r in adrc:
        assert abs(r["steady_state_error_counts"]) <= demo.ADRC_MAX_SSE_COUNTS, r
        assert (r["overshoot_pct"] or 0.0) <= demo.ADRC_MAX_OVERSHOOT_PCT, r
        assert r["settling_time_s"] is not None and r["settling_time_s"] > 0


def test_demo_reports_pd_and_the_bound_for_every_run(demo_result):
    out, result, lines = demo_result
    assert {(r["joint"], r["controller"], r["mode"]) for r in result["runs"]} == {
        (j, c, m) for j in demo.DEMO_JOINTS for c in ("pd", "adrc") for m in ("single", "simultaneous")
    }
    for r in result["runs"]:
        assert r["time_optimal_s"] > 0 and r["peak_drive"] > 0
        # Settling is measured to the 2 % band, T* to a full stop: the ratio may dip just below 1,
        # never far below it.
        assert r["settling_over_optimal"] is None or r["settling_over_optimal"] > 0.8
    for _name, g in result["pd_gains"].items():  # measured on the arm, not Table 4.2
        assert g["kp"] == pytest.approx(0.8 * g["ku"]) and g["td_s"] == pytest.approx(g["tu_s"] / 8)
    assert set(result["conclusions"]) == set(demo.DEMO_JOINTS)
    assert any("Ziegler-Nichols" in line for line in lines)


def test_demo_writes_metrics_plots_and_csvs(demo_result):
    out, result, _ = demo_result
    metrics = json.loads((out / "metrics.json").read_text())
    keys = {
        "joint",
        "controller",
        "mode",
        "delta_counts",
        "rise_time_s",
        "settling_time_s",
        "overshoot_pct",
        "steady_state_error_counts",
        "time_optimal_s",
    }
    assert metrics["runs"] and all(keys <= set(r) for r in metrics["runs"])
    for name in demo.DEMO_JOINTS:
        assert (out / f"{name}.png").stat().st_size > 10_000
        for c in ("pd", "adrc"):
            for m in ("single", "simultaneous"):
                rows = (out / f"{name}_{c}_{m}.csv").read_text().splitlines()
                assert rows[0] == "t_s,reference_counts,position_counts,drive" and len(rows) > 100


def test_demo_cli_json(tmp_path, capsys):
    rc = edarm_main(["demo", "--port", "sim://pytest-demo-cli?seed=2", "--out", str(tmp_path), "--json"])
    out = json.loads(capsys.readouterr().out)
    assert rc == 0 and len(out["runs"]) == 16


def test_demo_files_get_the_usual_mode_not_mkstemps_0600(demo_result):
    import os

    out, _, _ = demo_result
    umask = os.umask(0)
    os.umask(umask)
    for name in ("metrics.json", "base.png", "base_adrc_single.csv"):
        assert (out / name).stat().st_mode & 0o777 == 0o666 & ~umask, name


def test_readme_demo_table_is_what_the_demo_prints(demo_result):
    """The README quotes rows of `make demo`'s table (sim://demo?seed=1): they must be the
    figures this code produces, not a stale copy."""
    import pathlib

    _, result, _ = demo_result
    printed = {" ".join(line.split()) for line in demo.table(result["runs"]).splitlines()}
    readme = (pathlib.Path(__file__).resolve().parents[2] / "README.md").read_text()
    block = readme.split("## What `make demo` shows", 1)[1].split("```", 2)[1]
    quoted = [
        " ".join(line.split()) for line in block.splitlines() if line.split() and line.split()[0] in demo.DEMO_JOINTS
    ]
    assert len(quoted) >= 4
    for row in quoted:
        assert row in printed, f"README row not in the demo's output: {row}"
