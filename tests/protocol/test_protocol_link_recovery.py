"""The host's recovery on a noisy link does not amplify and applies every frame exactly once
(docs/protocol.md section 4). Deterministic: the emulator's noise is seeded and its clock
is virtual; the counts are transmissions, not times."""

from __future__ import annotations

import importlib.util
import pathlib

import pytest

BENCH = pathlib.Path(__file__).with_name("bench_link_recovery.py")


@pytest.fixture(scope="module")
def bench():
    pytest.importorskip("hil_sim.emulator", reason="the emulator package (make venv sil)")
    spec = importlib.util.spec_from_file_location("bench_link_recovery", BENCH)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.mark.parametrize(
    "fault,bound",
    [
        ("serial_corrupt,rate=0.01,dir=both", 2.2),
        ("serial_corrupt,rate=0.03,dir=rx", 3.3),
    ],
)
def test_seqless_crc_errors_do_not_amplify(bench, fault, bound):
    r = bench.run(600, fault, seed=3, name="recovery_test")
    assert r["applied"] == r["frames"], r  # exactly once: the board's own count
    assert r["crc_resends"] > 0, "the noise produced no seq-less error: the test shows nothing"
    assert r["sent"] <= bound * r["frames"], r


def test_the_old_rule_amplifies_where_the_new_one_does_not(bench):
    """The rule the spec replaced, on the same seeded noise: it costs clearly more."""
    fault = "serial_corrupt,rate=0.03,dir=rx"
    new = bench.run(600, fault, seed=3, name="recovery_new")
    old = bench.run(600, fault, seed=3, name="recovery_old", literal=True)
    assert old["applied"] == new["applied"] == 600
    assert old["sent"] > 1.5 * new["sent"], (old, new)
