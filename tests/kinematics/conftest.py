import pytest

from edarm.kinematics import load_kinematics
from edarm.trajectory import rate_limits_deg


@pytest.fixture(scope="session")
def kin():
    return load_kinematics()


@pytest.fixture(scope="session")
def limits(kin):
    """(vmax deg/s, amax deg/s²) per arm joint, from the config's counts limits."""
    return rate_limits_deg(kin)
