# The tactile stack on the official ROS 2 Jazzy image (Ubuntu 24.04 noble, Python 3.12).
#   docker build -f docker/Dockerfile -t tactile-skin .      (from the repository root)
FROM ros:jazzy

SHELL ["/bin/bash", "-o", "pipefail", "-c"]
# Noble's Python is "externally managed" (PEP 668): the few pip-only packages go in anyway.
ENV PIP_BREAK_SYSTEM_PACKAGES=1 \
    PYTHONUNBUFFERED=1 \
    ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST

WORKDIR /ws
COPY src/ /ws/src/

# apt packages through the package.xml keys. PyWavelets has no rosdep key (not in
# ros/rosdistro rosdep/python.yaml) and python3-numba resolves on Ubuntu bionic/focal only, so
# both are installed by their Ubuntu names; rosbags, mcap and trimesh come from pip.
RUN apt-get update \
 && rosdep update --rosdistro "$ROS_DISTRO" \
 && rosdep install --from-paths src --ignore-src -y --rosdistro "$ROS_DISTRO" \
 && apt-get install -y --no-install-recommends python3-pip python3-pywt python3-numba \
 && pip install --no-cache-dir rosbags==0.11.9 mcap==1.6.0 mcap-ros2-support==0.6.0 \
        trimesh==5.2.4 foxglove-sdk==0.30.3 \
 && rm -rf /var/lib/apt/lists/*

RUN . "/opt/ros/$ROS_DISTRO/setup.sh" \
 && colcon build --event-handlers console_cohesion+ \
 && rm -rf build log

COPY docker/ros_entrypoint.sh /ros_entrypoint.sh
RUN chmod +x /ros_entrypoint.sh
ENTRYPOINT ["/ros_entrypoint.sh"]
CMD ["ros2", "run", "tactile_common", "tactile", "demo"]
