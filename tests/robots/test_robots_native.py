"""The compiled-kinematics build helper (edarm.robots.native) and the shared chain code of
kin_chain.h, held to the numpy SerialChain: FK, Jacobian, SVD, pseudo-inverses, angle wrapping
and solution evaluation over seeded random joints of every robot's chain (standard and
modified DH, revolute and prismatic joints)."""

from __future__ import annotations

import ctypes
import os
import shutil
import subprocess
import sys

import numpy as np
import pytest

from edarm.robots import comau_track, ed7220c, iik6, native, schunk_lwa
from edarm.robots.chain import DHLink, SerialChain, dls_pinv, evaluate_solutions, rot_x, transl, wrap_angle

if not (os.environ.get("CC") or shutil.which("cc") or shutil.which("gcc")):
    pytest.skip("the compiled kinematics need a C compiler: apt-get install gcc", allow_module_level=True)


def _tooled_chain():
    links = [
        DHLink(0.1, 0.3, 0.2, 0.1),
        DHLink(0.0, -1.2, 0.0, 0.0, kind="prismatic", qlim=(0.0, 0.5)),
        DHLink(0.3, 0.7, -0.1, -0.4),
    ]
    return SerialChain(
        links,
        "modified",
        base=transl(0.1, -0.2, 0.3) @ rot_x(0.4),
        tool=transl(0.0, 0.0, 0.05) @ rot_x(-0.2),
        name="tooled",
    )


CHAINS = {
    "schunk_lwa": schunk_lwa.make_chain(),
    "iik6": iik6.make_chain(),
    "comau_track": comau_track.make_chain(),
    "ed7220c": ed7220c.make_chain(),
    "tooled": _tooled_chain(),
}


@pytest.fixture(scope="module", params=sorted(CHAINS))
def pair(request):
    ch = CHAINS[request.param]
    return ch, native.ChainLib(ch)


def test_fk_and_jacobian_equal_numpy(pair):
    ch, lib = pair
    Q = ch.random_q(np.random.default_rng(1), 500)
    T, J = lib.fk_jacobian(Q)
    T_np, J_np = ch.fk_jacobian(Q)
    assert np.abs(T - T_np).max() < 1e-14
    assert np.abs(J - J_np).max() < 1e-14
    assert np.abs(lib.fk(Q[3]) - ch.fk(Q[3])).max() < 1e-14


def test_singular_values_equal_lapack_including_singular_configurations(pair):
    ch, lib = pair
    rng = np.random.default_rng(2)
    Q = ch.random_q(rng, 300)
    Q[:50] = np.round(Q[:50] / (np.pi / 2)) * (np.pi / 2)  # axis-aligned: many singular
    J = ch.jacobian(Q)
    s = lib.singular_values(J)
    s_np = np.linalg.svd(J, compute_uv=False)
    # relative to the largest value: Jacobi and LAPACK agree to rounding, zeros included
    assert np.abs(s - s_np).max() <= 1e-13 * s_np[:, :1].max()
    if ch.name != "tooled":  # (its three joints have no axis-aligned singularity)
        assert (s_np[:, -1] < 1e-9).any(), "the singular set has no singular Jacobian: the test tests nothing"


def _svd(A):
    m, n = A.shape
    k = min(m, n)
    s, U, V = np.empty(k), np.empty((m, k)), np.empty((n, k))
    A = np.ascontiguousarray(A)
    vp = lambda x: ctypes.c_void_p(native.address(x))
    native.load("chain").kin_export_svd(vp(A), m, n, vp(s), vp(U), vp(V))
    return s, U, V


@pytest.mark.parametrize("shape", [(6, 7), (6, 6), (6, 5), (3, 5), (6, 3)])
def test_thin_svd_reconstructs_and_is_orthonormal(shape):
    rng = np.random.default_rng(3)
    for trial in range(20):
        A = rng.normal(size=shape)
        if trial % 4 == 0:  # rank deficient
            A[:, -1] = A[:, 0] * 2.0
        s, U, V = _svd(A)
        k = min(shape)
        assert np.all(np.diff(s) <= 0)
        assert s == pytest.approx(np.linalg.svd(A, compute_uv=False), abs=1e-13)
        assert U @ np.diag(s) @ V.T == pytest.approx(A, abs=1e-13)
        full = s > 1e-12  # vectors of zero singular values are arbitrary
        assert (V.T @ V)[np.ix_(full, full)] == pytest.approx(np.eye(k)[np.ix_(full, full)], abs=1e-13)
        assert (U.T @ U)[np.ix_(full, full)] == pytest.approx(np.eye(k)[np.ix_(full, full)], abs=1e-13)


def test_pinv_and_damped_inverse_equal_numpy():
    lib = native.load("chain")
    vp = ctypes.c_void_p
    native.bind(lib, "kin_export_pinv_apply", None, vp, ctypes.c_int, ctypes.c_int, ctypes.c_double, vp, vp)
    native.bind(
        lib,
        "kin_export_dls_apply",
        ctypes.c_double,
        vp,
        ctypes.c_int,
        ctypes.c_int,
        ctypes.c_double,
        ctypes.c_double,
        vp,
        vp,
        vp,
    )
    rng = np.random.default_rng(4)
    ch = CHAINS["comau_track"]
    for trial, q in enumerate(ch.random_q(rng, 60)):
        if trial % 3 == 0:
            q[4] = 0.0  # wrist singular: the damping is active
        J = np.ascontiguousarray(ch.jacobian(q))
        e = rng.normal(size=6)
        x = np.empty(7)
        lib.kin_export_pinv_apply(vp(native.address(J)), 6, 7, 1e-10, vp(native.address(e)), vp(native.address(x)))
        assert x == pytest.approx(np.linalg.pinv(J, rcond=1e-10) @ e, abs=1e-9)
        lam = ctypes.c_double()
        smin = lib.kin_export_dls_apply(
            vp(native.address(J)), 6, 7, 0.04, 0.04, vp(native.address(e)), vp(native.address(x)), ctypes.byref(lam)
        )
        Jd, smin_np, lam_np = dls_pinv(J, 0.04, 0.04)
        assert x == pytest.approx(Jd @ e, abs=1e-9)
        assert smin == pytest.approx(smin_np, abs=1e-12) and lam.value == pytest.approx(lam_np, abs=1e-9)


def test_wrap_equals_numpy_at_the_edges():
    x = np.array(
        [
            np.pi,
            -np.pi,
            3 * np.pi,
            -3 * np.pi,
            0.0,
            -0.0,
            1e-17,
            7.0,
            -7.0,
            2 * np.pi,
            np.nextafter(np.pi, 4),
            np.nextafter(-np.pi, -4),
            1e6,
            -1e6,
        ]
    )
    x = np.concatenate([x, np.random.default_rng(5).uniform(-20, 20, 1000)])
    out = np.empty_like(x)
    lib = native.load("chain")
    lib.kin_export_wrap(ctypes.c_void_p(native.address(x)), len(x), ctypes.c_void_p(native.address(out)))
    assert np.array_equal(out, wrap_angle(x))


def test_evaluate_equals_numpy_evaluate_solutions(pair):
    ch, lib = pair
    rng = np.random.default_rng(6)
    for q in ch.random_q(rng, 40):
        T = ch.fk(q)
        # the exact joints, a duplicate 2π away, a near miss, a miss, NaN, out-of-limit twin
        cands = [
            q,
            q + 2 * np.pi * ~ch._prismatic,
            q + 1e-7,
            q + 0.3,
            np.full(ch.n, np.nan),
            q + np.where(ch._prismatic, 0.0, 4 * np.pi),
        ]
        mine = lib.evaluate(cands, T, 1e-6, 1e-6)
        ref = evaluate_solutions(ch, cands, T, 1e-6, 1e-6)
        assert len(mine) == len(ref) >= 1
        for a, b in zip(mine, ref):
            assert np.abs(a.q - b.q).max() < 1e-15
            assert a.within_limits == b.within_limits
            assert a.sigma_min == pytest.approx(b.sigma_min, rel=1e-9, abs=1e-13)
            assert a.manipulability == pytest.approx(b.manipulability, rel=1e-9, abs=1e-13)
            assert a.position_error == pytest.approx(b.position_error, abs=1e-15)
            assert a.orientation_error == pytest.approx(b.orientation_error, abs=1e-15)


def test_backend_choice():
    assert native.resolve_backend("numpy", "chain") == "numpy"
    assert native.resolve_backend("native", "chain") == "native"
    assert native.resolve_backend("auto", "chain") == "native"
    with pytest.raises(ValueError, match="backend must be one of"):
        native.resolve_backend("fast", "chain")
    with pytest.raises(native.NativeBuildError, match="no compiled-kinematics source nope.c"):
        native.resolve_backend("native", "nope")
    assert native.resolve_backend("auto", "nope") == "numpy"


def test_env_switch_forces_numpy(monkeypatch):
    monkeypatch.setenv("EDARM_KIN_NATIVE", "0")
    assert native.resolve_backend("auto", "chain") == "numpy"
    assert native.backend_note() == "numpy (EDARM_KIN_NATIVE=0)"


def _helper_in_subprocess(code, env_extra, tmp_path):
    env = {k: v for k, v in os.environ.items() if k not in ("CC", "EDARM_KIN_CACHE", "EDARM_KIN_NATIVE")}
    env.update(env_extra)
    return subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, cwd=tmp_path)


def test_builds_into_the_user_cache_and_reuses_it(tmp_path):
    cache = tmp_path / "cache"
    code = (
        "from edarm.robots import native; p = native.library_path('chain'); print(p); "
        "import ctypes; ctypes.CDLL(str(p))"
    )
    first = _helper_in_subprocess(code, {"EDARM_KIN_CACHE": str(cache)}, tmp_path)
    assert first.returncode == 0, first.stderr
    built = first.stdout.strip()
    assert built.startswith(str(cache)) and built.endswith(".so")
    # once built, no compiler is needed (an installed wheel on a machine without gcc keeps working)
    again = _helper_in_subprocess(code, {"EDARM_KIN_CACHE": str(cache), "CC": str(tmp_path / "no-such-cc")}, tmp_path)
    assert again.returncode == 0 and again.stdout.strip() == built, again.stderr
    assert not list(cache.glob(".kin_*")), "a temporary file was left behind"


def test_no_compiler_is_a_clear_error_and_auto_falls_back(tmp_path):
    code = (
        "from edarm.robots import native\n"
        "print(native.resolve_backend('auto', 'chain'))\n"
        "print(native.backend_note())\n"
        "native.load('chain')\n"
    )
    proc = _helper_in_subprocess(code, {"EDARM_KIN_CACHE": str(tmp_path / "empty"), "PATH": str(tmp_path)}, tmp_path)
    assert proc.returncode != 0
    out = proc.stdout.splitlines()
    assert out[0] == "numpy"
    assert "compiled code unavailable" in out[1] and "install gcc" in out[1]
    assert "NativeBuildError: the compiled kinematics need a C compiler: install gcc" in proc.stderr


def test_a_broken_source_names_the_file(tmp_path, monkeypatch):
    work = tmp_path / "src"
    work.mkdir()
    for f in native.NATIVE_DIR.glob("*.h"):
        shutil.copy(f, work)
    (work / "broken.c").write_text('#include "kin_chain.h"\nint broken(void) { return nope; }\n')
    monkeypatch.setattr(native, "NATIVE_DIR", work)
    monkeypatch.setenv("EDARM_KIN_CACHE", str(tmp_path / "cache"))
    with pytest.raises(native.NativeBuildError, match=r"compiling broken.c failed: .*nope"):
        native.library_path("broken")
    assert not list((tmp_path / "cache").glob("*")), "a failed build left a file behind"


@pytest.mark.parametrize("source", sorted(p.name for p in native.NATIVE_DIR.glob("*.c")))
def test_every_source_compiles_warning_free(source, tmp_path):
    cc = os.environ.get("CC") or shutil.which("cc") or shutil.which("gcc")
    proc = subprocess.run(
        [
            cc,
            *native.CFLAGS,
            "-Werror",
            f"-I{native.NATIVE_DIR}",
            str(native.NATIVE_DIR / source),
            "-o",
            str(tmp_path / "lib.so"),
            "-lm",
        ],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 0, proc.stderr
