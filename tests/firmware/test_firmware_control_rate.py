"""Control rate is configuration: a 10 kHz config is designed (omega_o*T checked), quantized
for the fixed-point path, built, and runs the emulator's lockstep benchmark without a fault."""

from __future__ import annotations

import json
import os
import pathlib
import subprocess
import sys

import pytest

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
import control_rate  # noqa: E402
from edarm_config import ConfigError, load_config  # noqa: E402
from edarm_codegen import fixed_point as fp  # noqa: E402
from edarm_codegen.design import check_discrete_designs, design_config  # noqa: E402
from edarm_codegen.reference import ControllerCoefficients  # noqa: E402


def test_10khz_design_is_checked_and_quantizes(tmp_path):
    cfg = load_config(control_rate.config_at(10000, None, tmp_path))
    check_discrete_designs(cfg)
    for d in design_config(cfg):
        assert abs(d.omega_o_T - d.omega_o * 1e-4) < 1e-12 and d.T == 1e-4
        q = fp.quantize(ControllerCoefficients.from_design(d))
        assert all(1 <= s <= fp.MAX_SHIFT for s in (*q.shift, q.law_shift))


def test_observer_too_fast_for_the_rate_is_refused(tmp_path):
    """w0*T beyond what the Tustin observer allows at 1 kHz (>= 2 rings): a clear error naming
    omega_o, and no header."""
    path = control_rate.config_at(1000, 2500.0, tmp_path, method="tustin")
    with pytest.raises(ConfigError, match="omega_o"):
        check_discrete_designs(load_config(path))
    out = tmp_path / "gains.h"
    proc = subprocess.run([str(control_rate.DESIGN), "emit", str(path), "-o", str(out)], capture_output=True, text=True)
    assert proc.returncode != 0 and "omega_o" in proc.stderr + proc.stdout
    assert not out.exists()


def test_10khz_firmware_steps_on_the_emulator(tmp_path, fw):
    """The 10 kHz build on the emulator (sim://, the default seed: deterministic): a 1000-count
    base step under ADRC settles without a fault, with the 1 kHz build's quality."""
    fw.require_tool("g++", "g++")
    config = control_rate.config_at(10000, None, tmp_path)  # the config's omega_o, w0*T 10x smaller
    lib = control_rate.build_sil(config, tmp_path)
    env = dict(os.environ, EDARM_SIL_LIB=str(lib))
    edarm = str(control_rate.REPO / ".venv" / "bin" / "edarm")
    proc = subprocess.run(
        [edarm, "--port", f"sim://?config={config}", "--config", str(config), "--json", "step", "base", "1000"],
        capture_output=True,
        text=True,
        env=env,
        timeout=600,
    )
    assert proc.returncode == 0, proc.stderr
    res = json.loads(proc.stdout)
    assert res["controller"] == "adrc" and res["delta_counts"] == 1000
    assert res["settling_time_s"] is not None and res["settling_time_s"] < 1.0
    assert res["overshoot_pct"] < 2.0
    assert abs(res["steady_state_error_counts"]) <= 1.0
