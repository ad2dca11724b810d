"""Fixtures of the data-workflow tests: the 10-minute excitation and simulated logs."""

import pytest

from hydrodrive_ros.data.experiment import excitation_for


@pytest.fixture(scope="session")
def ten_minutes():
    """(t, u, engine_rpm) of the paper's excitation, 600 s."""
    return excitation_for(600.0)
