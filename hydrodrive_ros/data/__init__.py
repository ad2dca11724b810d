"""Data workflows on logged drivetrain data: log tables, identification, model discrepancy.

Pure Python + numpy (no rclpy): CSV, candump and rosbag2 logs all become one
:class:`~hydrodrive_ros.data.log_table.LogTable` on the 0.1 s sample grid.
"""
