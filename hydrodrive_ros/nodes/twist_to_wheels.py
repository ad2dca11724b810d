"""``twist_to_wheels``: /cmd_vel in, wheel setpoints + steering out, wheel odometry on /odom.

A thin ROS shell over ``hydrodrive_ros.loop.twist_drive.TwistDrive`` (the decisions) and
``hydrodrive_ros.kinematics`` (the tractor's layout, geometry in config/hydrodrive.yaml):

* subscribes geometry_msgs/Twist on CMD_VEL; every ``sample_time`` s (node clock) publishes the
  guarded, limited wheel speeds on CMD_VEL_SETPOINT (JointState velocity, m/s, for the
  controller, where the per-wheel setpoint topics win) and the steering angles on
  STEERING_SETPOINT (JointState position, rad), once a twist has arrived;
* subscribes the controller's WHEEL_STATE and publishes nav_msgs/Odometry on ODOM (frame ids
  ``odom_frame`` -> ``base_frame``) and, without the sensor-gap correction, on ODOM_UNCORRECTED,
  one message per wheel state (the control rate), stamped with the wheel state's stamp;
* ``publish_tf``: also broadcasts odom -> base_link when tf2_ros is importable (it is not on PyPI).

    ros2 run hydrodrive_ros twist_to_wheels --ros-args --params-file config/hydrodrive.yaml
    python -m hydrodrive_ros.nodes.twist_to_wheels
"""

from __future__ import annotations

import math
import sys
from typing import Any

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Twist as TwistMsg
from nav_msgs.msg import Odometry
from rclpy.node import Node
from rclpy.time import Time
from sensor_msgs.msg import JointState

from hydrodrive_ros.kinematics.layouts import Twist, make_layout
from hydrodrive_ros.kinematics.odometry import OdometryState
from hydrodrive_ros.loop.control_loop import DiagnosticsThrottle, Status
from hydrodrive_ros.loop.setpoint_guard import GuardParams
from hydrodrive_ros.loop.twist_drive import TwistDrive
from hydrodrive_ros.nodes import topics
from hydrodrive_ros.nodes.node_parameters import Spec, declare, declare_kinematics, declare_system
from hydrodrive_ros.nodes.runner import run_node
from hydrodrive_ros.parameters import ParameterError

UNUSED_VARIANCE = 1e6  # z, roll, pitch of a planar odometry: not estimated


def _guard_specs() -> list[Spec]:
    d, b = GuardParams(), GuardParams.BOUNDS
    doc = {"max_speed": "m/s, limit of vx, vy and wz * yaw radius", "max_accel": "m/s^2, limit on twist changes",
           "setpoint_timeout": "s without /cmd_vel before the twist ramps to zero",
           "timeout_decel": "m/s^2, deceleration of that ramp"}
    return [Spec(name, float(getattr(d, name)), doc[name], max(b[name].lo, 1e-6), b[name].hi) for name in doc]


SPECS = [
    *_guard_specs(),
    Spec("odom_frame", "odom", "frame id of the odometry pose", read_only=True),
    Spec("base_frame", "base_link", "child frame id (the vehicle)", read_only=True),
    Spec("publish_tf", False, "broadcast odom -> base_link (needs tf2_ros)", read_only=True),
    Spec("diagnostics_period", 1.0, "s between /diagnostics messages when nothing changes", 0.05, 60.0),
]


def status_msg(status: Status) -> DiagnosticStatus:
    return DiagnosticStatus(level=bytes([status.level]), name=status.name, message=status.message,
                            values=[KeyValue(key=k, value=v) for k, v in status.values.items()])


def covariance6(p3: np.ndarray) -> list[float]:
    """Row-major 6x6 (x, y, z, roll, pitch, yaw) from a 3x3 (x, y, yaw) covariance."""
    out = np.diag([0.0, 0.0, UNUSED_VARIANCE, UNUSED_VARIANCE, UNUSED_VARIANCE, 0.0])
    index = [0, 1, 5]
    for i, a in enumerate(index):
        for j, b in enumerate(index):
            out[a, b] = p3[i, j]
    return [float(x) for x in out.ravel()]


def odometry_msg(state: OdometryState, stamp, frame: str, child: str) -> Odometry:
    msg = Odometry()
    msg.header.stamp = stamp
    msg.header.frame_id, msg.child_frame_id = frame, child
    pose = msg.pose.pose
    pose.position.x, pose.position.y = state.pose.x, state.pose.y
    pose.orientation.z, pose.orientation.w = math.sin(state.pose.yaw / 2), math.cos(state.pose.yaw / 2)
    msg.pose.covariance = covariance6(state.covariance)
    twist = msg.twist.twist
    twist.linear.x, twist.linear.y, twist.angular.z = state.twist.vx, state.twist.vy, state.twist.wz
    msg.twist.covariance = covariance6(state.twist_covariance)
    return msg


def wheel_values(msg: DiagnosticArray, names: list[str]) -> dict[str, dict[str, str]]:
    """Key/values per wheel of a wheel-state message (status name is the wheel or ends with it)."""
    out = {}
    for status in msg.status:
        wheel = next((n for n in names if status.name == n or status.name.endswith(f" {n}")
                      or status.name.endswith(n)), None)
        if wheel is not None:
            out[wheel] = {kv.key: kv.value for kv in status.values}
    return out


class TwistToWheelsNode(Node):
    """The node; ParameterError (one line) on a bad parameter."""

    def __init__(self, node_name: str = "twist_to_wheels", **kwargs: Any) -> None:
        super().__init__(node_name, **kwargs)
        try:
            system = declare_system(self)
            kinematics, odometry = declare_kinematics(self)
            self.p = declare(self, SPECS)
            missing = [w for w in kinematics.corner_wheels if w not in system.wheel_names]
            if missing:
                raise ParameterError(f"parameter kinematics.corner_wheels: {missing[0]!r} is not in wheel_names")
        except BaseException:
            super().destroy_node()
            raise
        self.layout = make_layout(kinematics)
        guard = GuardParams(**{k: self.p[k] for k in ("max_speed", "max_accel", "setpoint_timeout",
                                                      "timeout_decel")})
        backlash = [system.wheels[w].backlash for w in self.layout.wheel_names]
        self.drive = TwistDrive(self.layout, kinematics, odometry, guard, system.sample_time, backlash)
        self._prefix = f"{self.get_name()}: "
        self._received = False
        self._throttle = DiagnosticsThrottle()
        self.pub_wheels = self.create_publisher(JointState, topics.CMD_VEL_SETPOINT, topics.COMMANDS_QOS)
        self.pub_steering = self.create_publisher(JointState, topics.STEERING_SETPOINT, topics.COMMANDS_QOS)
        self.pub_odom = self.create_publisher(Odometry, topics.ODOM, topics.STATE_QOS)
        self.pub_raw = self.create_publisher(Odometry, topics.ODOM_UNCORRECTED, topics.STATE_QOS)
        self.pub_diag = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS, topics.STATE_QOS)
        self.create_subscription(TwistMsg, topics.CMD_VEL, self._on_twist, topics.COMMANDS_QOS)
        self.create_subscription(DiagnosticArray, topics.WHEEL_STATE, self._on_wheel_state, topics.STATE_QOS)
        self.tf = self._tf_broadcaster() if self.p["publish_tf"] else None
        self.timer = self.create_timer(system.sample_time, self._tick)
        self.get_logger().info(f"{kinematics.layout}, wheels {', '.join(self.layout.wheel_names)}, "
                               f"steering {', '.join(self.layout.steering_names)}")

    def _tf_broadcaster(self):
        try:
            from tf2_ros import TransformBroadcaster
        except ImportError:
            self.get_logger().warning("publish_tf: tf2_ros is not installed; publishing /odom only")
            return None
        return TransformBroadcaster(self)

    def _now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _on_twist(self, msg: TwistMsg) -> None:
        if self.drive.offer(Twist(msg.linear.x, msg.linear.y, msg.angular.z), self._now()):
            self._received = True

    def _tick(self) -> None:
        stamp = self.get_clock().now()
        result = self.drive.command(stamp.nanoseconds * 1e-9)
        if self._received:
            wheels = JointState(name=list(self.layout.wheel_names),
                                velocity=[float(v) for v in result.command.speeds])
            steering = JointState(name=list(self.layout.steering_names),
                                  position=[float(v) for v in result.command.steering])
            for msg, pub in ((wheels, self.pub_wheels), (steering, self.pub_steering)):
                msg.header.stamp = stamp.to_msg()
                pub.publish(msg)
        statuses = self.drive.statuses(self._prefix)
        if self._throttle.due(stamp.nanoseconds * 1e-9, statuses, self.p["diagnostics_period"]):
            diag = DiagnosticArray(status=[status_msg(s) for s in statuses])
            diag.header.stamp = stamp.to_msg()
            self.pub_diag.publish(diag)

    def _on_wheel_state(self, msg: DiagnosticArray) -> None:
        t = Time.from_msg(msg.header.stamp).nanoseconds * 1e-9
        states = self.drive.wheel_state(wheel_values(msg, list(self.layout.wheel_names)), t)
        if states is None:
            return
        corrected, raw = states
        frame, child = self.p["odom_frame"], self.p["base_frame"]
        self.pub_odom.publish(odometry_msg(corrected, msg.header.stamp, frame, child))
        self.pub_raw.publish(odometry_msg(raw, msg.header.stamp, frame, child))
        if self.tf is not None:
            self._send_tf(corrected, msg.header.stamp, frame, child)

    def _send_tf(self, state: OdometryState, stamp, frame: str, child: str) -> None:
        from geometry_msgs.msg import TransformStamped

        t = TransformStamped()
        t.header.stamp, t.header.frame_id, t.child_frame_id = stamp, frame, child
        t.transform.translation.x, t.transform.translation.y = state.pose.x, state.pose.y
        t.transform.rotation.z, t.transform.rotation.w = math.sin(state.pose.yaw / 2), math.cos(state.pose.yaw / 2)
        self.tf.sendTransform(t)


def main(args: list[str] | None = None) -> int:
    """Console entry ``twist_to_wheels``: run until SIGINT/SIGTERM, exit 0."""
    return run_node("twist_to_wheels", TwistToWheelsNode, args)


if __name__ == "__main__":
    sys.exit(main())
