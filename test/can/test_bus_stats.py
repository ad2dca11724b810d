"""Bus statistics: counters, dropped sum, frames per second over the interval."""

from hydrodrive_ros.can.bus_stats import BusStats


def test_counts_and_rate():
    now = [0.0]
    stats = BusStats(clock=lambda: now[0])
    stats.count("rx_frames", 500)
    stats.count("dropped_length")
    stats.count("dropped_checksum", 2)
    now[0] = 2.0
    assert stats.rate() == 250.0
    snap = stats.snapshot()
    assert snap["dropped"] == 3 and snap["frames_per_s"] == 250.0 and snap["rx_frames"] == 500
    now[0] = 2.1  # too soon: the previous rate holds
    stats.count("rx_frames", 1000)
    assert stats.rate() == 250.0
    now[0] = 3.0
    assert stats.rate() == 1000.0
