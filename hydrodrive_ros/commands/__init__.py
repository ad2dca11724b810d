"""Subcommands of the ``hydrodrive`` tool, one module each (see hydrodrive_ros.cli)."""
