"""``tare``: call a skin driver's ``~/tare`` service (std_srvs/Trigger) and print the answer.

    tactile tare [--node /serial_driver_node] [--timeout 30]

Keep the skin untouched while it runs: the driver averages its next ``tare_frames`` frames into
the per-taxel zero offset and saves the calibration to its ``calibration_path``. (On a full ROS
install ``ros2 service call /serial_driver_node/tare std_srvs/srv/Trigger`` does the same.)
Exit code 0 on success, 1 if the driver refused, 2 if the service did not answer in time.
"""

from __future__ import annotations

import argparse
import sys
import time


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog='tactile tare', description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument('--node', default='/serial_driver_node', help='fully qualified driver node name')
    p.add_argument('--timeout', type=float, default=30.0, help='seconds to wait for the answer')
    args = p.parse_args(argv)

    from std_srvs.srv import Trigger

    from tactile_common.ros.session import StopRequest, ros_context, tool_node

    with StopRequest() as stop, ros_context():
        node = tool_node('tare_client')
        try:
            return _call(node, Trigger, args, stop)
        finally:
            node.destroy_node()


def _call(node, trigger, args, stop) -> int:
    import rclpy

    client = node.create_client(trigger, args.node.rstrip('/') + '/tare')
    deadline = time.monotonic() + args.timeout
    while not client.service_is_ready():
        if stop:
            return 0
        if time.monotonic() > deadline:
            print(f'tare: no service {client.srv_name} within {args.timeout:g} s', file=sys.stderr)
            return 2
        rclpy.spin_once(node, timeout_sec=0.1)
    future = client.call_async(trigger.Request())
    while not future.done():
        if stop:
            return 0
        if time.monotonic() > deadline:
            print(f'tare: {client.srv_name} did not answer within {args.timeout:g} s',
                  file=sys.stderr)
            return 2
        rclpy.spin_once(node, timeout_sec=0.1)
    res = future.result()
    print(f'tare: {res.message}', file=sys.stdout if res.success else sys.stderr)
    return 0 if res.success else 1

if __name__ == '__main__':
    sys.exit(main())
