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
      - python: my_pkg.nodes.my_node:MyNode      # ... or any rclpy Node class (then name is
                                                 # required)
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


def _node_spec(entry, index: int, executables: dict | None) -> NodeSpec:
    """A validated :class:`~tactile_tools.core.graph_schema.NodeEntry` as a NodeSpec, its
    package/executable pair looked up in ``executables`` (default: the installed node classes)."""
    if entry.python is not None:
        target, package, executable = entry.python, '', ''
    else:
        package, executable = entry.package, entry.executable
        executables = plugins.node_classes() if executables is None else executables
        target = executables.get((package, executable))
        if target is None:
            known = ', '.join(f'{p}/{e}' for p, e in sorted(executables))
            raise ValueError(f'node {index}: unknown executable {package}/{executable}; known: '
                             f'{known} (or use python: module:NodeClass)')
    return NodeSpec(entry=target, name=entry.node_name, namespace=entry.namespace or '/',
                    parameters=dict(entry.parameters or {}),
                    remappings=tuple((entry.remappings or {}).items()),
                    package=package, executable=executable, required=entry.required)


def parse_node(item, index: int, executables: dict | None = None) -> NodeSpec:
    """One entry of ``nodes:`` (schema: :class:`tactile_tools.core.graph_schema.NodeEntry`);
    raises ValueError naming the entry and the problem. ``executables``:
    ``(package, executable) -> 'module:NodeClass'`` (default: the installed packages' node
    classes, :func:`tactile_tools.plugins.node_classes`)."""
    from tactile_common.core.schema import validate
    from tactile_tools.core.graph_schema import NodeEntry, describe_node

    entry = validate(NodeEntry, item, lambda found: describe_node(found, item, index))
    return _node_spec(entry, index, executables)


def parse_graph(data, source: str = '<string>', executables: dict | None = None) -> Graph:
    """Validate the loaded YAML ``data`` (``{'nodes': [...]}``, schema:
    :class:`tactile_tools.core.graph_schema.GraphDocument`) into a :class:`Graph`.

    Raises ValueError naming the node and the problem (unknown keys or executables, bad names,
    namespaces, parameters or remappings, two nodes with one fully qualified name).
    """
    from tactile_common.core.schema import validate
    from tactile_tools.core.graph_schema import GraphDocument, describe

    doc = validate(GraphDocument, data, lambda found: describe(found, data))
    if executables is None and any(entry.python is None for entry in doc.nodes):
        executables = plugins.node_classes()
    nodes = tuple(_node_spec(entry, i, executables) for i, entry in enumerate(doc.nodes))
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
