"""Golden controller run (docs/design.md): fresh, covers what it must, and replayable in float32."""

import collections

import pytest

from codegen_helpers import DEFAULT_CONFIG, GOLDEN_CSV, GOLDEN_GAINS
from edarm_codegen import golden
from edarm_config import load_config


@pytest.fixture(scope="module")
def generated():
    cfg = load_config(DEFAULT_CONFIG)
    gains, rows = golden.generate(cfg)
    return cfg, gains, rows


@pytest.fixture(scope="module")
def committed():
    return golden.load_run(GOLDEN_CSV), golden.load_gains(GOLDEN_GAINS)


def test_committed_golden_files_are_fresh(generated):
    cfg, gains, rows = generated
    hint = "stale: run  .venv/bin/python -m edarm_codegen.golden -o tests/golden/controller_run.csv"
    assert GOLDEN_CSV.read_text() == golden.render_csv(rows), hint
    assert GOLDEN_GAINS.read_text() == golden.render_gains(gains, cfg), hint


def test_run_covers_spec_b(committed):
    rows, gains = committed
    assert {g.method for g in gains.values()} == {0, 1}  # a Tustin and a ZOH-current joint
    by_joint = collections.defaultdict(list)
    for row in rows:
        by_joint[row[1]].append(row)
    assert set(by_joint) == set(gains)
    frozen_all = []
    for j, jr in by_joint.items():
        assert len(jr) >= 5000
        assert [r[0] for r in jr] == list(range(len(jr)))
        events = [r[2] for r in jr if r[2] != "none"]
        assert events[:5] == ["adrc", "pd", "adrc", "pd", "off"] and events[5:] == ["adrc", "reset"]
        lim = gains[j].drive_limit
        assert sum(abs(abs(r[5]) - lim) < 1e-6 for r in jr) > 50, "saturation"  # lim as float32
        adrc_ticks = _ticks_in_mode(jr, "adrc")
        # The hold latch: a frozen, non-zero drive over runs of ticks at rest in the band
        # (the run's constant load needs drive to hold), and a fractional target among them.
        frozen = [
            a
            for a, b in zip(jr, jr[1:])
            if a[0] in adrc_ticks
            and b[0] in adrc_ticks
            and a[5] == b[5]
            and a[9] == 0.0
            and a[10] == 0.0
            and abs(a[3] - a[4]) < gains[j].hold_band_counts
        ]
        assert len(frozen) > 50 and any(r[5] != 0.0 for r in frozen), "hold latch"
        frozen_all += frozen
        assert sum(r[10] != 0.0 for r in jr) > 100, "acceleration feed-forward"
        assert all(r[4] == int(r[4]) for r in jr), "y is a whole count"
    assert any(r[3] != int(r[3]) for r in frozen_all), "fractional reference inside the hold band"


def _ticks_in_mode(rows, mode):
    current, ticks = "off", set()
    for r in rows:
        if r[2] in ("adrc", "pd", "off"):
            current = r[2]
        if current == mode:
            ticks.add(r[0])
    return ticks


def test_float32_offset_form_replay_matches_exactly(committed):
    """The run is the firmware's arithmetic (float32, offset observer update): replaying it the
    same way reproduces it to the printed digits."""
    rows, gains = committed
    res = golden.replay(rows, gains, float32=True, offset_form=True)
    assert res["u_ratio"] < 1e-2 and res["z_ratio"] < 1e-2, res


def test_float64_replay_stays_near_tolerance(committed):
    """The exact-arithmetic law stays within a few spec-B floors of the float32 firmware over the
    whole run (the difference is rounding a long hold leaves in the integrating mode)."""
    rows, gains = committed
    res = golden.replay(rows, gains, float32=False)
    assert res["u_ratio"] < 10.0 and res["z_ratio"] < 10.0, res


def test_float32_literal_update_exceeds_tolerance(committed):
    """Documents why: phi*x + gamma_y*y computed literally in float32 fails the same replay."""
    rows, gains = committed
    res = golden.replay(rows, gains, float32=True, offset_form=False)
    assert res["u_ratio"] > 5.0, res


def test_gains_file_round_trips(committed, generated):
    _, gains = committed
    _, gen_gains, _ = generated
    assert gains == gen_gains
