import numpy as np

from hydrodrive_ros.control.switching import Mode, mode_gain, mode_limits, select_mode
from hydrodrive_ros.parameters import ControlParams


def test_eq5_cases():
    beta = np.array([0.5, 1.0, 1.5, 1.5, 1.5])
    r = np.array([1.0, 1.0, 1.0, -1.0, 0.0])
    assert select_mode(beta, r).tolist() == [Mode.SOFT, Mode.SOFT, Mode.STIFF_FORWARD, Mode.STIFF_REVERSE, Mode.SOFT]


def test_limits_and_gains():
    modes = np.array([Mode.SOFT, Mode.STIFF_FORWARD, Mode.STIFF_REVERSE])
    lo, hi = mode_limits(modes, 0.005)
    assert lo.tolist() == [-1.0, 0.005, -1.0] and hi.tolist() == [1.0, 1.0, -0.005]
    assert mode_gain(modes, ControlParams()).tolist() == [0.04, 0.16, 0.16]
