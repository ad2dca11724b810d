"""Plant model of one wheel: pump PWM, eq. 1 drive, backlash, eq. 3 encoder (no ROS)."""
