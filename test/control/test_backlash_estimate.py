import numpy as np
import pytest

from hydrodrive_ros.control.backlash_estimate import BacklashEstimate
from hydrodrive_ros.parameters import GapAwareParams, WheelParams

WHEEL = WheelParams(K=0.162, a=0.724, backlash=0.7)


@pytest.mark.parametrize("plant", [0.5, 0.9])
def test_converges_within_10_percent_after_5_reversals(plant):
    est = BacklashEstimate([WHEEL], GapAwareParams())
    rng = np.random.default_rng(0)
    for _ in range(5):  # measurements with 2 cm of scatter
        est.update(np.array([plant + rng.normal(0.0, 0.02)]))
    assert abs(est.value[0] - plant) <= 0.1 * plant
    assert est.updates[0] == 5


def test_bounds_nan_and_reset():
    est = BacklashEstimate([WHEEL, WHEEL], GapAwareParams())
    for _ in range(50):
        est.update(np.array([10.0, -3.0]))
    assert est.value == pytest.approx([1.4, 0.175])  # 2 x and 0.25 x the configured 0.7 m
    held = est.value.copy()
    est.update(np.array([np.nan, np.inf]))
    assert est.value.tolist() == held.tolist() and np.isfinite(est.value).all()
    est.reset(np.array([True, False]))
    assert est.value == pytest.approx([0.7, 0.175]) and est.updates.tolist() == [0, 50]
