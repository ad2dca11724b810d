"""Closed-loop simulation, setpoint profiles, metrics and the demo's record and plots (no ROS)."""
