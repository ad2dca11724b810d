"""The closed-loop demo (``./run demo``): setpoint schedule, recorder, plots (no rclpy here)
and the orchestration that runs plant_sim, can_bridge and controller together (``session``)."""
