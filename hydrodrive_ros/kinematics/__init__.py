"""Vehicle kinematics, ROS-free: body twist <-> signed wheel speeds and steering (layouts),
reachable setpoints (limits) and wheel odometry with the sensor-gap correction (odometry)."""
