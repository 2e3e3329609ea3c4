"""The library every node of the tactile skin stack uses: errors and JSON parsing (core), the ROS 2
glue (ros: the topic contract, QoS, conversions, parameters, diagnostics, the node main) and the
stop-signal handling of every entry point. It names no other package of the stack."""

__version__ = "0.1.0"
