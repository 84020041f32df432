"""`edarm-design plot` writes real PNGs (Agg backend, no display needed)."""

from codegen_helpers import DEFAULT_CONFIG, run_design


def test_plot_writes_step_and_bode_png(tmp_path):
    res = run_design("plot", DEFAULT_CONFIG, "-o", tmp_path / "plots", "--joint", "elbow")
    assert res.returncode == 0, res.stderr
    files = sorted(p.name for p in (tmp_path / "plots").iterdir())
    assert files == ["elbow_bode.png", "elbow_step.png"]
    for name in files:
        data = (tmp_path / "plots" / name).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000


def test_plot_unknown_joint_exit_2(tmp_path):
    res = run_design("plot", DEFAULT_CONFIG, "-o", tmp_path, "--joint", "tail")
    assert res.returncode == 2 and "--joint" in res.stderr and "tail" in res.stderr
    assert list(tmp_path.iterdir()) == [] or all(not p.name.endswith(".png") for p in tmp_path.iterdir())
