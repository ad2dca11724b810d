"""Pump-command link: sender alive counters / duties; pump ECU timeout, counter and checksum checks."""

import numpy as np
import pytest

from hydrodrive_ros.can.can_map import CanMap, CommandFrame
from hydrodrive_ros.can.pump_link import CommandSender, PumpEcu


@pytest.fixture(scope="module")
def cmap():
    return CanMap()


def test_sender_quantises_and_counts(cmap):
    sender = CommandSender(cmap, 4)
    frames = sender.frames([1.0, -1.0, 0.5, float("nan")])
    decoded = [cmap.decode_message(f) for f in frames]
    assert [(d.duty_a, d.duty_b) for d in decoded] == [(255, 0), (0, 255), (128, 0), (0, 0)]
    assert [d.alive for d in decoded] == [0, 0, 0, 0]
    for k in range(1, 20):
        decoded = [cmap.decode_message(f) for f in sender.frames(np.full(4, -2.0))]
        assert all(d.alive == k % 16 and (d.duty_a, d.duty_b) == (0, 255) for d in decoded)


def ecu_frames(ecu, duty, alives, t0=0.0, period=0.1):
    return [ecu.receive(CommandFrame(0, duty, 0, a), t0 + k * period) for k, a in enumerate(alives)]


def test_ecu_applies_valid_commands_and_times_out():
    ecu = PumpEcu(1, timeout=0.3)
    assert ecu.command(0.0)[0] == 0.0 and ecu.pumps[0].status == "no command"
    assert all(ecu_frames(ecu, 255, [0, 1, 2]))
    assert ecu.command(0.2)[0] == 1.0
    assert ecu.command(0.5)[0] == 1.0  # 0.3 s after the last frame (t=0.2)
    assert ecu.command(0.51)[0] == 0.0
    assert ecu.pumps[0].status == "neutral: command timeout"


def test_repeated_counter_is_refused_every_time():
    ecu = PumpEcu(1)
    assert ecu_frames(ecu, 200, [5, 5, 5, 5]) == [True, False, False, False]
    assert ecu.command(0.35)[0] == 0.0
    assert ecu.pumps[0].status == "neutral: repeated alive counter"


def test_counter_jump_and_resync():
    ecu = PumpEcu(1, max_counter_jump=3)
    assert ecu_frames(ecu, 100, [0, 1, 4, 9, 10]) == [True, True, True, False, True]
    assert ecu.pumps[0].status == "ok"


def test_counter_wraps():
    ecu = PumpEcu(1)
    assert all(ecu_frames(ecu, 100, [14, 15, 0, 1]))


def test_bad_checksum_goes_neutral_at_once_then_resumes():
    ecu = PumpEcu(2)
    ecu.receive(CommandFrame(0, 100, 0, 0), 0.0)
    ecu.receive(CommandFrame(1, 0, 100, 0), 0.0)
    ecu.reject(0, "bad checksum")
    assert list(ecu.command(0.01)) == [0.0, pytest.approx(-100 / 255)]
    assert ecu.receive(CommandFrame(0, 100, 0, 2), 0.1)  # the frame after the bad one (counter 1)
    assert ecu.command(0.1)[0] == pytest.approx(100 / 255)


def test_both_solenoids_refused():
    ecu = PumpEcu(1)
    assert not ecu.receive(CommandFrame(0, 10, 10, 0), 0.0)
    assert ecu.command(0.0)[0] == 0.0


def test_silence_then_any_counter_starts_a_new_sequence():
    ecu = PumpEcu(1, timeout=0.3)
    ecu_frames(ecu, 50, [3, 4])
    assert ecu.receive(CommandFrame(0, 50, 0, 4), 1.0)  # the sender restarted after a pause
