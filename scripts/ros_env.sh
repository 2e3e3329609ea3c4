# Sourced by the project's scripts: safe ROS 2 defaults for this machine, each overridable by the caller.
# Fast DDS would otherwise multicast discovery onto the real network interface.
export ROS_AUTOMATIC_DISCOVERY_RANGE="${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}"
export ROS_LOG_DIR="${ROS_LOG_DIR:-${XDG_CACHE_HOME:-$HOME/.cache}/tactile_skin/ros_log}"
export RMW_IMPLEMENTATION="${RMW_IMPLEMENTATION:-rmw_fastrtps_cpp}"
