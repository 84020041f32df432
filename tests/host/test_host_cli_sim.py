"""End to end: every `edarm` command against the emulator (sim://, in-process, virtual time).

The same sim://NAME in one process is the same board, so commands run one after another
through edarm.cli.main() behave like a user typing them against one arm.
"""

import csv
import json

import pytest

from edarm.cli import main
from edarm_config.errors import EXIT_LINK, EXIT_OK, EXIT_REFUSED, EXIT_USAGE

pytest.importorskip("hil_sim.protocol_sim", reason="the emulator (hil_sim) is needed: make venv && make sil")


def run(capsys, *argv):
    rc = main(list(argv))
    out, err = capsys.readouterr()
    return rc, out, err


@pytest.fixture(scope="module")
def homed_board():
    """One emulated arm, homed once for the module (homing takes ~16 s of virtual time)."""
    from hil_sim import protocol_sim

    url = "sim://host-e2e?seed=7"
    assert main(["--port", url, "home"]) == 0
    yield url
    protocol_sim.discard("host-e2e")


def status(url):
    from edarm.arm import connect

    with connect(url) as arm:
        return arm.status()


def test_ports_lists_json(capsys):
    rc, out, _ = run(capsys, "ports", "--json")
    assert rc == EXIT_OK
    assert isinstance(json.loads(out), list)


def test_info_and_status_json(capsys, homed_board):
    rc, out, _ = run(capsys, "--port", homed_board, "info", "--json")
    info = json.loads(out)
    assert rc == 0 and info["config_matches"] and info["joints"][0] == "base"
    assert len(info["boot_id"]) == 8
    rc, out, _ = run(capsys, "--port", homed_board, "--json", "status")
    st = json.loads(out)
    assert rc == 0 and all(j["homed"] for j in st["joints"].values())
    rc, out, _ = run(capsys, "status", "--port", homed_board)  # --port after the command too
    assert rc == 0 and "base" in out and "homed" in out


def test_move_wait_ends_within_one_count(capsys, homed_board):
    rc, out, _ = run(capsys, "--port", homed_board, "move", "base=1000", "--wait", "--json")
    assert rc == EXIT_OK
    result = json.loads(out)
    assert abs(result["positions"]["base"] - 1000) <= 1
    assert abs(status(homed_board)["joints"]["base"]["position"] - 1000) <= 1


def test_move_in_degrees(capsys, homed_board):
    rc, out, _ = run(capsys, "--port", homed_board, "move", "elbow=10", "--deg", "--wait", "--json")
    assert rc == 0
    from edarm_config import load_config

    want = round(float(load_config().joint("elbow").to_counts(10.0)))
    assert json.loads(out)["targets"]["elbow"] == want
    assert abs(json.loads(out)["positions"]["elbow"] - want) <= 1


def test_move_outside_soft_limits_exits_2_and_leaves_the_arm(capsys, homed_board):
    before = status(homed_board)["joints"]["base"]
    rc, out, err = run(capsys, "--port", homed_board, "move", "base=15001", "--wait")
    assert rc == EXIT_USAGE
    assert "0..15000" in err and "soft limits" in err and len(err.strip().splitlines()) == 1
    after = status(homed_board)["joints"]["base"]
    assert after["target"] == before["target"] and abs(after["position"] - before["position"]) <= 1


def test_step_json_has_the_documented_keys(capsys, homed_board, tmp_path):
    png, csv_path = tmp_path / "step.png", tmp_path / "step.csv"
    rc, out, _ = run(
        capsys,
        "--port",
        homed_board,
        "step",
        "shoulder",
        "200",
        "--controller",
        "adrc",
        "--duration",
        "1.5",
        "--json",
        "--plot",
        str(png),
        "--csv",
        str(csv_path),
    )
    assert rc == 0
    m = json.loads(out)
    assert set(m) == {
        "joint",
        "controller",
        "delta_counts",
        "rise_time_s",
        "settling_time_s",
        "overshoot_pct",
        "steady_state_error_counts",
        "steady_state_error_pct",
    }
    assert m["joint"] == "shoulder" and m["controller"] == "adrc" and m["delta_counts"] == 200
    assert 0 < m["rise_time_s"] < m["settling_time_s"] < 1.5
    assert abs(m["steady_state_error_counts"]) <= 2  # ADRC: "almost zero"
    assert png.stat().st_size > 1000
    rows = list(csv.DictReader(open(csv_path)))
    assert set(rows[0]) == {"t", "position", "reference", "drive"} and len(rows) > 50


def test_pd_step_leaves_a_steady_state_error(capsys, homed_board):
    rc, out, _ = run(capsys, "--port", homed_board, "--json", "step", "elbow", "300", "--controller", "pd")
    assert rc == 0
    m = json.loads(out)
    assert m["controller"] == "pd" and abs(m["steady_state_error_counts"]) >= 3
    run(capsys, "--port", homed_board, "step", "elbow", "-300", "--controller", "adrc")


def test_record_writes_csv_and_plot(capsys, homed_board, tmp_path):
    out_csv, png = tmp_path / "rec.csv", tmp_path / "rec.png"
    rc, out, _ = run(
        capsys,
        "--port",
        homed_board,
        "record",
        "--duration",
        "0.5",
        "--rate",
        "50",
        "--csv",
        str(out_csv),
        "--plot",
        str(png),
        "--json",
    )
    assert rc == 0
    summary = json.loads(out)
    assert 20 <= summary["samples"] <= 30
    rows = list(csv.DictReader(open(out_csv)))
    assert "base.pos" in rows[0] and "gripper.drive" in rows[0]
    assert png.stat().st_size > 1000


def test_stop_estop_clear_and_refusal_exit_code(capsys, homed_board):
    assert run(capsys, "--port", homed_board, "stop")[0] == 0
    assert run(capsys, "--port", homed_board, "estop")[0] == 0
    assert "ESTOP" in status(homed_board)["board_faults"]
    rc, _, err = run(capsys, "--port", homed_board, "move", "base=2000")
    assert rc == EXIT_REFUSED and "E_ESTOP" in err
    assert run(capsys, "--port", homed_board, "clear", "--json")[0] == 0
    assert status(homed_board)["board_faults"] == []


def test_exit_code_usage_errors(capsys):
    assert run(capsys, "--port", "sim://host-usage", "move", "base")[0] == EXIT_USAGE
    assert run(capsys, "--port", "sim://host-usage", "move", "nosuchjoint=5")[0] == EXIT_USAGE
    rc, _, err = run(capsys, "move")  # argparse: missing JOINT=VALUE
    assert rc == EXIT_USAGE and "JOINT=VALUE" in err


def test_exit_code_link_failure(capsys, tmp_path):
    rc, _, err = run(capsys, "--port", str(tmp_path / "ttyACM9"), "status")
    assert rc == EXIT_LINK and "cannot open" in err


def test_exit_code_refused_when_not_homed(capsys):
    rc, _, err = run(capsys, "--port", "sim://host-fresh", "move", "base=1000")
    assert rc == EXIT_REFUSED and "E_NOT_HOMED" in err


def test_config_mismatch_refuses_motion_unless_forced(capsys, homed_board, tmp_path):
    from edarm_config import DEFAULT_CONFIG

    other = tmp_path / "other.toml"
    other.write_text(DEFAULT_CONFIG.read_text().replace("host_timeout_ms = 1000", "host_timeout_ms = 900"))
    rc, _, err = run(capsys, "--port", homed_board, "--config", str(other), "move", "base=1200")
    assert rc == EXIT_USAGE and "config hash" in err and "--force" in err
    rc, _, _ = run(capsys, "--port", homed_board, "--config", str(other), "--force", "move", "base=1200", "--wait")
    assert rc == 0


def test_warns_when_the_board_restarted_between_commands(capsys):
    from hil_sim import protocol_sim

    url = "sim://host-reboot"
    assert run(capsys, "--port", url, "info")[0] == 0
    protocol_sim.board("host-reboot").reset()  # reset button: position lost
    rc, out, err = run(capsys, "--port", url, "info", "--json")
    assert rc == 0 and "restarted" in err and "home again" in err
    assert json.loads(out)["reset_cause"] == "user"
    rc, _, err = run(capsys, "--port", url, "info")
    assert rc == 0 and "restarted" not in err  # warned once
    protocol_sim.discard("host-reboot")


def test_stream_refuses_bad_points_before_sending(homed_board):
    from edarm.arm import connect
    from edarm_config.errors import UsageError

    with connect(homed_board) as arm:
        fa0 = arm.status_raw().frames_applied
        too_fast = [(0.01, {"base": 7000}), (0.01, {"base": 7100})]  # 10,000 counts/s
        with pytest.raises(UsageError, match="speed limit"):
            arm.stream(too_fast)
        with pytest.raises(UsageError, match="setpoint 1: .*soft limits"):
            arm.stream([(0.01, {"base": 7000}), (0.01, {"base": -5})])
        with pytest.raises(UsageError, match="duration"):
            arm.stream([(0.0, {"base": 7000})])
        assert arm.status_raw().frames_applied == fa0  # nothing was sent
        here = arm.positions()["base"]
        summary = arm.stream([(0.01, {"base": here + i}) for i in range(1, 201)])
        assert summary["frames"] == 200 + summary["refused_probes"] and summary["retransmits"] == 0
        assert abs(arm.positions()["base"] - (here + 200)) <= 1
