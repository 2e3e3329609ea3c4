"""Shared pieces of the tactile skin stack: errors and JSON parsing (core), the ROS 2 glue (ros),
and the user tools for bags and the live graph (tools, io)."""

__version__ = "0.1.0"
