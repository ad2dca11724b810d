"""The core's ``Status`` (loop/control_loop) as a diagnostic_msgs/DiagnosticStatus."""

from __future__ import annotations

from diagnostic_msgs.msg import DiagnosticStatus, KeyValue

from hydrodrive_ros.loop.control_loop import Status


def status_msg(status: Status) -> DiagnosticStatus:
    return DiagnosticStatus(level=bytes([status.level]), name=status.name, message=status.message,
                            hardware_id=status.hardware_id,
                            values=[KeyValue(key=k, value=v) for k, v in status.values.items()])
