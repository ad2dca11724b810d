import json

import numpy as np
import pytest

from hydrodrive_ros.analysis.bode import bode


@pytest.fixture(scope="module")
def result(system):
    return bode(system.wheels["wheel_1"], system.control, omegas_rad_s=[0.1, 0.3, 1.0, 2.0, 5.0, 10.0],
                encoder=system.encoder)


def test_shape_and_keys(result):
    data = json.loads(json.dumps(result.to_json()))
    for key in ("omega_rad_s", "gain_db", "phase_deg"):
        assert len(data[key]) == 6 and all(isinstance(x, float) for x in data[key])
    assert data["omega_rad_s"] == [0.1, 0.3, 1.0, 2.0, 5.0, 10.0]


def test_follows_slow_setpoints_and_rolls_off(result):
    assert abs(result.gain_db[0]) < 1.0 and abs(result.phase_deg[0]) < 10.0  # feedforward + integrator
    assert result.gain_db[-1] < -6.0 and result.phase_deg[-1] < -60.0  # eq. 1 lag and delay


def test_sensor_blind_above_the_gap_frequency(result):
    # 1 m/s at 5 rad/s moves the wheel +-0.2 m: inside the 0.72 m gap, the encoder sees nothing,
    # the loop runs on feedforward and the response is a clean sinusoid
    assert np.isnan(result.measured_gain_db[-2]) and result.residual_ratio[-2] < 0.05
