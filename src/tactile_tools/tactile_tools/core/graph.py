"""A node graph described in YAML: parse and validate it without ROS (the runner's pure half).

A graph file lists nodes; each names what to run, under which name and namespace, with which
parameters and remappings::

    nodes:
      - package: my_skin_pkg           # an installed package/executable pair ...
        executable: my_skin_node
        namespace: /left               # optional, default '/'
        name: skin_node                # optional, default: the executable's name
        parameters: {rate_hz: 100.0, objects: [banana, cup]}
        remappings: {tactile/true_pose: pose}   # optional, relative or absolute names
        required: false                # optional, default true: see below
      - python: my_pkg.nodes.my_node:MyNode      # ... or any rclpy Node class (then name is required)
        name: my_node

A ``package``/``executable`` pair is looked up among the node classes the installed packages
declare (entry points ``tactile.nodes``, :mod:`tactile_tools.plugins`). A node that fails (cannot
start, or exits with an error) stops the whole graph unless it is marked ``required: false``:
then the runner says why and runs on without it (one broken skin of several). :func:`load_graph`
rejects a bad file with :class:`InvalidFileError` naming the file, the node and the problem.
``tactile_tools.run_graph`` starts a parsed graph in one process (one executor) or as one
process per node.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from tactile_common.core.errors import InvalidFileError

from tactile_tools import plugins

NODE_KEYS = ('package', 'executable', 'python', 'name', 'namespace', 'parameters', 'remappings',
             'required')
_NAME = re.compile(r'[A-Za-z_][A-Za-z0-9_]*\Z')
_TOPIC = re.compile(r'/?[A-Za-z_~][A-Za-z0-9_]*(/[A-Za-z_][A-Za-z0-9_]*)*\Z')
_ENTRY = re.compile(r'[A-Za-z_][A-Za-z0-9_.]*:[A-Za-z_][A-Za-z0-9_]*\Z')
_SCALAR = (bool, int, float, str)


@dataclass(frozen=True)
class NodeSpec:
    """One node of a graph. ``entry`` is ``'module:NodeClass'``; ``namespace`` is absolute."""

    entry: str
    name: str
    namespace: str = '/'
    parameters: dict[str, Any] = field(default_factory=dict)
    remappings: tuple[tuple[str, str], ...] = ()
    package: str = ''
    executable: str = ''
    required: bool = True     # False: the graph runs on if this node fails

    @property
    def fqn(self) -> str:
        """Fully qualified node name, e.g. ``/left/classifier_node``."""
        return f"{self.namespace.rstrip('/')}/{self.name}"

    @property
    def label(self) -> str:
        """``'/left/skin_node (my_skin_pkg/my_skin_node)'`` for messages."""
        what = f'{self.package}/{self.executable}' if self.package else self.entry
        return f'{self.fqn} ({what})'

    def ros_args(self, params_file: str | None = None) -> list[str]:
        """``--ros-args`` for this node: namespace, name and remappings as ``-r``, the parameters
        through ``params_file`` (a YAML written by :func:`params_yaml`) when given."""
        args = ['--ros-args', '-r', f'__ns:={self.namespace}', '-r', f'__node:={self.name}']
        for src, dst in self.remappings:
            args += ['-r', f'{src}:={dst}']
        if params_file is not None:
            args += ['--params-file', str(params_file)]
        return args


@dataclass(frozen=True)
class Graph:
    """The nodes of a graph file, in file order (the order they are started in)."""

    nodes: tuple[NodeSpec, ...]
    source: str = '<string>'

    def with_parameters(self, overrides: dict[str, Any], only: str | None = None) -> 'Graph':
        """A copy with ``overrides`` merged into the parameters of every node whose name or fully
        qualified name is ``only`` (every node when None). Parameters a node does not declare are
        ignored by the node, as with ``--ros-args -p``."""
        if only is not None and not any(only in (n.name, n.fqn) for n in self.nodes):
            raise ValueError(f'{self.source}: no node named {only!r}')
        nodes = tuple(replace(n, parameters={**n.parameters, **overrides})
                      if only is None or only in (n.name, n.fqn) else n for n in self.nodes)
        return replace(self, nodes=nodes)


def params_yaml(nodes) -> dict:
    """The ``--params-file`` content for ``nodes``: one section per fully qualified node name."""
    return {n.fqn: {'ros__parameters': dict(n.parameters)} for n in nodes if n.parameters}


def _namespace(value, where) -> str:
    if value in (None, '', '/'):
        return '/'
    if not isinstance(value, str):
        raise ValueError(f'{where}: namespace must be a string, got {value!r}')
    ns = '/' + value.strip('/')
    if not all(_NAME.match(part) for part in ns[1:].split('/')):
        raise ValueError(f'{where}: invalid namespace {value!r} (expected e.g. /left or /robot/palm)')
    return ns


def _parameters(value, where) -> dict:
    if value is None:
        return {}
    if not isinstance(value, dict):
        raise ValueError(f'{where}: parameters must be a mapping name -> value')
    out = {}
    for key, v in value.items():
        if not isinstance(key, str) or not _NAME.match(key):
            raise ValueError(f'{where}: invalid parameter name {key!r}')
        if isinstance(v, list):
            kinds = {bool if isinstance(x, bool) else type(x) for x in v}
            if not v or len(kinds) != 1 or not kinds <= set(_SCALAR):
                raise ValueError(f'{where}: parameter {key}: a list must be non-empty and of one '
                                 f'type (bool, int, float or str), got {v!r}')
        elif not isinstance(v, _SCALAR):
            raise ValueError(f'{where}: parameter {key}: unsupported value {v!r} '
                             '(bool, int, float, str or a list of one of them)')
        out[key] = v
    return out


def _remappings(value, where) -> tuple[tuple[str, str], ...]:
    if value is None:
        return ()
    if not isinstance(value, dict):
        raise ValueError(f'{where}: remappings must be a mapping from -> to')
    out = []
    for src, dst in value.items():
        for name in (src, dst):
            if not isinstance(name, str) or not _TOPIC.match(name):
                raise ValueError(f'{where}: invalid topic name {name!r} in remappings')
        out.append((src, dst))
    return tuple(out)


def parse_node(item, index: int, executables: dict | None = None) -> NodeSpec:
    """One entry of ``nodes:``; raises ValueError naming the entry and the problem.
    ``executables``: ``(package, executable) -> 'module:NodeClass'`` (default: the installed
    packages' node classes, :func:`tactile_tools.plugins.node_classes`)."""
    where = f'node {index}'
    if not isinstance(item, dict):
        raise ValueError(f'{where}: expected a mapping, got {type(item).__name__}')
    unknown = sorted(set(map(str, item)) - set(NODE_KEYS))
    if unknown:
        raise ValueError(f'{where}: unknown key(s) {", ".join(unknown)}; allowed: {", ".join(NODE_KEYS)}')
    package, executable, python = item.get('package'), item.get('executable'), item.get('python')
    name = item.get('name')
    if python is not None:
        if package is not None or executable is not None:
            raise ValueError(f'{where}: give either package + executable or python, not both')
        if not isinstance(python, str) or not _ENTRY.match(python):
            raise ValueError(f"{where}: python must be 'module:NodeClass', got {python!r}")
        if name is None:
            raise ValueError(f'{where} ({python}): name is required for a python entry')
        entry, package, executable = python, '', ''
    else:
        if not (isinstance(package, str) and isinstance(executable, str)):
            raise ValueError(f'{where}: needs package and executable (or python: module:NodeClass)')
        executables = plugins.node_classes() if executables is None else executables
        entry = executables.get((package, executable))
        if entry is None:
            known = ', '.join(f'{p}/{e}' for p, e in sorted(executables))
            raise ValueError(f'{where}: unknown executable {package}/{executable}; known: {known} '
                             '(or use python: module:NodeClass)')
        name = executable if name is None else name
    if not isinstance(name, str) or not _NAME.match(name):
        raise ValueError(f'{where}: invalid node name {name!r}')
    where = f'{where} ({name})'
    required = item.get('required', True)
    if not isinstance(required, bool):
        raise ValueError(f'{where}: required must be true or false, got {required!r}')
    return NodeSpec(entry=entry, name=name, namespace=_namespace(item.get('namespace'), where),
                    parameters=_parameters(item.get('parameters'), where),
                    remappings=_remappings(item.get('remappings'), where),
                    package=package, executable=executable, required=required)


def parse_graph(data, source: str = '<string>', executables: dict | None = None) -> Graph:
    """Validate the loaded YAML ``data`` (``{'nodes': [...]}``) into a :class:`Graph`.

    Raises ValueError naming the node and the problem (unknown keys or executables, bad names,
    namespaces, parameters or remappings, two nodes with one fully qualified name).
    """
    if not isinstance(data, dict) or set(data) != {'nodes'}:
        raise ValueError("expected a mapping with one key, 'nodes' (a list of nodes)")
    items = data['nodes']
    if not isinstance(items, list) or not items:
        raise ValueError("'nodes' must be a non-empty list")
    if executables is None and any(isinstance(i, dict) and 'python' not in i for i in items):
        executables = plugins.node_classes()
    nodes = tuple(parse_node(item, i, executables) for i, item in enumerate(items))
    seen = {}
    for i, node in enumerate(nodes):
        if node.fqn in seen:
            raise ValueError(f'nodes {seen[node.fqn]} and {i} are both {node.fqn}: give one a '
                             'different name or namespace')
        seen[node.fqn] = i
    return Graph(nodes=nodes, source=source)


def load_graph(path) -> Graph:
    """Read and validate a graph file; raises :class:`InvalidFileError` naming the file."""
    import yaml
    path = Path(path)
    try:
        text = path.read_text()
    except (OSError, UnicodeDecodeError) as exc:
        raise InvalidFileError(path, f'cannot read: {exc}') from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise InvalidFileError(path, f'not valid YAML: {exc}') from None
    try:
        return parse_graph(data, str(path))
    except ValueError as exc:
        raise InvalidFileError(path, str(exc)) from None


def find_graph(name: str) -> Path:
    """The graph file ``name``: a path as given when it exists, else ``<name>`` (``.yaml`` added
    if missing) among the packaged graphs (entry points ``tactile.graphs``,
    :func:`tactile_tools.plugins.graph_dirs`). Raises FileNotFoundError listing where it looked."""
    path = Path(name).expanduser()
    if path.exists():
        return path
    filename = name if name.endswith(('.yaml', '.yml')) else name + '.yaml'
    dirs = plugins.graph_dirs()
    for d in dirs:
        if (d / filename).is_file():
            return d / filename
    raise FileNotFoundError(f'graph {name!r} not found: not a file, and no {filename} in '
                            + (', '.join(map(str, dirs)) or 'any installed package'))
