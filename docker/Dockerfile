# The tactile stack on the official ROS 2 Jazzy image (Ubuntu 24.04 noble, Python 3.12): ROS and
# the Python packages from noble's apt through rosdep (the keys in each package.xml), the few
# pip-only ones at the versions of requirements/floor.txt.
#   docker build -f docker/Dockerfile -t tactile-skin .      (from the repository root)
FROM ros:jazzy

SHELL ["/bin/bash", "-o", "pipefail", "-c"]
# Noble's Python is "externally managed" (PEP 668): rosdep's pip keys need this to install at all.
ENV PIP_BREAK_SYSTEM_PACKAGES=1 \
    PYTHONUNBUFFERED=1 \
    ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST

WORKDIR /ws
# the rosdep keys ros/rosdistro lacks (python3-numba-pip, python3-pywt, ...), and the floor's pins
COPY rosdep/tactile.yaml /etc/ros/rosdep/tactile.yaml
COPY requirements/floor.txt /etc/ros/rosdep/tactile-floor.txt
COPY src/ /ws/src/

# python3-pip before rosdep: rosdep installs the pip keys with it. The extra rosdep source is
# registered before `rosdep update`, which reads the sources. PIP_CONSTRAINT (the pins of
# floor.txt) holds rosdep's pip installs to the floor's versions; else pip takes the newest.
RUN export PIP_CONSTRAINT=/etc/ros/rosdep/tactile-floor-constraints.txt \
 && apt-get update \
 && apt-get install -y --no-install-recommends python3-pip \
 && sed -n 's/^\([A-Za-z][A-Za-z0-9._-]*==[^ #]*\).*/\1/p' /etc/ros/rosdep/tactile-floor.txt \
        > "$PIP_CONSTRAINT" \
 && echo "yaml file:///etc/ros/rosdep/tactile.yaml" > /etc/ros/rosdep/sources.list.d/10-tactile.list \
 && rosdep update --rosdistro "$ROS_DISTRO" \
 && rosdep install --from-paths src --ignore-src -y --rosdistro "$ROS_DISTRO" \
 && rm -rf /var/lib/apt/lists/*

RUN . "/opt/ros/$ROS_DISTRO/setup.sh" \
 && colcon build --event-handlers console_cohesion+ \
 && rm -rf build log

COPY docker/ros_entrypoint.sh /ros_entrypoint.sh
RUN chmod +x /ros_entrypoint.sh
ENTRYPOINT ["/ros_entrypoint.sh"]
CMD ["ros2", "run", "tactile_tools", "tactile", "demo"]
