"""``tactile inspect param``: list/describe/get/set a node's parameters through the standard
rcl_interfaces services (``<node>/list_parameters``, ``describe_parameters``, ``get_parameters``,
``set_parameters``), as ``ros2 param`` does."""

from __future__ import annotations

import time

from rcl_interfaces.msg import ParameterType
from rcl_interfaces.srv import (
    DescribeParameters,
    GetParameters,
    ListParameters,
    SetParameters,
)

from tactile_tools.record import UsageError

TYPE_NAMES = {ParameterType.PARAMETER_BOOL: 'bool', ParameterType.PARAMETER_INTEGER: 'integer',
              ParameterType.PARAMETER_DOUBLE: 'double', ParameterType.PARAMETER_STRING: 'string',
              ParameterType.PARAMETER_BYTE_ARRAY: 'byte array',
              ParameterType.PARAMETER_BOOL_ARRAY: 'bool array',
              ParameterType.PARAMETER_INTEGER_ARRAY: 'integer array',
              ParameterType.PARAMETER_DOUBLE_ARRAY: 'double array',
              ParameterType.PARAMETER_STRING_ARRAY: 'string array',
              ParameterType.PARAMETER_NOT_SET: 'not set'}


def value_of(pv):
    """Python value of an ``rcl_interfaces/ParameterValue``."""
    from rclpy.parameter import parameter_value_to_python
    return parameter_value_to_python(pv)


def parse_value(text: str):
    """``ros2 param set`` style: YAML scalars and flow lists (``3``, ``0.5``, ``true``,
    ``[1,2]``)."""
    import yaml
    try:
        value = yaml.safe_load(text)
    except yaml.YAMLError:
        return text
    return text if value is None else value


class ParamClient:
    """Calls one node's parameter services; each call waits up to ``timeout_s``."""

    def __init__(self, node, spin_once, target: str, timeout_s: float):
        self.node, self.spin_once, self.target, self.timeout_s = node, spin_once, target, timeout_s

    def _call(self, srv_type, suffix: str, request):
        client = self.node.create_client(srv_type, f'{self.target}/{suffix}')
        try:
            deadline = time.monotonic() + self.timeout_s
            while not client.service_is_ready():
                if time.monotonic() >= deadline:
                    raise UsageError(f'node {self.target}: no {suffix} service after '
                                     f'{self.timeout_s:g} s (is the node running?)')
                self.spin_once(0.05)
            future = client.call_async(request)
            while not future.done():
                if time.monotonic() >= deadline:
                    raise UsageError(f'node {self.target}: {suffix} did not answer in '
                                     f'{self.timeout_s:g} s')
                self.spin_once(0.05)
            return future.result()
        finally:
            self.node.destroy_client(client)

    def list(self) -> list[str]:
        return sorted(self._call(ListParameters, 'list_parameters',
                                 ListParameters.Request()).result.names)

    def describe(self, names: list[str]):
        return self._call(DescribeParameters, 'describe_parameters',
                          DescribeParameters.Request(names=names)).descriptors

    def get(self, names: list[str]) -> list:
        return list(self._call(GetParameters, 'get_parameters',
                               GetParameters.Request(names=names)).values)

    def set(self, name: str, value) -> tuple[bool, str]:
        from rclpy.parameter import Parameter
        msg = Parameter(name, value=value).to_parameter_msg()
        result = self._call(SetParameters, 'set_parameters',
                            SetParameters.Request(parameters=[msg])).results[0]
        return bool(result.successful), result.reason


def describe_line(d) -> str:
    """``name (type, read-only, range [a, b]): description``."""
    facts = [TYPE_NAMES.get(d.type, str(d.type))]
    facts.append('read-only' if d.read_only else 'settable')
    for r in list(d.integer_range) + list(d.floating_point_range):
        facts.append(f'range [{r.from_value}, {r.to_value}]')
    return f'{d.name} ({", ".join(facts)}): {d.description}'
