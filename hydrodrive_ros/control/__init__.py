"""Wheel-speed controllers: eq. 2 sign estimate, eq. 4 observer, eq. 5 switching, feedforward + integral (no ROS)."""
