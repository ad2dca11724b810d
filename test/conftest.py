"""Shared fixtures: the Table 1 wheels from config/hydrodrive.yaml."""

import pytest

from hydrodrive_ros.parameters import load_system


@pytest.fixture(scope="session")
def system():
    return load_system()


@pytest.fixture(scope="session")
def wheel1(system):
    return system.wheels["wheel_1"]
