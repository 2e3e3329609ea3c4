"""The ROS 2 nodes of tactile_classify. Their console scripts enter through the ``*_main`` functions
below, which hold SIGINT/SIGTERM before the node module's imports (tactile_common.stop_signals)."""

from tactile_common.stop_signals import console_entry

classifier_node_main = console_entry('tactile_classify.nodes.classifier_node:main')
