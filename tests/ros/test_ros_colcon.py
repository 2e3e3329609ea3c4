"""colcon build of a copy of the workspace, then start a node the way `ros2 run` finds it.

ros2run/ros2pkg look the package prefix up in the ament index (AMENT_PREFIX_PATH, marker file
share/ament_index/resource_index/packages/<pkg>) and run <prefix>/lib/<pkg>/<exe> if it has the
execute bit; this test does exactly that (ros2cli itself is not on PyPI).
"""

import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import QoSProfile
from sensor_msgs.msg import Image
from std_msgs.msg import String

from tactile_common.ros.conversions import array_to_image
from tactile_common.ros.qos import LATCHED_QOS, PUBLISHER_QOS
from tactile_cs.core.spec import MeasurementSpec

from helpers.repo import PACKAGES

pytestmark = [pytest.mark.colcon, pytest.mark.timeout(400)]   # the build: up to 300 s

REPO = Path(__file__).resolve().parents[2]
COLCON = Path(sys.executable).parent / 'colcon'


def ros2_run_lookup(package: str, executable: str, ament_prefix_path: str) -> Path:
    """ros2pkg.api.get_prefix_path + get_executable_paths, restated."""
    for prefix in ament_prefix_path.split(os.pathsep):
        if (Path(prefix) / 'share/ament_index/resource_index/packages' / package).is_file():
            lib = Path(prefix) / 'lib' / package
            exes = {p.name: p for p in lib.iterdir() if p.is_file() and os.access(p, os.X_OK)}
            assert executable in exes, f'{executable} not in {sorted(exes)}'
            return exes[executable]
    raise AssertionError(f'package {package} not found in AMENT_PREFIX_PATH={ament_prefix_path}')


@pytest.fixture(scope='module')
def workspace(tmp_path_factory):
    ws = tmp_path_factory.mktemp('ws')
    for pkg in PACKAGES:  # a copy: colcon must not write into the checkout
        shutil.copytree(REPO / 'src' / pkg, ws / 'src' / pkg,
                        ignore=shutil.ignore_patterns('*.egg-info', '__pycache__', 'build',
                                                      'install'))
    build = subprocess.run([str(COLCON), 'build', '--base-paths', str(ws / 'src'), '--build-base',
                            str(ws / 'build'), '--install-base', str(ws / 'install')],
                           cwd=ws, capture_output=True, text=True, timeout=300)
    assert build.returncode == 0, build.stdout[-4000:] + build.stderr[-4000:]
    # the environment `source install/setup.sh` gives (colcon-core generates the POSIX sh scripts)
    out = subprocess.run(['sh', '-c', f'. "{ws}/install/setup.sh" && env -0'], capture_output=True,
                         timeout=60, check=True).stdout.decode()
    env = dict(kv.split('=', 1) for kv in out.split('\0') if '=' in kv)
    return ws, env


def test_colcon_install_layout_and_ros2_run_lookup(workspace):
    ws, env = workspace
    exe = ros2_run_lookup('tactile_cs', 'compressor_node', env['AMENT_PREFIX_PATH'])
    assert exe == ws / 'install/tactile_cs/lib/tactile_cs/compressor_node'
    assert ros2_run_lookup('tactile_cs', 'recovery_node', env['AMENT_PREFIX_PATH'])
    assert ros2_run_lookup('tactile_sim', 'simulator_node', env['AMENT_PREFIX_PATH'])
    assert ros2_run_lookup('tactile_classify', 'classifier_node', env['AMENT_PREFIX_PATH'])
    assert ros2_run_lookup('tactile_driver', 'serial_driver_node', env['AMENT_PREFIX_PATH'])
    share = ws / 'install/tactile_bringup/share/tactile_bringup'
    assert ((share / 'config/serial_driver.yaml').is_file()
            and (share / 'config/compressor.yaml').is_file())
    assert (ws / 'install/tactile_cs/share/tactile_cs/package.xml').is_file()
    # the installed copy is what the executable imports, not the checkout
    where = subprocess.run([sys.executable, '-c',
                            'import tactile_cs.nodes.compressor_node as m; print(m.__file__)'],
                           env=env, capture_output=True, text=True, timeout=60,
                           check=True).stdout.strip()
    assert where.startswith(str(ws / 'install')), where


def test_installed_share_files_and_graphs_are_found(workspace):
    """Each package has its ament marker; the graph files install to share/tactile_bringup/graphs/,
    and the runner finds them by name (entry point tactile.graphs) in the installed package."""
    ws, env = workspace
    for pkg in PACKAGES:
        assert (ws / f'install/{pkg}/share/{pkg}/package.xml').is_file(), pkg
        assert (ws / f'install/{pkg}/share/ament_index/resource_index/packages/{pkg}').is_file(), \
            pkg
    share = ws / 'install/tactile_bringup/share/tactile_bringup'
    for name in ('graphs/demo.yaml', 'graphs/two_skins.yaml', 'config/classifier.yaml'):
        assert (share / name).is_file(), name
    code = ('from tactile_tools.core.graph import find_graph, load_graph; '
            'p = find_graph("two_skins"); print(p); print(len(load_graph(p).nodes))')
    out = subprocess.run([sys.executable, '-c', code], env=env, capture_output=True, text=True,
                         timeout=60, check=True).stdout.split()
    assert out[1] == '6' and out[0].startswith(str(ws / 'install/tactile_bringup')), out
    assert out[0].endswith('tactile_bringup/graphs/two_skins.yaml'), out


def test_ros2_run_compressor_publishes_the_requested_width(workspace, tmp_path):
    ws, env = workspace
    exe = ros2_run_lookup('tactile_cs', 'compressor_node', env['AMENT_PREFIX_PATH'])
    env = dict(env, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
               ROS_DOMAIN_ID=os.environ['ROS_DOMAIN_ID'], ROS_LOG_DIR=str(tmp_path / 'ros_log'))
    # its own namespace: nothing else on the domain (a compressor of another test whose context
    # is still closing) can answer, and ros2 run's __ns remap is exercised too
    proc = subprocess.Popen([str(exe), '--ros-args', '-p', 'm:=16', '-r', '__ns:=/colcon_run'],
                            env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    node = Node('colcon_probe', context=ctx)
    executor = SingleThreadedExecutor(context=ctx)
    executor.add_node(node)
    try:
        got, specs = [], []
        node.create_subscription(Image, '/colcon_run/tactile/measurements', got.append,
                                 QoSProfile(depth=10))
        node.create_subscription(String, '/colcon_run/tactile/measurement_spec', specs.append,
                                 LATCHED_QOS)
        pub = node.create_publisher(Image, '/colcon_run/tactile/image', PUBLISHER_QOS)
        frame = np.zeros((64, 64), np.float32)
        deadline = time.monotonic() + 30.0
        last = 0.0
        while not (got and specs):
            assert proc.poll() is None, proc.communicate()[1]
            assert time.monotonic() < deadline, \
                'no measurement from the colcon-installed compressor'
            if pub.get_subscription_count() and time.monotonic() - last > 0.2:
                pub.publish(array_to_image(frame, node.get_clock().now().to_msg(), 'tactile_skin'))
                last = time.monotonic()
            executor.spin_once(timeout_sec=0.02)
        assert got[0].width == 16 and got[0].height == 1
        spec = MeasurementSpec.from_json(specs[-1].data)
        assert spec.m == 16 and got[0].header.frame_id == spec.fingerprint
    finally:
        proc.kill()
        proc.communicate(timeout=10)
        executor.remove_node(node)
        node.destroy_node()
        executor.shutdown()
        ctx.try_shutdown()
