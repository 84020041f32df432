"""Fixed-point control path (firmware/core/controller_q.cpp, edarm_codegen.fixed_point):
the golden run replays bit for bit in Python, natively and on the Cortex-M3 model; accuracy
against the float64 reference; saturation at the extremes the config accepts."""

from __future__ import annotations

import dataclasses
import pathlib
import sys

import pytest

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
import fixed_point_replay as rp  # noqa: E402
from edarm_codegen import fixed_point as fp  # noqa: E402
from edarm_codegen import golden  # noqa: E402
from edarm_codegen.reference import ADRC  # noqa: E402

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))
from m3_unicorn import missing_tool  # noqa: E402


@pytest.fixture(scope="module")
def run():
    qg, ticks = rp.golden_inputs()
    return qg, ticks, rp.python_run(qg, ticks)


def first_mismatch(a, b):
    for k, (x, y) in enumerate(zip(a, b)):
        if x != y:
            return k, dict(zip(rp.OUT_FIELDS, x)), dict(zip(rp.OUT_FIELDS, y))
    return None


def test_native_replays_the_python_model_bit_for_bit(run, tmp_path, fw):
    fw.require_tool("g++", "g++")
    qg, ticks, expected = run
    got = rp.native_run(rp.build_native(tmp_path), qg, ticks)
    assert len(got) == len(expected) == 12000
    assert first_mismatch(got, expected) is None


def test_cortex_m3_replays_the_python_model_bit_for_bit(run, tmp_path):
    missing = missing_tool()
    if missing:
        pytest.skip(f"install {missing}")
    qg, ticks, expected = run
    got, _ = rp.m3_run(rp.m3_runner(rp.build_m3(tmp_path), qg), ticks)
    assert first_mismatch(got, expected) is None


def test_the_golden_run_exercises_every_branch(run):
    _, ticks, out = run
    flags = [o[-1] for o in out]
    assert any(f & 1 for f in flags) and any(f & 2 for f in flags)  # saturation, hold latch
    assert any(not f & 4 for f in flags) and any(f & 4 for f in flags)  # shaping raw steps, and done
    assert {t[1] for t in ticks} == set(rp.EVENTS.values())  # every event


def test_observer_tracks_the_float64_golden_run_within_a_hundredth_of_a_count():
    """The fixed-point ESO fed the golden run's measurements AND its applied drive (what the
    board feeds back): its estimate stays within 0.01 count (z1), 0.5 count/s (z2) and
    0.2 % of |z3| + 5 count/s^2 of the float64 reference's, over all 12 000 joint-ticks.
    (The law's drives: test_the_law_follows_the_float64_reference_along_the_golden_run.)"""
    gains = golden.load_gains(rp.REPO / "tests" / "golden" / "controller_run_gains.txt")
    ctl = {j: fp.QController(fp.quantize(c)) for j, c in gains.items()}
    worst = [0.0, 0.0, 0.0]
    n = 0
    for _k, j, event, r, y, u, z1, z2, z3, r_dot, r_ddot in golden.load_run(
        rp.REPO / "tests" / "golden" / "controller_run.csv"
    ):
        c = ctl[j]
        rq, yi = fp.to_q(r, fp.POS_Q), int(y)
        c.event(event, rq, yi)
        c.compute(rq, yi, fp.to_q(r_dot, fp.POS_Q), fp.to_q(r_ddot, fp.ACC_Q))
        if c.mode == ADRC:
            e = c.estimate()
            worst[0] = max(worst[0], abs(e[0] - z1))
            worst[1] = max(worst[1], abs(e[1] - z2))
            worst[2] = max(worst[2], abs(e[2] - z3) / (0.002 * abs(z3) + 5.0))
            n += 1
        c.commit(fp.to_q(u, fp.U_Q), yi)
    assert n > 5000
    assert worst[0] < 0.01 and worst[1] < 0.5 and worst[2] < 1.0, worst


def test_the_law_follows_the_float64_reference_along_the_golden_run():
    """Open loop along the golden run (its measurements), each controller fed the drive it
    computed itself: the fixed-point law's drive stays within 1e-3 of full scale of the float64
    reference law's, its shaped reference (tracking differentiator) within 1e-3 count, its
    observer position estimate within 0.01 count, and the hold latch engages and releases on
    exactly the same ticks."""
    from edarm_codegen.reference import ReferenceController

    gains = golden.load_gains(rp.REPO / "tests" / "golden" / "controller_run_gains.txt")
    q = {j: fp.QController(fp.quantize(c)) for j, c in gains.items()}
    f = {j: ReferenceController(c, float32=False, offset_form=True) for j, c in gains.items()}
    du = dr = dz = 0.0
    shaping = latch_ticks = 0
    for _k, j, event, r, y, _u, *_z, r_dot, r_ddot in golden.load_run(
        rp.REPO / "tests" / "golden" / "controller_run.csv"
    ):
        rq, yi = fp.to_q(r, fp.POS_Q), int(y)
        q[j].event(event, rq, yi)
        f[j].event(event, r, y)
        uq = q[j].compute(rq, yi, fp.to_q(r_dot, fp.POS_Q), fp.to_q(r_ddot, fp.ACC_Q))
        uf = f[j].compute(r, y, r_dot, r_ddot)
        du = max(du, abs(uq / 2.0**fp.U_Q - uf))
        if q[j].mode == ADRC:
            assert q[j].holding == f[j].holding and q[j].td_done == f[j].td_done
            latch_ticks += q[j].holding
            shaping += not q[j].td_done
            shaped_q = q[j].td_target / 2.0**fp.POS_Q + q[j].td_x1 / 2.0**fp.TD_Q
            dr = max(dr, abs(shaped_q - (f[j].td_whole + f[j].td_frac)))
            dz = max(dz, abs(q[j].estimate()[0] - f[j].z[0]))
        q[j].commit(uq, yi)
        f[j].commit(uf, y)
    assert shaping > 200 and latch_ticks > 1000
    assert du < 1e-3 and dr < 1e-3 and dz < 0.01, (du, dr, dz)


def _extreme_gains(**changes) -> fp.QGains:
    cfg = golden.load_config(golden.DEFAULT_CONFIG)
    gj = golden.GOLDEN_JOINTS[1]
    return fp.quantize(golden.golden_coefficients(cfg, dataclasses.replace(gj, overrides={**gj.overrides, **changes})))


@pytest.mark.parametrize("changes", [{}, {"b0": 1.6e7}, {"omega_o": 1900.0, "omega_c": 100.0}, {"b0": 1.0}])
def test_saturates_at_the_extremes_instead_of_wrapping(changes):
    """Full-range counts (the +-2^22 the formats accept), a huge step, a jump beyond the
    observer's per-tick range, and the largest b0 / w0 the design accepts: every state stays
    in int32 (saturated, never wrapped) and the drive stays within its limit with the sign of
    the error."""
    g = _extreme_gains(**changes)
    c = fp.QController(g)
    y = -fp.MAX_POSITION
    c.select(ADRC, fp.to_q(y, fp.POS_Q), y)
    r = fp.to_q(fp.MAX_POSITION, fp.POS_Q)
    for k in range(3000):
        u = c.compute(r, y, fp.I32_MAX if k % 2 else fp.I32_MIN, 0)
        assert -g.drive_limit <= u <= g.drive_limit
        c.commit(u, y)
        assert all(fp.I32_MIN <= v <= fp.I32_MAX for v in c.x + c.z)
        if k == 10:
            y = fp.MAX_POSITION  # a jump of 2^23 counts: clamped to MAX_DY in the observer
    # A profile-fed reference (r_dot != 0: no shaping) far away: full drive with the error's sign.
    for sign in (1, -1):
        c2 = fp.QController(g)
        c2.select(ADRC, 0, 0)
        assert c2.compute(fp.to_q(sign * 4.0e6, fp.POS_Q), 0, 1, 0) == sign * g.drive_limit
    # A raw step across the whole range goes through the tracking differentiator: it asks for
    # at most td_accel at first (the acceleration feed-forward, the error's sign), its states
    # stay in range over a long shaping with the joint stuck, and the drive never leaves its limit.
    for sign in (1, -1):
        c4 = fp.QController(g)
        y = -sign * fp.MAX_POSITION
        c4.select(ADRC, fp.to_q(y, fp.POS_Q), y)
        r = fp.to_q(sign * fp.MAX_POSITION, fp.POS_Q)
        u = c4.compute(r, y, 0, 0)
        assert 0 < sign * u <= g.drive_limit
        c4.commit(u, y)
        for _ in range(20000):
            u = c4.compute(r, y, 0, 0)
            assert -g.drive_limit <= u <= g.drive_limit
            c4.commit(u, y)
            assert abs(c4.td_v) < 1 << 50 and abs(c4.td_x1) <= (2 * fp.MAX_POSITION + 1) << 32
        assert sign * u == g.drive_limit  # stuck far from the target: the observer's z3 has saturated it


def _extreme_ticks() -> list[tuple]:
    """(slot, event, r, y, r_dot, r_ddot): the extremes above as one replay, on both slots: a
    full-range ADRC hold with int32-extreme velocity feed-forward and an observer jump beyond
    its per-tick range, a raw step across the whole range (tracking differentiator, stuck
    joint), PD at full range."""
    big, r_max = fp.MAX_POSITION, fp.to_q(fp.MAX_POSITION, fp.POS_Q)
    ticks = []
    for slot in (0, 1):
        ticks.append((slot, rp.EVENTS["adrc"], fp.to_q(-big, fp.POS_Q), -big, 0, 0))
        for k in range(600):
            y = -big if k < 10 else big
            ticks.append((slot, 0, r_max, y, fp.I32_MAX if k % 2 else fp.I32_MIN, fp.I32_MIN if k % 3 else fp.I32_MAX))
        ticks.append((slot, rp.EVENTS["adrc"], r_max, big, 0, 0))
        ticks += [(slot, 0, -r_max, big, 0, 0)] * 600
        ticks.append((slot, rp.EVENTS["pd"], -r_max, big, 0, 0))
        ticks += [(slot, 0, (-1) ** k * r_max, (-1) ** (k + 1) * big, 0, 0) for k in range(50)]
    return ticks


@pytest.mark.parametrize("changes", [{"b0": 1.6e7}, {"omega_o": 1900.0, "omega_c": 100.0}])
def test_native_and_cortex_m3_saturate_like_the_python_model_at_the_extremes(changes, tmp_path, fw):
    """The saturating paths (the M3 build's V-flag add/sub, the narrowing shifts, the clamps)
    replayed bit for bit against the Python model at the extremes the config accepts."""
    fw.require_tool("g++", "g++")
    qg = [_extreme_gains(**changes), _extreme_gains()]
    ticks = _extreme_ticks()
    expected = rp.python_run(qg, ticks)
    assert any(o[-1] & 1 for o in expected)  # the drive saturates
    assert any(abs(v) == fp.I32_MAX or v == fp.I32_MIN for o in expected for v in o[1:8])  # a state saturates
    assert first_mismatch(rp.native_run(rp.build_native(tmp_path), qg, ticks), expected) is None
    missing = missing_tool()
    if missing:
        pytest.skip(f"Cortex-M3 half: install {missing}")
    got, _ = rp.m3_run(rp.m3_runner(rp.build_m3(tmp_path), qg), ticks)
    assert first_mismatch(got, expected) is None


def test_designs_the_formats_cannot_hold_are_refused():
    with pytest.raises(fp.QuantizationError, match="b0"):
        _extreme_gains(b0=2.0e7)
    with pytest.raises(fp.QuantizationError, match="PD gain"):
        fp.pd_gain_q(2.5, 0.1)


def _sqrt_inputs() -> list[int]:
    import random

    rng = random.Random(15)
    edges = [
        0,
        1,
        2,
        3,
        4,
        5,
        (1 << 30) - 1,
        1 << 30,
        (1 << 32) - 1,
        1 << 32,
        (1 << 62) - 1,
        1 << 62,
        ((1 << 32) - 1) ** 2,
        ((1 << 32) - 1) ** 2 - 1,
        ((1 << 32) - 1) ** 2 + 1,
        (1 << 64) - 1,
    ]
    squares = [v for k in range(1, 32) for s in (rng.getrandbits(k) + 1,) for v in (s * s - 1, s * s, s * s + 1)]
    rand = [rng.getrandbits(rng.randint(1, 64)) for _ in range(400)]
    return [v for v in edges + squares + rand if 0 <= v < 1 << 64]


def test_integer_square_root_is_exact(tmp_path, fw):
    """fx::isqrt64 (the tracking differentiator's root) is floor(sqrt(n)) = math.isqrt, at the
    edges of its normalisation and the 64-bit range, natively and on the Cortex-M3 model."""
    import ctypes
    import math
    import struct as st

    fw.require_tool("g++", "g++")
    values = _sqrt_inputs()
    lib = ctypes.CDLL(str(rp.build_native(tmp_path)))
    q_in = (ctypes.c_uint64 * rp.BATCH).in_dll(lib, "q_sqrt_in")
    q_out = (ctypes.c_uint32 * rp.BATCH).in_dll(lib, "q_sqrt_out")
    n = ctypes.c_uint32.in_dll(lib, "q_n")
    got = []
    for start in range(0, len(values), rp.BATCH):
        chunk = values[start : start + rp.BATCH]
        for i, v in enumerate(chunk):
            q_in[i] = v
        n.value = len(chunk)
        lib.q_sqrt()
        got.extend(q_out[: len(chunk)])
    assert got == [math.isqrt(v) for v in values]
    if missing_tool():
        return
    qg, _ = rp.golden_inputs()
    m3 = rp.m3_runner(rp.build_m3(tmp_path), qg)
    got = []
    for start in range(0, len(values), rp.BATCH):
        chunk = values[start : start + rp.BATCH]
        m3.write("q_sqrt_in", b"".join(st.pack("<Q", v) for v in chunk))
        m3.write("q_n", st.pack("<I", len(chunk)))
        m3.call("q_sqrt", count=False)
        got.extend(st.unpack(f"<{len(chunk)}I", m3.read("q_sqrt_out", 4 * len(chunk))))
    assert got == [math.isqrt(v) for v in values]


def test_run_time_pd_gains_match_the_python_conversion(tmp_path, fw):
    fw.require_tool("g++", "g++")
    import ctypes

    qg, _ = rp.golden_inputs()
    lib = ctypes.CDLL(str(rp.build_native(tmp_path)))
    gains = (rp.QJointGains * rp.JOINT_SLOTS).in_dll(lib, "q_gains")
    gains[0] = rp.to_struct(qg[0])
    lib.q_init()
    pd = (ctypes.c_float * 3).in_dll(lib, "q_pd")
    ok = ctypes.c_int32.in_dll(lib, "q_pd_ok")
    for kp, td in ((0.008, 0.015), (0.0123456, 0.0371), (1.9, 0.001), (2.0, 0.0), (0.5, 0.01)):
        pd[0], pd[1], pd[2] = kp, td, 0.001
        lib.q_set_pd()
        c = fp.QController(qg[0])
        try:
            c.set_pd_gains(kp, td, 0.001)
            expected = 1
        except fp.QuantizationError:
            expected = 0
        assert ok.value == expected, (kp, td)
