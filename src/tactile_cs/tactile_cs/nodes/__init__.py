"""The ROS 2 nodes of tactile_cs. Their console scripts enter through the ``*_main`` functions
below, which hold SIGINT/SIGTERM before the node module's imports (tactile_common.stop_signals)."""

from tactile_common.stop_signals import console_entry

compressor_node_main = console_entry('tactile_cs.nodes.compressor_node:main')
recovery_node_main = console_entry('tactile_cs.nodes.recovery_node:main')
