"""Config API (docs/config.md), the config hash, and bad-input handling of edarm-design."""

import dataclasses
import hashlib

import numpy as np
import pytest

from codegen_helpers import DEFAULT_CONFIG, default_text, edit_first, run_design
from edarm_config import ConfigError, load_config
from edarm_codegen.design import check_discrete_designs


@pytest.fixture(scope="module")
def cfg():
    return load_config(DEFAULT_CONFIG)


def write(tmp_path, text, name="robot.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_api_shape(cfg):
    assert cfg.schema == 1 and cfg.robot == "ED-7220C"
    assert cfg.joint_names == ("base", "shoulder", "elbow", "wrist_pitch", "wrist_roll", "gripper")
    assert cfg.board.sample_period_s == 0.001 and cfg.board.sample_rate_hz == 1000
    assert (cfg.geometry.d1_mm, cfg.geometry.a2_mm, cfg.geometry.a3_mm, cfg.geometry.d5_mm) == (385, 220, 220, 155)
    e = cfg.joint("elbow")
    assert e.encoder_range == (0, 3400) and e.unit == "deg" and e.controller == "adrc"
    assert e.adrc.omega_o > e.adrc.omega_c > 0 and e.adrc.method in ("tustin", "zoh_current")
    assert e.pd.ku == 0.01 and e.pd.kp == pytest.approx(0.008) and e.pd.td == pytest.approx(0.015)
    assert e.homing.timeout_ms == 20000 and e.supervisor.stall_ms == 300
    with pytest.raises(KeyError):
        cfg.joint("nose")
    with pytest.raises(dataclasses.FrozenInstanceError):
        cfg.joints[0].name = "x"  # frozen


def test_counts_conversion(cfg):
    base = cfg.joint("base")
    # Paper ch. 5.3: 1000 counts ≈ 20.7 degrees on the base.
    assert base.to_units(1000) - base.to_units(0) == pytest.approx(20.7, abs=0.05)
    assert base.counts_per_unit == pytest.approx(15000 / 310)
    assert base.to_counts(-155.0) == 0.0 and base.to_counts(155.0) == pytest.approx(15000.0)
    arr = np.array([-155.0, 0.0, 100.0])
    np.testing.assert_allclose(base.to_units(base.to_counts(arr)), arr)
    assert isinstance(base.to_counts(3.0), float)
    g = cfg.joint("gripper")
    assert g.unit == "mm" and g.to_units(1500) == pytest.approx(55.0)


def test_hash_is_stable_normalised_and_sensitive(tmp_path, cfg):
    assert len(cfg.config_hash) == 8 and int(cfg.config_hash, 16) >= 0
    assert load_config(DEFAULT_CONFIG).config_hash == cfg.config_hash
    # Comments, blank lines and number spelling do not change the hash...
    text = default_text()
    stripped = "\n".join(line.split("#")[0].rstrip() for line in text.splitlines() if line.split("#")[0].strip())
    stripped = stripped.replace("omega_o = 285.0", "omega_o = 2.85e2").replace("b0 = 47400.0", "b0 = 47_400")
    assert stripped != "\n".join(
        line.split("#")[0].rstrip() for line in text.splitlines() if line.split("#")[0].strip()
    )
    assert load_config(write(tmp_path, stripped)).config_hash == cfg.config_hash
    # ...any value does.
    changed = edit_first(text, r"^  hold_band_counts = 0\.5", "  hold_band_counts = 0.4")
    assert load_config(write(tmp_path, changed, "b.toml")).config_hash != cfg.config_hash


def test_hash_definition(cfg):
    """sha256 over the canonical JSON of the validated values, first 8 hex digits."""
    from edarm_config import config_hash_of

    h = config_hash_of({"b": 1.0, "a": [1, 2]})
    assert h == hashlib.sha256(b'{"a":[1,2],"b":1.0}').hexdigest()[:8]


BAD_INPUTS = [
    # (description, pattern, replacement, expected field, expected words in reason)
    ("missing field", r"^sample_period_s = .*\n", "", "board.sample_period_s", "missing"),
    ("unknown field", r"^\[board\]\n", "[board]\nsample_perod_s = 0.001\n", "board.sample_perod_s", "unknown"),
    ("wrong type", r"^sample_period_s = .*$", 'sample_period_s = "fast"', "board.sample_period_s", "expected a number"),
    ("bool for int", r"^  stall_ms = 300", "  stall_ms = true", "joint[0].supervisor.stall_ms", "integer"),
    ("NaN", r"^  omega_c = [0-9.]+", "  omega_c = nan", "joint[0].adrc.omega_c", "finite"),
    ("inf", r"^  b0 = [0-9.]+", "  b0 = inf", "joint[0].adrc.b0", "finite"),
    ("zero T", r"^sample_period_s = .*$", "sample_period_s = 0.0", "board.sample_period_s", "> 0"),
    ("negative omega_o", r"^  omega_o = [0-9.]+", "  omega_o = -150.0", "joint[0].adrc.omega_o", "> 0"),
    ("zero omega_c", r"^  omega_c = [0-9.]+", "  omega_c = 0", "joint[0].adrc.omega_c", "> 0"),
    ("negative b0", r"^  b0 = [0-9.]+", "  b0 = -5.0", "joint[0].adrc.b0", "> 0"),
    (
        "tustin rings",
        r'^  omega_o = [0-9.]+[^\n]*((?:\n.*)*?\n  method = )"[a-z_]+"',
        r'  omega_o = 2000.0\1"tustin"',
        "joint[0].adrc.omega_o",
        "rings",
    ),
    (
        "tustin rings past 2",
        r'^  omega_o = [0-9.]+[^\n]*((?:\n.*)*?\n  method = )"[a-z_]+"',
        r'  omega_o = 2500.0\1"tustin"',
        "joint[0].adrc.omega_o",
        "rings",
    ),
    (
        "omega_o not above omega_c",
        r"^  omega_c = [0-9.]+",
        "  omega_c = 400.0",
        "joint[0].adrc.omega_o",
        "above omega_c",
    ),
    (
        "soft limit outside encoder",
        r"^soft_limits = \[0, 3400\]",
        "soft_limits = [0, 3500]",
        "joint[2].soft_limits",
        "outside encoder_range",
    ),
    ("bad method", r'^  method = "[a-z_]+"', '  method = "euler"', "joint[0].adrc.method", "one of"),
    ("bad controller", r'^controller = "adrc"', 'controller = "pid"', "joint[0].controller", "one of"),
    ("duplicate motor", r'^motor = "E"', 'motor = "F"', "joint[1].motor", "already drives"),
    ("drive limit above 1", r"^  drive_limit = 1\.0", "  drive_limit = 1.5", "joint[0].adrc.drive_limit", "<= 1"),
    ("kp with ku", r"^  ku = 0\.01", "  ku = 0.01\n  kp = 0.5", "joint[0].pd.kp", "not both"),
    (
        "park outside soft limits",
        r"^  park_counts = 7500",
        "  park_counts = 16000",
        "joint[0].homing.park_counts",
        "outside soft_limits",
    ),
    ("TOML syntax", r"^schema = 1", "schema = ", "<toml>", ""),
]


@pytest.mark.parametrize("desc,pattern,repl,field,words", BAD_INPUTS, ids=[b[0] for b in BAD_INPUTS])
def test_bad_input_raises_config_error(tmp_path, desc, pattern, repl, field, words):
    p = write(tmp_path, edit_first(default_text(), pattern, repl))
    with pytest.raises(ConfigError) as info:
        load_config(p)
    msg = str(info.value)
    assert "\n" not in msg
    assert msg.startswith(f"{p}: {field}: "), msg
    assert words in msg


@pytest.mark.parametrize(
    "desc,pattern,repl,field,words",
    [
        b
        for b in BAD_INPUTS
        if b[0] in ("missing field", "NaN", "tustin rings", "soft limit outside encoder", "unknown field")
    ],
    ids=lambda v: v if isinstance(v, str) and " " in v else None,
)
def test_cli_bad_input_exit_2_header_untouched(tmp_path, desc, pattern, repl, field, words):
    p = write(tmp_path, edit_first(default_text(), pattern, repl))
    header = tmp_path / "edarm_gains.h"
    header.write_text("// previous header\n")
    before = header.stat()
    res = run_design("emit", p, "-o", header)
    assert res.returncode == 2
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"{p}: {field}: "), res.stderr
    assert header.read_text() == "// previous header\n"
    assert header.stat().st_mtime_ns == before.st_mtime_ns
    assert sorted(x.name for x in tmp_path.iterdir()) == ["edarm_gains.h", "robot.toml"]  # no temp left over


def test_cli_missing_file_exit_2(tmp_path):
    res = run_design("design", tmp_path / "nope.toml")
    assert res.returncode == 2
    assert res.stderr.strip().startswith(f"{tmp_path / 'nope.toml'}: <file>: cannot read")


@pytest.mark.parametrize(
    "pattern,repl,needle",
    [
        (r"^  omega_o = [0-9.]+", "  omega_o = 600.0", "omega_o*T = 0.6 > 0.5"),
        (r"^  omega_c = [0-9.]+", "  omega_c = 114.0", "omega_o/omega_c = 2.5 < 3"),
    ],
)
def test_doubtful_designs_warn_and_fail_the_margin(tmp_path, pattern, repl, needle):
    """load_config warns (the host and emulator still read the file); edarm-design refuses the
    design because it fails the stated robustness margin: exit 2 naming the joint, no header."""
    p = write(tmp_path, edit_first(default_text(), pattern, repl))
    assert any(needle in w for w in load_config(p).warnings)
    res = run_design("emit", p, "-o", tmp_path / "h.h")
    assert res.returncode == 2, res.stderr
    assert "joint[0].adrc (base)" in res.stderr and ("drive by" in res.stderr or "phase margin" in res.stderr)
    assert not (tmp_path / "h.h").exists()


def test_zoh_current_accepts_large_omega_t(tmp_path):
    """ZOH maps s = -ω0 to exp(-ω0T) in (0, 1) for any T: no Tustin-style ringing limit
    (only the closed-loop check and the warning apply)."""
    text = edit_first(default_text(), r'^  method = "[a-z_]+"', '  method = "zoh_current"')
    text = edit_first(text, r"^  omega_o = [0-9.]+", "  omega_o = 2500.0")
    cfg = load_config(write(tmp_path, text))
    assert cfg.joints[0].adrc.method == "zoh_current"
    assert any("omega_o*T = 2.5" in w for w in cfg.warnings)


def test_default_config_has_no_warnings(cfg):
    assert cfg.warnings == ()
    assert cfg.joints[0].adrc.omega_o * cfg.board.sample_period_s <= 0.5


@pytest.mark.parametrize(
    "pattern,repl,field,words",
    [
        (r"^  \[joint\.adrc\]\n", "", "joint[0].adrc", "missing field"),  # its keys would land in [[joint]]
        (r"^encoder_range = \[0, 15000\]", "encoder_range = [0, 15000, 3]", "joint[0].encoder_range", "two integers"),
        (r"^encoder_range = \[0, 15000\]", "encoder_range = [15000, 0]", "joint[0].encoder_range", "low < high"),
        (r'^name = "base"', 'name = "Base Joint"', "joint[0].name", "does not match"),
        (r"^schema = 1", "schema = 2", "schema", "reads schema 1"),
        (r"^telemetry_max_hz = 200", "telemetry_max_hz = 5000", "board.telemetry_max_hz", "sample rate"),
        (r"^sample_period_s = 0\.001", "sample_period_s = 0.0003", "board.sample_period_s", "whole number"),
        (
            r"^  peak_current_a = 3\.0",
            "  peak_current_a = 1.0",
            "joint[0].supervisor.peak_current_a",
            ">= overcurrent_a",
        ),
        (r"^  slow_cps = 100\.0", "  slow_cps = 5000.0", "joint[0].homing.slow_cps", "seek_cps"),
        (
            r"^  current_limit_a = 1\.8",
            "  current_limit_a = 2.5",
            "joint[0].supervisor.current_limit_a",
            "<= overcurrent_a",
        ),
        (r"^  peak_ms = 3", "  peak_ms = 0", "joint[0].supervisor.peak_ms", ""),
        # one count per tick^2 at 1 kHz: the profile player's half-step field would saturate
        (
            r"^  max_accel_cps2 = 20000\.0",
            "  max_accel_cps2 = 1000000.0",
            "joint[0].motion.max_accel_cps2",
            "1 count per tick^2",
        ),
    ],
)
def test_more_bad_inputs(tmp_path, pattern, repl, field, words):
    p = write(tmp_path, edit_first(default_text(), pattern, repl))
    with pytest.raises(ConfigError) as info:
        load_config(p)
    assert str(info.value).startswith(f"{p}: {field}: ") and words in str(info.value), str(info.value)


def test_seven_joints_refused(tmp_path):
    text = default_text()
    block = text[text.index('[[joint]]\nname = "gripper"') :]
    extra = block.replace('name = "gripper"', 'name = "spare"').replace('motor = "A"', 'motor = "G"')
    p = write(tmp_path, text + "\n" + extra)
    with pytest.raises(ConfigError, match=r": joint: at most 6 joints"):
        load_config(p)


def test_unstable_discrete_loop_refused_by_edarm_design(tmp_path):
    """ω0·T = 1.9 (< 2, so the fast analytic checks pass) with ωc = 600: the discretized
    loop is unstable. edarm-design checks the real matrices, exits 2, writes nothing."""
    text = edit_first(
        default_text(), r'^  omega_o = [0-9.]+[^\n]*((?:\n.*)*?\n  method = )"[a-z_]+"', r'  omega_o = 1900.0\1"tustin"'
    )
    text = edit_first(text, r"^  omega_c = [0-9.]+", "  omega_c = 600.0")
    p = write(tmp_path, text)
    load_config(p)  # the fast load (host, emulator) accepts it...
    with pytest.raises(ConfigError, match=r"joint\[0\]\.adrc\.omega_c: nominal discrete closed loop is unstable"):
        check_discrete_designs(load_config(p))
    res = run_design("emit", p, "-o", tmp_path / "h.h")
    assert res.returncode == 2 and "closed loop is unstable" in res.stderr
    assert not (tmp_path / "h.h").exists()


def test_input_debounce_samples_optional_with_the_dataclass_default(tmp_path):
    """The default lives in one place (BoardConfig); an explicit value overrides it."""
    import re

    from edarm_config.schema import BoardConfig

    text = default_text()
    without = re.sub(r"(?m)^input_debounce_samples\s*=.*\n", "", text)
    assert without != text
    assert load_config(write(tmp_path, without)).board.input_debounce_samples == BoardConfig.input_debounce_samples
    seven = re.sub(r"(?m)^input_debounce_samples\s*=\s*\d+", "input_debounce_samples = 7", text)
    assert load_config(write(tmp_path, seven, "seven.toml")).board.input_debounce_samples == 7
