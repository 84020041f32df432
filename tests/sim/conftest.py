"""Fixtures for the emulator tests (tests/sim)."""

import pytest

from edarm_codegen.config import load_config
from hil_sim.params import load_params


@pytest.fixture(scope="session")
def robot_config():
    return load_config()


@pytest.fixture(scope="session")
def plant_params(robot_config):
    return load_params(joint_names=robot_config.joint_names)
