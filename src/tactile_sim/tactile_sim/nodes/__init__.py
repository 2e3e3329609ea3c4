"""The ROS 2 nodes of tactile_sim. Their console scripts enter through the ``*_main`` functions
below, which hold SIGINT/SIGTERM before the node module's imports (tactile_common.stop_signals)."""

from tactile_common.stop_signals import console_entry

simulator_node_main = console_entry('tactile_sim.nodes.simulator_node:main')
