"""CAN side of hydrodrive_ros, pure Python (python-can + cantools, no rclpy).

can_map: the DBC-driven frame codec (J1939 EEC1 engine speed, encoder and pump-command frames,
checksum, alive counter); pulse_counter: rolling encoder counters to unsigned speed;
pump_link: both ends of the pump-command link (sender alive counter, pump-ECU checks);
bus_stats: frame counters and rates; connection: a python-can bus that reconnects;
candump: the ``candump -L`` log format.
"""
