"""The executor the node processes spin (runner.make_executor)."""

from __future__ import annotations

import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor

from hydrodrive_ros.nodes.runner import make_executor


@pytest.fixture()
def context():
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    yield ctx
    ctx.try_shutdown()


def test_events_executor_by_default(context, monkeypatch):
    """The pinned rclpy (Jazzy >= 7.1.4) has rclpy.experimental.EventsExecutor."""
    monkeypatch.delenv("HYDRODRIVE_EXECUTOR", raising=False)
    executor = make_executor(context)
    try:
        assert type(executor).__name__ == "EventsExecutor"
    finally:
        executor.shutdown()


def test_single_threaded_when_asked(context, monkeypatch):
    monkeypatch.setenv("HYDRODRIVE_EXECUTOR", "single")
    executor = make_executor(context)
    try:
        assert isinstance(executor, SingleThreadedExecutor)
    finally:
        executor.shutdown()
