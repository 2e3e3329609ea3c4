#!/bin/bash
# Source ROS 2 and the workspace overlay, then run the command (default: the demo).
set -e
source "/opt/ros/$ROS_DISTRO/setup.bash" --
source /ws/install/setup.bash --
exec "$@"
