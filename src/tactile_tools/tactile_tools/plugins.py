"""What the installed packages plug into the tools: ``tactile`` verbs, node classes, graph files.

Each package declares its plug-ins as entry points in its ``setup.py`` (the way ros2cli finds
the verbs of ``ros2``), so the tools never name the packages that provide them:

``tactile.verbs``
    ``verb = package.verbs:NAME``, where ``NAME`` is a ``('module:function', 'help line')``
    pair. Loading the pair imports only the small ``verbs`` module; the function's module is
    imported when the verb runs.
``tactile.nodes``
    ``executable = package.module:NodeClass``: the rclpy Node class behind a node executable,
    which graph files name as ``package`` + ``executable``. Not imported until a graph starts it.
``tactile.graphs``
    ``name = package.module``: a module whose directory holds graph files (``*.yaml``), found by
    name with :func:`find_graph_file`.
"""

from __future__ import annotations

from importlib import metadata
from pathlib import Path

VERB_GROUP = 'tactile.verbs'
NODE_GROUP = 'tactile.nodes'
GRAPH_GROUP = 'tactile.graphs'


def _entry_points(group: str) -> list[metadata.EntryPoint]:
    # one distribution may be seen twice (an editable install beside a colcon install): first wins
    seen, out = set(), []
    for ep in metadata.entry_points(group=group):
        if ep.name not in seen:
            seen.add(ep.name)
            out.append(ep)
    return out


def _package(ep: metadata.EntryPoint) -> str:
    """The ROS package (distribution) that declares ``ep``."""
    dist = getattr(ep, 'dist', None)
    name = dist.metadata['Name'] if dist is not None else ep.value.split('.')[0]
    return name.replace('-', '_')


def verbs() -> dict[str, tuple[str, str]]:
    """``verb -> ('module:function', 'help line')`` of every installed package, sorted by verb."""
    out = {}
    for ep in _entry_points(VERB_GROUP):
        target, help_line = ep.load()
        out[ep.name] = (target, help_line)
    return dict(sorted(out.items()))


def node_classes() -> dict[tuple[str, str], str]:
    """``(package, executable) -> 'module:NodeClass'`` of every installed package."""
    return {(_package(ep), ep.name): ep.value for ep in _entry_points(NODE_GROUP)}


def graph_dirs() -> list[Path]:
    """The directories of the packaged graph files, one per ``tactile.graphs`` entry point."""
    import importlib.util
    dirs = []
    for ep in _entry_points(GRAPH_GROUP):
        spec = importlib.util.find_spec(ep.value)
        if spec is not None and spec.origin:
            dirs.append(Path(spec.origin).parent)
    return dirs
