"""Test-wide ROS 2 environment, set before anything imports rclpy.

Fast DDS must never multicast discovery onto the real network here, and each test process
gets its own domain so parallel runs (pytest-xdist workers, two CI jobs) do not cross-talk.
"""
import os
import tempfile

os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
os.environ.setdefault('ROS_LOG_DIR', os.path.join(tempfile.gettempdir(), 'tactile_test_ros_log'))
os.environ.setdefault('RMW_IMPLEMENTATION', 'rmw_fastrtps_cpp')
# pytest-xdist workers share the parent's environment: offset the domain by the worker index.
_worker = os.environ.get('PYTEST_XDIST_WORKER', 'gw0')
_worker_index = int(''.join(ch for ch in _worker if ch.isdigit()) or 0)
_base_domain = int(os.environ.get('ROS_DOMAIN_ID', os.getpid() % 90))
# Fast DDS derives ports from the domain id; 0..101 is the portable range on Linux.
os.environ['ROS_DOMAIN_ID'] = str((_base_domain + _worker_index) % 101)

import pytest  # noqa: E402  (after the environment above)


@pytest.fixture(autouse=True)
def _no_empty_fast_dds_ports():
    """Before each test, remove the empty Fast DDS port files of this worker's domain that a
    SIGKILLed node can leave: a participant of this process opening one would hang for good
    (tactile_common.ros.middleware.fastdds; the nodes' entry points do the same for themselves)."""
    from tactile_common.ros.middleware.fastdds import remove_stale_empty_ports
    remove_stale_empty_ports(int(os.environ['ROS_DOMAIN_ID']))


@pytest.fixture
def graph():
    """A private rclpy context + SingleThreadedExecutor (helpers.graph.RosGraph); nodes added
    with ``graph.add`` are destroyed in teardown."""
    from helpers.graph import RosGraph   # imports rclpy: only after the environment is set
    g = RosGraph()
    yield g
    g.close()
