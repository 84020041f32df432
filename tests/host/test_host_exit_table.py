"""docs/cli.md's exit-code table is the measured one: every case is run (tests/host/exit_code_table.py)
and must exit with the documented code; the table in the doc must be what the run prints."""

import os
import pathlib
import sys

import pytest

pytest.importorskip("hil_sim.protocol_sim", reason="the emulator (hil_sim) is needed: make venv && make sil")
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import exit_code_table  # noqa: E402

DOC = pathlib.Path(__file__).resolve().parents[2] / "docs" / "cli.md"


def test_every_case_exits_as_documented_and_the_doc_has_the_measured_table():
    rows = exit_code_table.measure()
    wrong = [(case, documented, observed, last) for case, documented, observed, last in rows if documented != observed]
    assert not wrong, wrong
    assert exit_code_table.markdown(rows) in DOC.read_text(), (
        "docs/cli.md's exit-code table is stale: run .venv/bin/python tests/host/exit_code_table.py"
    )
