"""Fixtures for the host tests: the firmware's SIL library behind a fake port (host_silport)."""

import pathlib
import sys

import pytest

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))


@pytest.fixture(scope="session")
def sil_lib():
    try:
        from host_silport import load_sil

        return load_sil()
    except Exception as exc:  # build tools missing, or the firmware does not build
        pytest.skip(f"firmware SIL library unavailable ({exc}); install g++ and make, then `make sil`")


@pytest.fixture
def silport(sil_lib):
    from host_silport import SilPort

    ports = []

    def make(**kw):
        p = SilPort(sil_lib, **kw)
        ports.append(p)
        return p

    yield make
    for p in ports:
        p.close()


@pytest.fixture(autouse=True)
def _private_state_dir(tmp_path, monkeypatch):
    """The boot-id cache (edarm.arm) goes to a temp dir, never the user's ~/.cache."""
    monkeypatch.setenv("EDARM_STATE_DIR", str(tmp_path / "state"))
