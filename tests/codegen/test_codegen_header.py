"""The generated header: fresh, deterministic, self-contained, accepted by both compilers,
and holding exactly the designed numbers."""

import re
import shutil
import struct
import subprocess

import pytest

from codegen_helpers import DEFAULT_CONFIG, HEADER, REPO, run_design, run_design_subprocess
from edarm_config import load_config
from edarm_codegen.design import design_config
from edarm_codegen.header import f32, render_header

CXX_FLAGS = ["-std=c++11", "-Wall", "-Wextra", "-Werror", "-pedantic", "-Wdouble-promotion"]
ARM_FLAGS = [
    "-std=gnu++11",
    "-Os",
    "-mcpu=cortex-m3",
    "-mthumb",
    "-fno-exceptions",
    "-fno-rtti",
    "-Wall",
    "-Wextra",
    "-Werror",
    "-pedantic",
    "-Wdouble-promotion",
]


def test_committed_header_is_fresh(tmp_path):
    """Regenerate into a temp dir with the real command and compare bytes (stale header = fail)."""
    out = tmp_path / "edarm_gains.h"
    res = run_design_subprocess("emit", "config/ed7220c.toml", "-o", out)
    assert res.returncode == 0, res.stderr
    assert HEADER.exists(), "run: make header"
    assert out.read_bytes() == HEADER.read_bytes(), "firmware/core/generated/edarm_gains.h is stale: run make header"


def test_same_config_same_bytes(tmp_path):
    a, b = tmp_path / "a.h", tmp_path / "b" / "a.h"
    assert run_design("emit", DEFAULT_CONFIG, "-o", a).returncode == 0
    assert run_design("emit", DEFAULT_CONFIG, "-o", b).returncode == 0
    assert a.read_bytes() == b.read_bytes()
    assert render_header(load_config(DEFAULT_CONFIG)) == a.read_text()


def test_check_mode(tmp_path):
    out = tmp_path / "g.h"
    missing = run_design("emit", DEFAULT_CONFIG, "-o", out, "--check")
    assert missing.returncode == 1 and "missing" in missing.stderr and not out.exists()
    run_design("emit", DEFAULT_CONFIG, "-o", out)
    assert run_design("emit", DEFAULT_CONFIG, "-o", out, "--check").returncode == 0
    text = out.read_text()
    kp = f"{{ {float(load_config(DEFAULT_CONFIG).joints[0].adrc.omega_c) ** 2}f,"
    assert kp in text
    out.write_text(text.replace(kp, "{ 1.25f,", 1))
    stale = run_design("emit", DEFAULT_CONFIG, "-o", out, "--check")
    assert stale.returncode == 1 and "stale" in stale.stderr
    assert "{ 1.25f," in out.read_text()  # --check never writes


def test_header_is_self_contained_float_only():
    text = HEADER.read_text()
    assert re.findall(r"#include\s*<[^>]+>", text) == ["#include <stdint.h>"]
    assert "double" not in text
    cfg = load_config(DEFAULT_CONFIG)
    assert f'#define EDARM_CONFIG_HASH "{cfg.config_hash}"' in text
    assert f"kConfigHash = 0x{cfg.config_hash}u;" in text
    text.encode("ascii")


def test_float_literals_round_trip():
    for v in (0.001, 2e-5, 3375000.0, -2716.741923, 4.0248028e-7, 1.0, 0.0, 1e7, 123456.789):
        lit = f32(v)
        assert re.fullmatch(r"-?\d+\.\d+(e-?\d+)?f", lit), lit
        assert struct.pack("f", float(lit[:-1])) == struct.pack("f", v)


def _compiler(name):
    path = shutil.which(name)
    if path is None:
        pytest.skip(f"{name} not found: install {'g++' if name == 'g++' else 'gcc-arm-none-eabi'}")
    return path


PROBE = r"""
#include "edarm_gains.h"
#include <stdio.h>
int main() {
    using namespace edarm::gains;
    printf("hash %s %08lx joints %u T %.9g rate %u\n", EDARM_CONFIG_HASH, (unsigned long)kConfigHash,
           (unsigned)kJointCount, (double)kSamplePeriodS, (unsigned)kSampleRateHz);
    for (unsigned j = 0; j < kJointCount; ++j) {
        const JointConfig &c = kJoints[j];
        printf("%s %c %ld %ld %.9g %d %u %u", c.name, c.motor, (long)c.encoder_min, (long)c.encoder_max,
               (double)c.counts_per_unit, c.drive_polarity, (unsigned)c.initial_controller, (unsigned)c.adrc.method);
        const float *p = &c.adrc.eso.phi[0][0];
        for (int i = 0; i < 9; ++i) printf(" %.9g", (double)p[i]);
        for (int i = 0; i < 3; ++i) printf(" %.9g", (double)c.adrc.eso.gamma_u[i]);
        for (int i = 0; i < 3; ++i) printf(" %.9g", (double)c.adrc.eso.gamma_y[i]);
        for (int i = 0; i < 3; ++i) printf(" %.9g", (double)c.adrc.eso.lc[i]);
        printf(" %.9g %.9g %.9g %.9g %lu\n", (double)c.adrc.kp, (double)c.adrc.inv_b0, (double)c.pd.kd_discrete,
               (double)c.supervisor.peak_current_a, (unsigned long)c.homing.timeout_ms);
    }
    return 0;
}
"""


def _f(v):
    return struct.unpack("f", struct.pack("f", v))[0]


def test_host_gcc_compiles_and_holds_the_design(tmp_path):
    gxx = _compiler("g++")
    src = tmp_path / "probe.cpp"
    src.write_text(PROBE)
    exe = tmp_path / "probe"
    res = subprocess.run(
        [gxx, *CXX_FLAGS, "-I", str(HEADER.parent), str(src), "-o", str(exe)], capture_output=True, text=True
    )
    assert res.returncode == 0, res.stderr
    out = subprocess.run([str(exe)], capture_output=True, text=True, check=True).stdout.splitlines()
    cfg = load_config(DEFAULT_CONFIG)
    assert out[0] == f"hash {cfg.config_hash} {cfg.config_hash} joints 6 T 0.00100000005 rate 1000"
    for line, j, d in zip(out[1:], cfg.joints, design_config(cfg)):
        f = line.split()
        assert f[0] == j.name and f[1] == j.motor and int(f[3]) == j.encoder_range[1]
        assert _f(float(f[4])) == _f(j.counts_per_unit) and int(f[5]) == j.drive_polarity
        assert int(f[7]) == d.method_code
        nums = [_f(float(x)) for x in f[8:26]]
        want = list(d.eso.phi.ravel()) + list(d.eso.gamma_u) + list(d.eso.gamma_y) + list(d.eso.lc)
        assert nums == [_f(w) for w in want]
        assert _f(float(f[26])) == _f(d.kp) and _f(float(f[27])) == _f(d.inv_b0)
        assert _f(float(f[28])) == _f(d.pd_kd_discrete)
        assert int(f[30]) == j.homing.timeout_ms


def test_arm_gcc_compiles_header(tmp_path):
    gxx = _compiler("arm-none-eabi-g++")
    src = tmp_path / "use.cpp"
    src.write_text(
        '#include "edarm_gains.h"\n'
        "float first_phi(unsigned j) { return edarm::gains::kJoints[j].adrc.eso.phi[0][0]; }\n"
    )
    res = subprocess.run(
        [gxx, *ARM_FLAGS, "-I", str(HEADER.parent), "-c", str(src), "-o", str(tmp_path / "use.o")],
        capture_output=True,
        text=True,
    )
    assert res.returncode == 0, res.stderr


def test_header_for_a_variant_config_compiles(tmp_path):
    """A ZOH-current, PD-initial, 2-joint config also gives valid C++ (not just the default)."""
    gxx = _compiler("g++")
    text = (REPO / "config" / "ed7220c.toml").read_text()
    first_two = text[: text.index('[[joint]]\nname = "elbow"')]
    first_two = first_two.replace('method = "tustin"', 'method = "zoh_current"', 1)
    first_two = first_two.replace('controller = "adrc"', 'controller = "pd"', 1)
    cfg_path = tmp_path / "two.toml"
    cfg_path.write_text(first_two)
    gen = tmp_path / "gen"
    assert run_design("emit", cfg_path, "-o", gen / "edarm_gains.h").returncode == 0
    text_h = (gen / "edarm_gains.h").read_text()
    assert "kJointCount = 2;" in text_h and "kZohCurrent" in text_h and "kInitPd" in text_h
    src = tmp_path / "probe.cpp"
    src.write_text(PROBE)
    res = subprocess.run(
        [gxx, *CXX_FLAGS, "-I", str(gen), str(src), "-o", str(tmp_path / "p")], capture_output=True, text=True
    )
    assert res.returncode == 0, res.stderr
