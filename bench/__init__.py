"""Benchmarks of hydrodrive_ros: ``./run bench [--only NAME] [--json FILE]``."""
