"""Fixtures of the in-process node tests: one rclpy context per module on the module's DOMAIN."""

import pytest
import rclpy

from hydrodrive_ros.can.can_map import CanMap


@pytest.fixture(scope="module")
def ctx(request):
    """An initialised rclpy context on ``DOMAIN`` of the requesting test module (loopback only)."""
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=request.module.DOMAIN)
    yield context
    rclpy.shutdown(context=context)


@pytest.fixture(scope="module")
def cmap():
    return CanMap()
