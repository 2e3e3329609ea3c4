"""Declare node parameters with descriptors, ranges and validation in one table per node.

Each node lists its parameters as :class:`Param` rows. :func:`declare` declares them with a
``ParameterDescriptor`` (description, integer/floating-point range, read-only flag), so
``ros2 param describe`` shows the contract, ``--ros-args -p`` / ``--params-file`` overrides are
range-checked by rclpy, and the extra checks (choices, per-value checks, a node-level cross check)
run once at startup, and an override that no parameter takes (``-p rate:=1000.0`` for a node
that declares ``rate_hz``, a misspelt ``--params-file`` entry) is logged as a warning naming the
close matches: rclpy itself ignores it silently. :func:`install_validator` runs the same checks on
runtime ``set_parameters`` calls and rejects bad values with
``SetParametersResult(successful=False, reason=...)``.
"""

from __future__ import annotations

import difflib
from dataclasses import dataclass
from typing import Any, Callable, Iterable, Sequence

from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    SetParametersResult,
)
from rclpy.exceptions import ParameterException

#: Exit code of an entry point whose configuration (parameters, files) is invalid.
EXIT_BAD_CONFIG = 2


class StartupError(ValueError):
    """A node cannot start; the message says why. ``exit_code`` is what ``main`` returns."""

    def __init__(self, message: str, exit_code: int = EXIT_BAD_CONFIG, logged: bool = False):
        super().__init__(message)
        self.exit_code = exit_code
        self.logged = logged   # the node has logged it already


@dataclass(frozen=True)
class Param:
    """One parameter: name, default (its type is the parameter's type), description, checks.

    ``range`` is inclusive ``(lo, hi)`` (int for integer, float for double parameters) and is
    enforced by rclpy itself. ``choices`` and ``check`` (``value -> reason or None``) are
    enforced by :func:`declare` and :func:`install_validator`. ``read_only`` parameters can only
    be set at startup.
    """

    name: str
    default: Any
    description: str
    range: tuple | None = None
    choices: tuple | None = None
    check: Callable[[Any], str | None] | None = None
    read_only: bool = False

    def descriptor(self) -> ParameterDescriptor:
        text = self.description
        if self.choices:
            text += ' One of: ' + ', '.join(map(str, self.choices)) + '.'
        d = ParameterDescriptor(description=text, read_only=self.read_only)
        if self.range is not None:
            lo, hi = self.range
            if isinstance(self.default, bool):
                raise TypeError(f'{self.name}: a bool parameter cannot have a range')
            if isinstance(self.default, int):
                d.integer_range = [IntegerRange(from_value=int(lo), to_value=int(hi), step=0)]
            else:
                d.floating_point_range = [FloatingPointRange(from_value=float(lo),
                                                             to_value=float(hi), step=0.0)]
        return d

    def problem(self, value) -> str | None:
        """The reason ``value`` is not acceptable (beyond type and range), or None."""
        if self.choices is not None:
            items = value if isinstance(value, (list, tuple)) else [value]
            bad = [v for v in items if v not in self.choices]
            if bad:
                return (f'parameter {self.name}: {", ".join(map(repr, bad))} not allowed; '
                        f'expected one of {", ".join(map(str, self.choices))}')
        if self.check is not None:
            reason = self.check(value)
            if reason:
                return f'parameter {self.name}: {reason}'
        return None


def declare(node, params: Sequence[Param],
            cross_check: Callable[[dict], str | None] | None = None) -> dict[str, Any]:
    """Declare ``params`` on ``node``, validate the effective values, return them by name.

    Raises :class:`StartupError` naming the parameter and the reason (wrong type, out of range,
    not a choice, failed check, failed ``cross_check(values)``). Overrides of parameters the
    node does not have are logged as warnings (:func:`warn_unknown_overrides`).
    """
    values = {}
    for p in params:
        try:
            value = node.declare_parameter(p.name, p.default, p.descriptor()).value
        except ParameterException as exc:
            raise StartupError(f'invalid parameter {p.name}: {exc}') from None
        reason = p.problem(value)
        if reason:
            raise StartupError(reason)
        values[p.name] = list(value) if isinstance(value, (list, tuple)) else value
    warn_unknown_overrides(node)
    if cross_check is not None:
        reason = cross_check(values)
        if reason:
            raise StartupError(reason)
    return values


#: Overrides for parameters rclpy declares itself on demand (a publisher's QoS overrides).
_DECLARED_ON_DEMAND = ('qos_overrides.',)


def unknown_override_warnings(overrides: Iterable[str], known: Iterable[str],
                              node_name: str) -> list[str]:
    """One warning per name of ``overrides`` that is not in ``known`` (the node's parameters),
    naming the close matches (``difflib``) or, without any, every parameter of the node."""
    known = sorted(set(known))
    out = []
    for name in sorted(set(overrides) - set(known)):
        if name.startswith(_DECLARED_ON_DEMAND):
            continue
        close = difflib.get_close_matches(name, known, n=3, cutoff=0.6)
        hint = (f'did you mean {" or ".join(close)}?' if close
                else f'its parameters are {", ".join(known)}')
        out.append(f"parameter override '{name}' is not a parameter of {node_name}, ignored; "
                   + hint)
    return out


def warn_unknown_overrides(node) -> list[str]:
    """Log (warning) and return :func:`unknown_override_warnings` for the overrides rclpy
    collected for ``node`` (``-p``, ``--params-file`` sections matching it, constructor
    ``parameter_overrides``; ``Node._parameter_overrides``) that it has not declared."""
    overrides = getattr(node, '_parameter_overrides', None) or {}
    known = node.list_parameters([], 0).names
    warnings = unknown_override_warnings(overrides, known, node.get_fully_qualified_name())
    for text in warnings:
        node.get_logger().warning(text)
    return warnings


def install_validator(node, params: Sequence[Param], current: Callable[[], dict],
                      cross_check: Callable[[dict], str | None] | None = None) -> None:
    """Reject runtime ``set_parameters`` calls whose values fail the checks of :func:`declare`.

    ``current()`` returns the node's present values; the proposed ones are merged into it before
    ``cross_check`` runs (so e.g. ``m`` is checked against the proposed resolution).
    """
    by_name = {p.name: p for p in params}

    def on_set(parameters) -> SetParametersResult:
        merged = dict(current())
        for param in parameters:
            spec = by_name.get(param.name)
            if spec is None:
                continue
            reason = spec.problem(param.value)
            if reason:
                return SetParametersResult(successful=False, reason=reason)
            merged[param.name] = param.value
        if cross_check is not None:
            reason = cross_check(merged)
            if reason:
                return SetParametersResult(successful=False, reason=reason)
        return SetParametersResult(successful=True)

    node.add_on_set_parameters_callback(on_set)


#: Plausible per-taxel forces, newtons. The simulated skin reads 0 .. 0.02 N (20 mm travel at
#: 1 N/m); a reading far outside (-5 N, 1e6 N) is a unit or driver fault, not a touch, so image
#: consumers drop such frames as ``out_of_range`` instead of classifying garbage.
FORCE_LIMIT_PARAMS = (
    Param('min_force', -0.02, 'Frames with any taxel below this force (N) are dropped as '
          'out_of_range (noise may dip slightly below 0; far below is a fault).',
          range=(-1e9, 0.0)),
    Param('max_force', 0.2, 'Frames with any taxel above this force (N) are dropped as '
          'out_of_range (the simulated skin saturates at 0.02 N).', range=(0.0, 1e9)),
)


def force_limits_problem(p: dict) -> str | None:
    """Cross check of :data:`FORCE_LIMIT_PARAMS`."""
    if p['min_force'] >= p['max_force']:
        return f"min_force ({p['min_force']:g}) must be below max_force ({p['max_force']:g})"
    return None



def _type_name(value) -> str:
    """The ROS parameter type of a default value (``ros2 param describe`` spelling)."""
    if isinstance(value, bool):
        return 'bool'
    if isinstance(value, int):
        return 'integer'
    if isinstance(value, float):
        return 'double'
    if isinstance(value, str):
        return 'string'
    if isinstance(value, (list, tuple)):
        inner = _type_name(value[0]) if value else 'string'
        return f'{inner} array'
    return type(value).__name__


def format_params(name: str, params: Sequence[Param]) -> str:
    """``<node> --help`` text: usage, then one block per parameter with type, default, range,
    choices, read-only flag and description (what ``ros2 param describe`` would show)."""
    lines = [f'usage: {name} [--help] [--ros-args -p NAME:=VALUE ... | --params-file FILE]', '',
             f'ROS 2 node {name}. Parameters (set with --ros-args -p name:=value; read-only ones '
             'only at startup):', '']
    for p in params:
        facts = [_type_name(p.default), f'default {p.default!r}']
        if p.range is not None:
            facts.append(f'range [{p.range[0]}, {p.range[1]}]')
        facts.append('read-only' if p.read_only else 'settable at runtime')
        lines.append(f'  {p.name}  ({", ".join(facts)})')
        text = p.description
        if p.choices:
            text += ' One of: ' + ', '.join(map(str, p.choices)) + '.'
        lines.append(f'      {text}')
    return '\n'.join(lines) + '\n'


def wants_help(argv: Sequence[str]) -> bool:
    """True if ``-h``/``--help`` comes before any ``--ros-args`` (ROS arguments are not ours)."""
    for arg in argv[1:]:
        if arg == '--ros-args':
            return False
        if arg in ('-h', '--help'):
            return True
    return False


#: Input health on /diagnostics (read by
#: :class:`tactile_common.ros.diagnostics.DiagnosticsPublisher` at every report, so both are
#: runtime-settable).
INPUT_HEALTH_PARAMS = (
    Param('stale_timeout_s', 1.0, '/diagnostics goes WARN when a stream input has been silent for '
          'longer than this (seconds), and back to OK when data returns.', range=(0.01, 1e6)),
    Param('min_rate_hz', 0.0, '/diagnostics goes WARN when a stream input arrives slower than this '
          '(messages per second over the last report period); 0 = no rate check.',
          range=(0.0, 1e6)),
)

#: Lossless chains (replay --rate 0): a reliable keep-all input and keep-all outputs.
RELIABLE_INPUT_PARAM = Param(
    'reliable_input', False, 'Subscribe the input stream RELIABLE + KEEP_ALL and publish the '
    'outputs KEEP_ALL, so a reliable keep-all publisher (replay --rate 0) is slowed down instead '
    'of losing messages. Default: best effort (REP 2003), the freshest data under load.',
    read_only=True)
