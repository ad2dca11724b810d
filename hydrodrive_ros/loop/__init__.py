"""The control loop around the controller: setpoint guard, input health, open loop, ControlLoop (no ROS)."""
