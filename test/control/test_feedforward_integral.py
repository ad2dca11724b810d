import pytest

from hydrodrive_ros.control.feedforward_integral import FeedforwardIntegral
from hydrodrive_ros.parameters import WheelParams

WHEEL = WheelParams(K=0.16, a=0.7, backlash=0.7)
OMEGA = 12.5  # K omega = 2 m/s per unit command


def make():
    return FeedforwardIntegral([WHEEL], omega_ref=OMEGA)


def test_feedforward_and_integral_by_hand():
    law = make()
    outs = [law.step(1.0, 0.0, OMEGA, 0.16, -1.0, 1.0)[0] for _ in range(4)]
    assert outs == pytest.approx([0.5, 0.66, 0.82, 0.98])  # r/(K omega) + sum k_i e


def test_schedule_scales_feedforward_and_feedback():
    law = make()
    law.integral[:] = 0.1
    assert law.step(1.0, 1.0, 2 * OMEGA, 0.16, -1, 1)[0] == pytest.approx(0.25 + 0.05)
    assert law.step(1.0, 1.0, 0.0, 0.16, -1, 1)[0] == 0.0  # no engine speed: no command


def test_anti_windup_stops_at_limit_and_recovers():
    law = make()
    for _ in range(20):
        u = law.step(1.0, 0.0, OMEGA, 0.16, -1.0, 1.0)[0]
    assert u == 1.0
    held = law.integral[0]
    assert held == pytest.approx(0.64)  # frozen once 0.5 + x reached the limit
    assert law.step(1.0, 2.0, OMEGA, 0.16, -1.0, 1.0)[0] == 1.0   # still saturated this sample
    assert law.step(1.0, 2.0, OMEGA, 0.16, -1.0, 1.0)[0] == pytest.approx(0.98)  # leaves at once


def test_lower_limit_of_stiff_mode():
    law = make()
    for _ in range(30):
        u = law.step(0.01, 1.0, OMEGA, 0.16, 0.005, 1.0)[0]
        assert u >= 0.005
    # feedforward 0.01 / 2 = 0.005 sits on the limit from the start: the integrator never winds
    assert law.integral[0] == 0.0
