"""Fixtures for the emulator tests (tests/sim)."""

import pathlib
import shutil
import sys

import pytest

# the shared protocol test client (tests/sim/sim_test_client.py); --import-mode=importlib
# does not put test folders on sys.path
sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))

_HERE = pathlib.Path(__file__).resolve().parent
_MISSING = [tool for tool in ("cc", "make", "g++") if shutil.which(tool) is None]


def pytest_collection_modifyitems(config, items):
    """The emulator compiles its plant (cc) and the firmware SIL (make, g++)."""
    if not _MISSING:
        return
    skip = pytest.mark.skip(
        reason=f"emulator tests need {', '.join(_MISSING)}: "
        "install gcc, g++ and make (Debian: apt-get install build-essential)"
    )
    for item in items:
        if _HERE in pathlib.Path(str(item.fspath)).resolve().parents:
            item.add_marker(skip)


from edarm_config import load_config  # noqa: E402  (after the compiler check above)
from hil_sim.params import load_params  # noqa: E402


@pytest.fixture(scope="session")
def robot_config():
    return load_config()


@pytest.fixture(scope="session")
def plant_params(robot_config):
    return load_params(joint_names=robot_config.joint_names)


@pytest.fixture
def sim_port(request):
    """Factory: open sim://<unique name>?<query> with an unmodified pyserial call; every
    board made here is discarded after the test (the SIL has a few static slots)."""
    import serial

    import hil_sim.protocol_sim as protocol_sim

    names = []

    def open_port(query="", timeout=0.2, name=None):
        name = name or f"{request.node.name}-{len(names)}".replace("[", "-").replace("]", "")
        names.append(name)
        url = f"sim://{name}" + (f"?{query}" if query else "")
        return serial.serial_for_url(url, timeout=timeout)

    yield open_port
    for name in names:
        protocol_sim.discard(name)
