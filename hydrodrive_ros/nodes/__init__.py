"""ROS 2 shell: rclpy nodes that only wire parameters, topics, timers and the bus to the core."""
