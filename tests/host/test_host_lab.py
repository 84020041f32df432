"""Lab tools: shell, scope, jog with a speed override, ctl/pd/relay, --json errors, plots by
file extension without touching the caller's matplotlib backend, the status table."""

import json
import os
import subprocess
import sys

import pytest

from edarm.cli import main
from edarm_config.errors import EXIT_USAGE

pytest.importorskip("hil_sim.protocol_sim", reason="the emulator (hil_sim) is needed: make venv && make sil")


def run(capsys, *argv):
    rc = main(list(argv))
    out, err = capsys.readouterr()
    return rc, out, err


@pytest.fixture
def homed(request):
    from hil_sim import protocol_sim

    name = f"lab-{request.node.name[:40]}".replace("[", "-").replace("]", "")
    yield f"sim://{name}?homed=1&seed=4"
    protocol_sim.discard(name)


def test_shell_plain_repl_has_a_connected_arm(tmp_path):
    script = (
        "print('JOINTS', sorted(arm.positions()))\n"
        "final = arm.move({'base': 7000}, wait=True)\n"
        "print('AT', final['base'])\n"
    )
    env = dict(os.environ, EDARM_STATE_DIR=str(tmp_path))
    proc = subprocess.run(
        [sys.executable, "-m", "edarm", "--port", "sim://", "shell", "--repl", "plain"],
        input=script,
        capture_output=True,
        text=True,
        env=env,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr
    assert "JOINTS ['base', 'elbow', 'gripper', 'shoulder', 'wrist_pitch', 'wrist_roll']" in proc.stdout
    at = int(proc.stdout.split("AT ")[1].split()[0])
    assert abs(at - 7000) <= 2
    assert "`arm` is connected to sim://" in proc.stderr  # the banner
    assert "leaving the shell: sent stop" in proc.stderr  # it moved, so leaving stops it


def test_shell_refuses_a_repl_that_is_not_installed(capsys, homed):
    try:
        import ptpython  # noqa: F401

        pytest.skip("ptpython is installed here")
    except ImportError:
        pass
    rc, _, err = run(capsys, "--port", homed, "shell", "--repl", "ptpython")
    assert rc == EXIT_USAGE and "not installed" in err


def test_scope_scrolls_the_last_window_of_telemetry(homed):
    from matplotlib.figure import Figure

    from edarm.arm import connect
    from edarm.scope import Scope

    with connect(homed) as arm:
        scope = Scope(arm, ["base"], rate_hz=50, window_s=1.0, figure=Figure())
        start = arm.positions()["base"]
        arm.move({"base": start - 600}, wait=False)
        for _ in range(60):  # 60 frames of 0.05 s = 3 s of board time
            scope.update()
        ax, ref, pos, drive = scope.lines["base"]
        xs, ys = pos.get_data()
        assert 40 <= len(xs) <= 60  # ~1 s at 50 Hz, the window
        assert xs[-1] - xs[0] <= 1.0 + 1e-9
        assert ax.get_xlim()[1] - ax.get_xlim()[0] == pytest.approx(1.0)
        assert abs(ys[-1] - (start - 600)) <= 3  # the move shows up
        assert len(scope.recorded) >= 140  # everything seen is kept for --csv
        scope.stop()
        scope.figure.savefig(os.devnull, format="png")


def test_scope_without_a_display_says_how_to_get_one(capsys, homed, monkeypatch):
    monkeypatch.setenv("MPLBACKEND", "Agg")
    import matplotlib

    monkeypatch.setattr(matplotlib, "get_backend", lambda: "agg")
    rc, _, err = run(capsys, "--port", homed, "scope", "--window", "2")
    assert rc == EXIT_USAGE and "no window to draw in" in err and "MPLBACKEND" in err


def test_jog_is_relative_and_the_speed_override_slows_it(capsys, homed):
    from edarm.arm import connect

    def timed_jog(*extra):
        with connect(homed) as arm:
            t0 = arm.clock()
        rc, out, err = run(capsys, "--port", homed, "jog", "base=-1200", "--wait", "--json", *extra)
        assert rc == 0, err
        with connect(homed) as arm:
            return json.loads(out), arm.clock() - t0

    with connect(homed) as arm:
        start = arm.status()["joints"]["base"]["target"]
    full, t_full = timed_jog()
    assert full["targets"]["base"] == start - 1200 and abs(full["positions"]["base"] - (start - 1200)) <= 2
    slow, t_slow = timed_jog("--speed", "0.25")
    assert slow["targets"]["base"] == start - 2400 and abs(slow["positions"]["base"] - (start - 2400)) <= 3
    assert t_slow > 2.5 * t_full  # a quarter of the speed limit: about 3-4x the time


def test_ctl_pd_relay(capsys, homed):
    rc, out, err = run(capsys, "--port", homed, "ctl", "elbow", "pd", "--json")
    assert rc == 0, err
    assert json.loads(out) == {"ok": True, "joint": "elbow", "controller": "pd", "previous": "adrc"}
    rc, out, err = run(capsys, "--port", homed, "pd", "elbow", "0.01", "0.02")
    assert rc == 0 and "kp=0.01" in out, err
    rc, out, err = run(capsys, "--port", homed, "relay", "elbow", "0.3", "4", "--json")
    assert rc == 0, err
    rc, out, _ = run(capsys, "--port", homed, "status", "--json")
    assert json.loads(out)["joints"]["elbow"]["controller"] == "relay"
    assert run(capsys, "--port", homed, "ctl", "elbow", "adrc")[0] == 0


def test_json_errors_are_an_object_on_stdout(capsys, homed):
    rc, out, err = run(capsys, "--port", homed, "move", "base=99999", "--json")
    assert rc == EXIT_USAGE
    doc = json.loads(out)
    assert doc["code"] == EXIT_USAGE and "soft limits" in doc["error"]
    rc, out, _ = run(capsys, "--json", "move")  # argparse errors too
    assert rc == EXIT_USAGE and json.loads(out)["code"] == EXIT_USAGE
    rc, out, _ = run(capsys, "--port", "sim://lab-fresh-json", "move", "base=1000", "--json")
    assert rc == 1 and json.loads(out)["board_code"] == "E_NOT_HOMED"


def test_json_floats_are_rounded(capsys, homed):
    rc, out, _ = run(capsys, "--port", homed, "status", "--json")
    assert rc == 0
    for token in out.replace(",", " ").split():
        if "." in token and token.replace(".", "").replace("-", "").isdigit():
            assert len(token.replace("-", "").replace(".", "").lstrip("0")) <= 10, token


def test_step_plot_honours_the_extension_and_leaves_the_backend_alone(capsys, homed, tmp_path):
    import matplotlib

    before = matplotlib.get_backend()
    rc, _, err = run(
        capsys,
        "--port",
        homed,
        "step",
        "elbow",
        "200",
        "--duration",
        "0.5",
        "--plot",
        str(tmp_path / "s.svg"),
        "--csv",
        str(tmp_path / "s.csv"),
    )
    assert rc == 0, err
    assert (tmp_path / "s.svg").read_text().lstrip().startswith(("<?xml", "<svg"))
    rc, _, err = run(
        capsys,
        "--port",
        homed,
        "record",
        "--duration",
        "0.3",
        "--csv",
        str(tmp_path / "r.csv"),
        "--plot",
        str(tmp_path / "r.pdf"),
    )
    assert rc == 0, err
    assert (tmp_path / "r.pdf").read_bytes().startswith(b"%PDF")
    assert matplotlib.get_backend() == before


def test_plots_have_plain_counts_and_legends(tmp_path):
    import numpy as np

    from edarm.arm import StepResult
    from edarm.plotting import plot_step

    t = np.linspace(0, 1, 200)
    res = StepResult(
        "base",
        "adrc",
        300,
        t,
        7501 + 300 * (1 - np.exp(-5 * t)),
        np.full_like(t, 7801),
        np.exp(-5 * t),
        {
            "delta_counts": 300,
            "rise_time_s": 0.4,
            "settling_time_s": 0.8,
            "overshoot_pct": 0.0,
            "steady_state_error_counts": 1.0,
        },
    )
    import matplotlib.figure

    saved = []
    real = matplotlib.figure.Figure.savefig

    def keep(self, *a, **k):
        saved.append(self)
        return real(self, *a, **k)

    matplotlib.figure.Figure.savefig = keep
    try:
        plot_step(str(tmp_path / "s.png"), res)
    finally:
        matplotlib.figure.Figure.savefig = real
    fig = saved[0]
    fig.canvas.draw()
    for ax in fig.axes:
        assert ax.get_legend() is not None
        assert ax.yaxis.get_offset_text().get_text() == ""  # 7500, not 1e3 + 7.5e3


def test_status_text_says_lost_when_the_homed_flag_is_gone():
    from edarm.status import format_status, homing_label

    assert homing_label("homed", True) == "homed"
    assert homing_label("homed", False) == "lost"
    assert homing_label("seeking", False) == "seeking"
    st = {
        "time_s": 1.0,
        "board_faults": [],
        "queue_used": 0,
        "queue_free": 64,
        "overruns": 0,
        "link": {"crc": 0},
        "joints": {
            "base": {
                "position": 7501,
                "position_units": 0.0,
                "unit": "deg",
                "target": 7501,
                "drive": 0.0,
                "controller": "adrc",
                "homing": "homed",
                "homed": False,
                "faults": ["ENCODER"],
            }
        },
    }
    line = format_status(st).splitlines()[2]
    assert "lost" in line and "ENCODER" in line and "homed " not in line


def test_joint_help_names_joints_and_units(capsys):
    with pytest.raises(SystemExit):
        main(["move", "--help"])
    out = " ".join(capsys.readouterr().out.split())
    assert "base (deg)" in out and "gripper (mm)" in out and "examples:" in out


def test_one_emulated_board_shared_by_several_commands(tmp_path):
    """`edarm-sim serve --tcp 127.0.0.1:0 --homed` + socket:// URL: state survives between
    edarm processes (each sim:// process would get a fresh board)."""
    import queue
    import threading

    env = dict(os.environ, EDARM_STATE_DIR=str(tmp_path), PYTHONUNBUFFERED="1")
    server = subprocess.Popen(
        [sys.executable, "-m", "hil_sim", "serve", "--tcp", "127.0.0.1:0", "--homed", "--quiet"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
    )
    try:
        box = queue.Queue()
        threading.Thread(target=lambda: box.put(server.stdout.readline()), daemon=True).start()
        url = box.get(timeout=180).strip()
        assert url.startswith("socket://127.0.0.1:"), server.stderr.read() if server.poll() is not None else url

        def edarm(*argv):
            proc = subprocess.run(
                [sys.executable, "-m", "edarm", "--port", url, *argv],
                capture_output=True,
                text=True,
                env=env,
                timeout=300,
            )
            assert proc.returncode == 0, proc.stderr
            return proc.stdout

        edarm("move", "base=6800", "--wait")
        st = json.loads(edarm("status", "--json"))
        assert st["joints"]["base"]["homed"] and abs(st["joints"]["base"]["position"] - 6800) <= 2
    finally:
        server.terminate()
        server.wait(timeout=30)
