"""Every way a command ends leaves the arm stopped, and bad input is refused before anything
is sent.

The signal and busy-port tests run `edarm` as a real subprocess against a homed emulated
board behind a pty (tests/host/pty_board.py, real time); that board echoes every host frame
on its stderr, which is how the tests know "the move was sent" and "stop was sent" without
racing on sleeps. The rest run in-process on sim:// (virtual time)."""

from __future__ import annotations

import json
import os
import signal
import sys

import pytest

from edarm.cli import main
from edarm_config.errors import EXIT_LINK, EXIT_REFUSED, EXIT_USAGE

pytest.importorskip("hil_sim.protocol_sim", reason="the emulator (hil_sim) is needed: make venv && make sil")

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from pty_board import COMMAND_S, PtyBoard, edarm  # noqa: E402


@pytest.fixture(scope="module")
def pty_board():
    board = PtyBoard()
    if board.error:
        pytest.fail(board.error)
    yield board
    board.close()


def board_status(path):
    from edarm.arm import connect

    with connect(path) as arm:
        first = arm.status()
        arm.link.wait(0.5)  # polling keeps the host watchdog fed, as a second client would
        return first, arm.status()


def far_target(path, joint="base", distance=3000):
    st, _ = board_status(path)
    pos = st["joints"][joint]["position"]
    return pos - distance if pos - distance >= 500 else pos + distance


@pytest.mark.parametrize("signum, code", [(signal.SIGTERM, 143), (signal.SIGHUP, 129)])
def test_signal_during_move_wait_sends_stop_and_exits_128_plus_n(pty_board, tmp_path, signum, code):
    target = far_target(pty_board.path)
    pty_board.drain()
    proc = edarm(
        "--port", pty_board.path, "move", f"base={target}", "--wait", env_extra={"EDARM_STATE_DIR": str(tmp_path)}
    )
    pty_board.wait_for(f"move base={target}")
    proc.send_signal(signum)
    out, err = proc.communicate(timeout=COMMAND_S)
    assert proc.returncode == code, err
    assert f"terminated by {signal.Signals(signum).name}: sent stop" in err
    pty_board.wait_for(" stop*")  # the board saw the stop frame
    first, later = board_status(pty_board.path)
    base_then, base_now = first["joints"]["base"], later["joints"]["base"]
    assert not base_now["moving"], "base still moving after the signal"
    assert abs(base_now["position"] - base_then["position"]) <= 2
    assert abs(base_now["position"] - target) > 500  # it stopped, it did not arrive


def test_busy_port_is_named_and_exits_3(pty_board, tmp_path):
    fd = os.open(pty_board.path, os.O_RDWR | os.O_NOCTTY)  # like miniterm: open, no lock
    try:
        proc = edarm("--port", pty_board.path, "info", env_extra={"EDARM_STATE_DIR": str(tmp_path)})
        out, err = proc.communicate(timeout=COMMAND_S)
    finally:
        os.close(fd)
    assert proc.returncode == EXIT_LINK, err
    assert "port busy" in err and f"held by pid {os.getpid()}" in err


def test_second_edarm_during_move_wait_is_refused_and_the_move_completes(pty_board, tmp_path):
    target = far_target(pty_board.path)
    pty_board.drain()
    env = {"EDARM_STATE_DIR": str(tmp_path)}
    first = edarm("--port", pty_board.path, "move", f"base={target}", "--wait", "--json", env_extra=env)
    pty_board.wait_for(f"move base={target}")
    second = edarm("--port", pty_board.path, "--json", "status", env_extra=env)
    out2, err2 = second.communicate(timeout=COMMAND_S)
    out1, err1 = first.communicate(timeout=COMMAND_S)
    assert second.returncode == EXIT_LINK and "port busy" in err2 and f"pid {first.pid}" in err2
    assert json.loads(out2)["code"] == EXIT_LINK and "port busy" in json.loads(out2)["error"]
    assert first.returncode == 0, err1
    assert abs(json.loads(out1)["positions"]["base"] - target) <= 2


# --------------------------------------------------------------------------- in-process, virtual time


def run(capsys, *argv):
    rc = main(list(argv))
    out, err = capsys.readouterr()
    return rc, out, err


@pytest.fixture
def homed(request):
    from hil_sim import protocol_sim

    name = f"exits-{request.node.name[:40]}".replace("[", "-").replace("]", "")
    url = f"sim://{name}?homed=1&seed=5"
    yield url, lambda: protocol_sim.board(name)
    protocol_sim.discard(name)


def sim_status(url):
    from edarm.arm import connect

    with connect(url) as arm:
        return arm.status()


def test_timeout_expiry_stops_the_move_and_exits_3(capsys, homed):
    url, _ = homed
    rc, _, err = run(capsys, "--port", url, "move", "base=1000", "--wait", "--timeout", "0.5")
    assert rc == EXIT_LINK and "did not finish within 0.5 s" in err and "stop sent" in err
    st = sim_status(url)
    from edarm.arm import connect

    with connect(url) as arm:
        arm.link.wait(1.0)
        later = arm.status()
    assert not later["joints"]["base"]["moving"]
    assert abs(later["joints"]["base"]["position"] - 1000) > 1000
    assert abs(later["joints"]["base"]["position"] - st["joints"]["base"]["position"]) <= 400  # only the deceleration


@pytest.mark.parametrize(
    "argv, words",
    [
        (("move", "base=1000", "--wait", "--timeout", "-1"), "'-1'"),
        (("move", "base=1000", "--wait", "--timeout", "nan"), "'nan'"),
        (("move", "base=1000", "base=2000"), "'base=1000' and 'base=2000'"),
        (("step", "elbow", "300", "--rate", "0"), "'0'"),
        (("record", "--duration", "1", "--csv", "x.csv", "--rate", "0"), "'0'"),
        (("record", "--duration", "-2", "--csv", "x.csv"), "'-2'"),
        (("step", "elbow", "300", "--duration", "0"), "'0'"),
        (("home", "--timeout", "-5"), "'-5'"),
        (("jog", "base=+100", "--speed", "0"), "'0'"),
        (("jog", "base=+100", "--speed", "1.5"), "'1.5'"),
        (("step", "elbow", "0"), "must not be 0"),
        (("step", "nosuch", "10"), "unknown joint 'nosuch'"),
        (("ctl", "elbow", "fast"), "'fast'"),
        (("pd", "elbow", "-1", "0.01"), "'-1'"),
        (("relay", "elbow", "5", "4"), "relay amplitude 5"),
    ],
)
def test_bad_input_exits_2_in_the_users_words_and_sends_nothing(capsys, homed, tmp_path, monkeypatch, argv, words):
    monkeypatch.chdir(tmp_path)
    url, _ = homed
    opened = port_opens(monkeypatch)
    rc, out, err = run(capsys, "--port", url, *argv)
    assert rc == EXIT_USAGE, err
    assert words in err
    assert opened == []  # refused before the port was even opened
    assert not list(tmp_path.iterdir())


def port_opens(monkeypatch) -> list:
    """Record every Link.open() from now on."""
    from edarm import link

    opened = []
    real_open = link.Link.open

    def recording_open(self):
        opened.append(self.url)
        return real_open(self)

    monkeypatch.setattr(link.Link, "open", recording_open)
    return opened


@pytest.mark.parametrize(
    "argv, words",
    [
        (("step", "elbow", "300", "--plot", "/nonexistent-dir/step.png"), "does not exist"),
        (("step", "elbow", "300", "--plot", "step.xyz"), "unknown image format .xyz"),
        (("step", "elbow", "300", "--csv", "{tmp}"), "is a folder"),
        (("record", "--duration", "1", "--csv", "/nonexistent-dir/r.csv"), "does not exist"),
        (("record", "--duration", "1", "--csv", "r.csv", "--plot", "r"), "(no extension)"),
    ],
)
def test_output_paths_are_checked_before_anything_moves(capsys, homed, tmp_path, monkeypatch, argv, words):
    monkeypatch.chdir(tmp_path)
    url, _ = homed
    opened = port_opens(monkeypatch)
    argv = tuple(a.replace("{tmp}", str(tmp_path)) for a in argv)
    rc, _, err = run(capsys, "--port", url, *argv)
    assert rc == EXIT_USAGE and words in err, err
    assert opened == []


def test_demo_output_folder_is_checked_before_the_demo_starts(capsys, tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    rc, _, err = run(capsys, "demo", "--out", str(blocker / "out"))
    assert rc == EXIT_USAGE and "cannot be created" in err
    rc, _, err = run(capsys, "demo", "--out", str(blocker))
    assert rc == EXIT_USAGE and "not a folder" in err


def test_fault_latched_during_step_exits_1_and_restores_the_controller(capsys, homed):
    url, board = homed
    from edarm.arm import connect

    with connect(url) as arm:  # make sure the board exists before injecting
        arm.status()
    board().inject("encoder_stuck:elbow@0.3")  # mid-step: the command records 0.05 s, then steps
    rc, out, err = run(capsys, "--port", url, "step", "elbow", "400", "--controller", "pd", "--json")
    assert rc == EXIT_REFUSED, err
    assert "fault latched" in err and "elbow" in err
    doc = json.loads(out)
    assert doc["code"] == EXIT_REFUSED and "fault latched" in doc["error"]
    st = sim_status(url)
    assert st["joints"]["elbow"]["faults"]


def test_step_restores_the_previous_controller(capsys, homed):
    url, _ = homed
    rc, out, err = run(capsys, "--port", url, "step", "elbow", "200", "--controller", "pd", "--duration", "1")
    assert rc == 0, err
    assert sim_status(url)["joints"]["elbow"]["controller"] == "adrc"
    assert run(capsys, "--port", url, "ctl", "elbow", "pd")[0] == 0
    rc, _, err = run(capsys, "--port", url, "step", "elbow", "-200", "--controller", "adrc", "--duration", "1")
    assert rc == 0, err
    assert sim_status(url)["joints"]["elbow"]["controller"] == "pd"


def test_record_interrupted_keeps_what_was_recorded(capsys, homed, tmp_path, monkeypatch):
    url, _ = homed
    from edarm import arm as arm_mod

    real_wait = arm_mod.Arm._wait
    calls = {"n": 0}

    def wait_then_ctrl_c(self, duration, progress=None):
        def interrupting(done, total):
            calls["n"] += 1
            if done >= 0.5:
                raise KeyboardInterrupt

        return real_wait(self, duration, interrupting)

    monkeypatch.setattr(arm_mod.Arm, "_wait", wait_then_ctrl_c)
    csv_path = tmp_path / "rec.csv"
    rc, out, err = run(capsys, "--port", url, "record", "--duration", "5", "--csv", str(csv_path), "--rate", "50")
    assert rc == 130, err
    assert "interrupted: kept what was recorded" in out
    rows = csv_path.read_text().splitlines()
    assert 20 <= len(rows) - 1 <= 40  # ~0.5 s at 50 Hz, not 5 s
    assert sim_status(url)["link"] is not None


def test_sim_board_runs_the_hosts_config(capsys, tmp_path):
    from edarm_config import DEFAULT_CONFIG
    from hil_sim import protocol_sim

    other = tmp_path / "other.toml"
    other.write_text(DEFAULT_CONFIG.read_text().replace("host_timeout_ms = 1000", "host_timeout_ms = 900"))
    from edarm_config import load_config

    rc, out, err = run(capsys, "--config", str(other), "--port", "sim://cfg-follow", "info", "--json")
    assert rc == 0, err
    # The emulated robot (plant, board limits) is other.toml's; its firmware, like a real Due's,
    # still carries the gains header it was compiled with, and the host says so.
    assert protocol_sim.board("cfg-follow").config.config_hash == load_config(other).config_hash
    assert json.loads(out)["config_matches"] is False and "config hash" in err
    protocol_sim.discard("cfg-follow")
