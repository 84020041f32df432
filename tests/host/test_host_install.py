"""The wheel, installed into a fresh venv and run from a folder outside the checkout:
`edarm-design design`, `edarm --port sim:// status` (the emulator compiles its SIL library
from the firmware sources shipped in the wheel, into a user cache), `edarm demo`, the three
tools' --version, `python -m edarm` / `python -m edarm_codegen`, LICENSE/SPDX/py.typed.

The wheel is built with pip (isolated build: setuptools comes from the package index). The
fresh venv gets the wheel itself with --no-deps; its third-party dependencies (numpy, scipy,
...) are borrowed from the test's own environment through a .pth line, so the test needs no
download of them - but nothing of edarm is importable from there (the checkout's editable
install is an import hook that a .pth path line does not activate), which the test checks.
"""

from __future__ import annotations

import os
import pathlib
import shutil
import subprocess
import sys
import sysconfig
import zipfile

import pytest

REPO = pathlib.Path(__file__).resolve().parents[2]
pytestmark = pytest.mark.slow


def _run(cmd, cwd, env, timeout=900):
    return subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout)


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    if not shutil.which("g++") and not shutil.which("c++"):
        pytest.skip("a C++ compiler is needed for the emulator's SIL library: apt-get install g++")
    root = tmp_path_factory.mktemp("install")
    dist = root / "dist"
    # Build from a clean copy of the project's files (tracked and new, not ignored): a
    # setuptools build/ folder left in the checkout would put stale files into the wheel.
    source = root / "source"
    listed = _run(
        ["git", "ls-files", "-z", "--cached", "--others", "--exclude-standard"], cwd=REPO, env=dict(os.environ)
    )
    if listed.returncode != 0:
        pytest.skip("the wheel test builds from the git checkout's file list: git is needed")
    for name in filter(None, listed.stdout.split("\0")):
        src = REPO / name
        if src.is_file():
            (source / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, source / name)
    proc = _run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "--quiet", "-w", str(dist), str(source)],
        cwd=root,
        env=dict(os.environ),
    )
    if proc.returncode != 0:
        pytest.fail(f"building the wheel failed:\n{proc.stdout}\n{proc.stderr}")
    [wheel] = list(dist.glob("edarm-*.whl"))
    venv = root / "venv"
    proc = _run([sys.executable, "-m", "venv", str(venv)], cwd=root, env=dict(os.environ))
    assert proc.returncode == 0, proc.stderr
    py = venv / "bin" / "python"
    proc = _run(
        [str(py), "-m", "pip", "install", "--quiet", "--no-deps", "--no-index", str(wheel)],
        cwd=root,
        env=dict(os.environ),
    )
    assert proc.returncode == 0, proc.stderr
    site = _run(
        [str(py), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"], cwd=root, env=dict(os.environ)
    ).stdout.strip()
    ours = sysconfig.get_paths()["purelib"]
    pathlib.Path(site, "borrowed_deps.pth").write_text(ours + "\n")
    home = root / "home"
    home.mkdir()
    work = root / "work"  # a folder outside the checkout, nothing in it
    work.mkdir()
    env = {k: v for k, v in os.environ.items() if not k.startswith(("EDARM_", "XDG_", "PYTHON", "VIRTUAL_ENV"))}
    env.update(HOME=str(home), PATH=f"{venv / 'bin'}{os.pathsep}{env.get('PATH', '')}", OPENBLAS_NUM_THREADS="1")
    return {"wheel": wheel, "venv": venv, "py": py, "work": work, "env": env, "home": home}


def test_wheel_contents(installed):
    names = zipfile.ZipFile(installed["wheel"]).namelist()
    assert any(n.endswith(".dist-info/licenses/LICENSE") or n.endswith(".dist-info/LICENSE") for n in names)
    for pkg in ("edarm", "edarm_codegen", "hil_sim", "edarm_config"):
        assert f"{pkg}/py.typed" in names
    assert "edarm_config/ed7220c.toml" in names
    assert "hil_sim/firmware/sil/edarm_sil.cpp" in names and "hil_sim/firmware/core/generated/edarm_gains.h" in names
    assert {"edarm/robots/native/kin_chain.h", "edarm/robots/native/lwa.c", "edarm/robots/native/iik6.c"} <= set(names)
    meta = next(n for n in names if n.endswith(".dist-info/METADATA"))
    text = zipfile.ZipFile(installed["wheel"]).read(meta).decode()
    assert "License-Expression: MIT" in text


def test_nothing_comes_from_the_checkout(installed):
    code = (
        "import edarm, edarm_codegen, hil_sim, edarm_config; "
        "print('\\n'.join(m.__file__ for m in (edarm, edarm_codegen, hil_sim, edarm_config)))"
    )
    proc = _run([str(installed["py"]), "-c", code], installed["work"], installed["env"])
    assert proc.returncode == 0, proc.stderr
    for line in proc.stdout.split():
        assert str(installed["venv"]) in line and str(REPO) not in line


def test_versions_and_module_entry_points(installed):
    env, work, py = installed["env"], installed["work"], str(installed["py"])
    from edarm_config.version import __version__

    for cmd, name in (
        ([py, "-m", "edarm", "--version"], "edarm"),
        ([py, "-m", "edarm_codegen", "--version"], "edarm-design"),
        (["edarm-sim", "--version"], "edarm-sim"),
        (["edarm", "--version"], "edarm"),
        (["edarm-design", "--version"], "edarm-design"),
    ):
        proc = _run(cmd, work, env)
        assert proc.returncode == 0 and proc.stdout.strip() == f"{name} {__version__}", (cmd, proc.stdout, proc.stderr)


def test_design_runs_on_the_shipped_config(installed):
    proc = _run(["edarm-design", "design"], installed["work"], installed["env"])
    assert proc.returncode == 0, proc.stderr
    assert "config hash" in proc.stdout and "base" in proc.stdout
    assert max(len(line) for line in proc.stdout.splitlines()) <= 100


def test_status_on_the_emulator_builds_the_sil_from_shipped_sources(installed):
    proc = _run(["edarm", "--port", "sim://", "status", "--json"], installed["work"], installed["env"])
    assert proc.returncode == 0, proc.stderr
    assert '"homed": true' in proc.stdout
    assert list((installed["home"] / ".cache" / "edarm-sim").glob("libedarm_sil-*.so"))


def test_compiled_kinematics_build_from_shipped_sources(installed):
    code = (
        "from edarm.robots import iik6, schunk_lwa; import numpy as np; "
        "s = schunk_lwa.LWASolver(backend='native'); q = np.full(7, 0.3); "
        "r = s.solve_within_limits(s.chain.fk(q), q); i = iik6.IIK6Solver(backend='native'); "
        "print(len(r.solutions), len(i.solve(i.chain.fk(np.full(6, 0.3))).solutions))"
    )
    proc = _run([str(installed["py"]), "-c", code], installed["work"], installed["env"])
    assert proc.returncode == 0, proc.stderr
    lwa_count, iik_count = map(int, proc.stdout.split())
    assert lwa_count == 8 and iik_count >= 2
    built = {p.name.split("-")[0] for p in (installed["home"] / ".cache" / "edarm" / "kin").glob("*.so")}
    assert built == {"libedarm_kin_lwa", "libedarm_kin_iik6"}


def test_demo_runs_from_the_wheel(installed):
    proc = _run(["edarm", "demo", "--out", "demo"], installed["work"], installed["env"], timeout=1800)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    assert (installed["work"] / "demo" / "metrics.json").exists()
