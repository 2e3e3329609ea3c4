"""Test-wide ROS 2 environment, set before anything imports rclpy, and the test tiers.

Fast DDS must never multicast discovery onto the real network here, and each test process
gets its own domain so parallel runs (pytest-xdist workers, two CI jobs) do not cross-talk.

Every test has exactly one tier marker (``pure``, ``ros``, ``processes``, ``browser``,
``colcon``; pyproject.toml describes them, docs/testing.md the commands): collection fails for a
test without one, and a ``pure`` test that starts a process or an rclpy context fails.
"""
import os
import shutil
import subprocess
import sys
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

TIERS = ('pure', 'ros', 'processes', 'browser', 'colcon')


def _tier_marks(item) -> tuple[list, list]:
    """(``item``'s closest tier marks, which decide its tier; the nodes of its chain - the item,
    its class, module, ... - that carry tier marks)"""
    chain = item.listchain()[::-1]
    levels = [[m for m in node.own_markers if m.name in TIERS] for node in chain]
    carriers = [node for node, marks in zip(chain, levels, strict=True) if marks]
    return next((marks for marks in levels if marks), []), carriers


@pytest.hookimpl(wrapper=True)
def pytest_make_collect_report(collector):
    """A module whose tests do not each have exactly one tier fails its collection."""
    report = yield
    if report.passed:
        wrong = [f'  {item.name}: {", ".join(m.name for m in marks) or "no tier marker"}'
                 for item in report.result if isinstance(item, pytest.Item)
                 for marks in [_tier_marks(item)[0]] if len(marks) != 1]
        if wrong:
            report.outcome, report.result = 'failed', []
            report.longrepr = (
                'every test needs exactly one tier marker, one of ' + ', '.join(TIERS) +
                ' (pytestmark = pytest.mark.<tier> at the top of the module; a test of another tier'
                ' in that module carries its own):\n' + '\n'.join(wrong))
    return report


@pytest.hookimpl(tryfirst=True)   # before -m deselects
def pytest_collection_modifyitems(config, items):
    """Each test's tier is its closest tier marker (a function's own overrides its module's
    ``pytestmark``): move it onto the test, so that ``-m`` sees that tier only."""
    defaults = set()
    for item in items:
        marks, carriers = _tier_marks(item)
        if marks[0] not in item.own_markers:
            item.own_markers.append(marks[0])
        defaults.update(node for node in carriers if node is not item)
    for node in defaults:
        node.own_markers[:] = [m for m in node.own_markers if m.name not in TIERS]


@pytest.fixture(autouse=True)
def _pure_tests_start_no_process_and_no_rclpy(request, monkeypatch):
    """A ``pure`` test that starts a program of the venv (a node, ``tactile``, Python, a lint or
    build tool) or an rclpy context fails, naming the tier it needs. (Libraries' own helper
    programs such as fc-list are left alone; rclpy is checked once something has imported it,
    which a whole-suite run always has.)"""
    if request.node.get_closest_marker('pure') is None:
        return
    popen_init = subprocess.Popen.__init__
    venv_bin = os.path.dirname(sys.executable)

    def guarded_popen_init(self, args, *rest, **kwargs):
        argv0 = os.fsdecode(args if isinstance(args, (str, bytes, os.PathLike)) else args[0])
        if not kwargs.get('shell'):
            program = shutil.which(argv0) or argv0
            if os.path.dirname(os.path.abspath(program)) == venv_bin:
                raise AssertionError(f'a test marked pure started {argv0}: mark it '
                                     'pytest.mark.processes')
        popen_init(self, args, *rest, **kwargs)

    def refused_context_init(*args, **kwargs):
        raise AssertionError('a test marked pure started an rclpy context: mark it pytest.mark.ros')
    monkeypatch.setattr(subprocess.Popen, '__init__', guarded_popen_init)
    if 'rclpy.context' in sys.modules:
        monkeypatch.setattr(sys.modules['rclpy.context'].Context, 'init', refused_context_init)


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
    from helpers.graph import RosGraph  # imports rclpy: only after the environment is set
    g = RosGraph()
    yield g
    g.close()
