"""b0 identification from a logged run, and the b0 robustness sweep."""

import dataclasses
import math
import random

import pytest

from codegen_helpers import DEFAULT_CONFIG, run_design
from edarm_codegen.identify import identify_b0
from edarm_codegen.simulate import DoubleIntegratorPlant


def synthetic_log(path, b0=37000.0, load=-1800.0, T=0.001, n=400, seed=7):
    """Open-loop pulses on a plant with known b0 and load, whole-count encoder."""
    rng = random.Random(seed)
    plant = DoubleIntegratorPlant(b0=b0, T=T, q=5000.0, quantize=True, disturbance=lambda t, q, v: load)
    lines = ["time,position,drive"]
    for k in range(n):
        u = 0.4 if (k // 50) % 2 == 0 else -0.3
        u += rng.uniform(-0.02, 0.02)
        lines.append(f"{k * T:.6f},{plant.measure():.0f},{u:.6f}")
        plant.step(u)
    path.write_text("\n".join(lines) + "\n")
    return path


def test_identify_recovers_b0_and_load(tmp_path):
    log = synthetic_log(tmp_path / "pulse.csv")
    res = run_design("identify", log, "--json")
    assert res.returncode == 0, res.stderr
    import json

    out = json.loads(res.stdout)
    assert out["b0"] == pytest.approx(37000.0, rel=0.02)
    assert out["load_cps2"] == pytest.approx(-1800.0, abs=150.0)
    assert out["rms_residual_counts"] < 0.5  # whole-count quantization only


def test_identify_exact_without_quantization():
    T = 0.002
    t = [k * T for k in range(100)]
    u = [math.sin(0.1 * k) for k in range(100)]
    plant = DoubleIntegratorPlant(b0=12345.0, T=T, q=1.0, v=3.0, disturbance=lambda *_: 50.0)
    q = []
    for uk in u:
        q.append(plant.measure())
        plant.step(uk)
    res = identify_b0(t, q, u)
    assert res.b0 == pytest.approx(12345.0, rel=1e-9)
    assert res.load_cps2 == pytest.approx(50.0, rel=1e-6) and res.v0 == pytest.approx(3.0, rel=1e-9)


@pytest.mark.parametrize(
    "content,needle",
    [
        ("x,position,drive\n0,1,0\n", "missing column(s) time"),
        ("time,position,drive\n" + "".join(f"{k},1,x\n" for k in range(20)), "line 2: expected numbers"),
        ("time,position,drive\n0,1,0\n1,2,0\n", "at least 10 samples"),
        ("time,position,drive\n" + "".join(f"{k % 5},1,0\n" for k in range(20)), "time: must increase"),
    ],
)
def test_identify_bad_log_exit_2(tmp_path, content, needle):
    p = tmp_path / "bad.csv"
    p.write_text(content)
    res = run_design("identify", p)
    assert res.returncode == 2
    assert len(res.stderr.strip().splitlines()) == 1 and needle in res.stderr and str(p) in res.stderr


def test_sweep_reports_instability_beyond_range():
    res = run_design("sweep", DEFAULT_CONFIG, "--joint", "base", "--ratios", "1", "6")
    assert res.returncode == 0, res.stderr
    rows = [line.split() for line in res.stdout.splitlines()[2:]]
    assert rows[0][:2] == ["1", "True"] and rows[1][:2] == ["6", "False"]


def relay_log(path, T=0.001, n=4000, d=0.3, lag_s=0.02, b0=20000.0):
    """Relay feedback on a joint with a first-order drive lag (motor electrical/mechanical
    time constant): it oscillates steadily, as a real joint does."""
    q, v, ud = 0.0, 0.0, 0.0
    lines = ["time,position,drive"]
    for k in range(n):
        y = math.floor(q + 0.5)
        u = d if y < 0 else -d
        lines.append(f"{k * T:.6f},{y:.0f},{u:.3f}")
        ud += (u - ud) * T / lag_s  # the drive reaches the joint through a lag
        a = b0 * ud - 5.0 * v  # light viscous damping
        q += v * T + 0.5 * a * T * T
        v += a * T
    path.write_text("\n".join(lines) + "\n")
    return path


def test_relay_autotune_matches_describing_function(tmp_path):
    """For G(s) = b0 / (s (s + c) (lag s + 1)) the relay oscillates where the phase is -180°;
    check Tu against that frequency and Ku against 1/|G| there (describing-function accuracy)."""
    import json

    import numpy as np

    res = run_design("relay", relay_log(tmp_path / "relay.csv"), "--json")
    assert res.returncode == 0, res.stderr
    out = json.loads(res.stdout)
    w = np.geomspace(1, 1000, 200000)
    G = 20000.0 / (1j * w * (1j * w + 5.0) * (0.02 * 1j * w + 1))
    i = np.argmin(np.abs(np.angle(G) + np.pi))
    assert out["tu"] == pytest.approx(2 * np.pi / w[i], rel=0.05)
    assert out["ku"] == pytest.approx(1 / abs(G[i]), rel=0.15)
    assert out["kp"] == pytest.approx(0.8 * out["ku"]) and out["td"] == pytest.approx(out["tu"] / 8)


def test_relay_refuses_log_without_switching(tmp_path):
    p = tmp_path / "flat.csv"
    p.write_text("time,position,drive\n" + "".join(f"{k * 0.001},0,0.2\n" for k in range(50)))
    res = run_design("relay", p)
    assert res.returncode == 2 and "never switches" in res.stderr


# ---------------------------------------------------------------- the one CSV schema, friction, refusals


def relay_record_csv(
    path, joint="shoulder", b0=36000.0, load=-7000.0, fc=4000.0, damping=25.0, T=0.001, n=1500, d=0.5, h=30.0, every=5
):
    """A relay experiment on q'' = b0*u + load - fc*sign(q') - damping*q', whole counts,
    logged every `every` ticks in the `edarm record` schema."""
    q, v, s = 1000.0, 0.0, 1.0
    lines = [f"t,tick,{joint}.pos,{joint}.ref,{joint}.drive"]
    for k in range(n):
        y = math.floor(q)
        if y - 1000 > h:
            s = -1.0
        elif y - 1000 < -h:
            s = 1.0
        u = s * d
        if k % every == 0:
            lines.append(f"{k * T:.4f},{k},{y},1000,{u:.4f}")
        for _ in range(10):  # finer plant integration
            a = b0 * u + load - fc * (1 if v > 0 else -1 if v < 0 else 0) - damping * v
            v += a * T / 10
            q += v * T / 10
    path.write_text("\n".join(lines) + "\n")
    return path


def test_identify_reads_the_record_schema_and_fits_friction(tmp_path):
    log = relay_record_csv(tmp_path / "relay.csv")
    res = run_design("identify", log, "--friction", "--json")
    assert res.returncode == 0, res.stderr
    import json

    out = json.loads(res.stdout)
    assert out["b0"] == pytest.approx(36000.0, rel=0.1)
    assert out["friction_drive"] == pytest.approx(4000.0 / 36000.0, abs=0.06)  # from 5 ms whole-count samples
    assert out["damping_per_s"] == pytest.approx(25.0, rel=0.3)


def test_identify_needs_the_joint_when_the_log_has_several(tmp_path):
    log = tmp_path / "two.csv"
    log.write_text("t,a.pos,a.ref,a.drive,b.pos,b.ref,b.drive\n" + "".join(f"{k},1,1,0,2,2,0\n" for k in range(20)))
    res = run_design("identify", log)
    assert res.returncode == 2 and "--joint" in res.stderr and "a, b" in res.stderr


@pytest.mark.parametrize("sign,needle", [(-1.0, "b0 = "), (0.0, "drive never exceeded")])
def test_identify_refuses_b0_not_positive_or_no_drive(tmp_path, sign, needle):
    """A reversed motor (b0 < 0) or a log without drive: exit 2, named, one line."""
    log = relay_record_csv(tmp_path / "bad.csv", b0=36000.0)
    lines = log.read_text().splitlines()
    out = [lines[0]]
    for line in lines[1:]:
        f = line.split(",")
        f[4] = f"{float(f[4]) * sign:.4f}"
        out.append(",".join(f))
    log.write_text("\n".join(out) + "\n")
    res = run_design("identify", log, "--joint", "shoulder")
    assert res.returncode == 2, res.stdout
    assert needle in res.stderr and "shoulder" in res.stderr and len(res.stderr.strip().splitlines()) == 1


def test_identify_refuses_a_poor_fit(tmp_path):
    rng = random.Random(3)
    log = tmp_path / "noise.csv"
    log.write_text(
        "t,j.pos,j.ref,j.drive\n"
        + "".join(f"{k * 0.005:.3f},{rng.randint(0, 40)},0,{rng.choice((-0.5, 0.5))}\n" for k in range(300))
    )
    res = run_design("identify", log)
    assert res.returncode == 2 and "poor fit" in res.stderr


def test_feasible_motion_leaves_nothing_when_the_load_needs_all_the_drive():
    from edarm_codegen.identify import Identification, feasible_motion

    light = Identification(
        b0=40000.0,
        load_cps2=-4000.0,
        v0=0.0,
        rms_residual_counts=0.1,
        samples=100,
        drive_span=0.5,
        friction_cps2=2000.0,
        damping_per_s=27.0,
        motion_counts=20.0,
    )
    heavy = dataclasses.replace(light, load_cps2=-36000.0)
    lim = feasible_motion(light, 24.0)
    assert 0.5 < lim["drive_left"] < 0.85 and 0 < lim["max_speed_cps"] < 0.8 * 40000 / 27
    assert feasible_motion(heavy, 24.0)["max_speed_cps"] == 0.0


# ---------------------------------------------------------------- the design rule


def test_tune_reproduces_the_default_config():
    """The default gains are the rule's output (edarm-design tune), not guesses."""
    import json

    res = run_design("tune", DEFAULT_CONFIG, "--json")
    assert res.returncode == 0, res.stderr
    for row in json.loads(res.stdout):
        c = row["configured"]
        assert (c["omega_c"], c["omega_o"], c["td_accel_cps2"]) == (
            row["omega_c"],
            row["omega_o"],
            row["td_accel_cps2"],
        )
        assert c["meets_margin"] and row["drive_per_count"] <= 1.0
        assert min(row["phase_margin_deg"].values()) >= 30.0


def test_a_larger_b0_gets_a_faster_loop():
    from edarm_codegen.design import choose_bandwidths
    from edarm_config import load_config

    j = load_config(DEFAULT_CONFIG).joint("shoulder")
    slow = choose_bandwidths(dataclasses.replace(j, adrc=dataclasses.replace(j.adrc, b0=20000.0)), 0.001)
    fast = choose_bandwidths(dataclasses.replace(j, adrc=dataclasses.replace(j.adrc, b0=80000.0)), 0.001)
    assert slow[0] < fast[0] and slow[1] == 5 * slow[0]
