import numpy as np

from hydrodrive_ros.control.sign_estimate import SignEstimator
from hydrodrive_ros.parameters import WheelParams

WHEEL = WheelParams(K=0.162, a=0.724, backlash=0.719)


def test_eq2_by_hand():
    est = SignEstimator([WHEEL])
    # H(z) z^-1 U: state s = a s + K (1 - a) u_prev
    assert est.update(np.array([0.0]))[0] == 0.0
    assert est.update(np.array([1.0]))[0] == 1.0       # s = 0.0447
    assert est.update(np.array([-0.1]))[0] == 1.0      # s = 0.724*0.0447 - 0.00447 = 0.0279
    signs = [est.update(np.array([-0.1]))[0] for _ in range(10)]
    assert signs[-1] == -1.0                           # s decays to -0.0162 over the samples


def test_reset_mask():
    est = SignEstimator([WHEEL, WHEEL])
    est.update(np.array([1.0, -1.0]))
    est.reset(np.array([True, False]))
    assert est.model.state[0] == 0.0 and est.update(np.zeros(2)).tolist() == [0.0, -1.0]
