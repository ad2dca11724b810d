"""hydrodrive_ros: wheel-speed control of a hydrostatic drivetrain with sensor position backlash.

The package is a functional core (plain Python + numpy, no rclpy) and a thin ROS 2 shell
(``hydrodrive_ros.nodes``). See docs/architecture.md and docs/units_and_conventions.md.
"""
