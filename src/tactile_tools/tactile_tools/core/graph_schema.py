"""The graph file's declared YAML format (:mod:`tactile_tools.core.graph`), a pydantic schema;
imported when a graph is parsed. Which package/executable pairs exist is not the schema's: the
parser looks them up among the installed node classes."""

from typing import Annotated, Any

from tactile_common.core.schema import (
    UNKNOWN,
    AfterValidator,
    Field,
    Issue,
    PlainValidator,
    Problem,
    Schema,
    below,
    fields_with,
    model_validator,
    on_error,
    short,
)
from tactile_tools.core.graph import _ENTRY, _NAME, _TOPIC, NODE_KEYS

_SCALAR = (bool, int, float, str)


def _namespace(value: str) -> str:
    ns = '/' + value.strip('/')
    if ns != '/' and not all(_NAME.match(part) for part in ns[1:].split('/')):
        raise ValueError(f'invalid namespace {value!r} (expected e.g. /left or /robot/palm)')
    return ns


def _parameter_value(value):
    if isinstance(value, list):
        kinds = {bool if isinstance(x, bool) else type(x) for x in value}
        if not value or len(kinds) != 1 or not kinds <= set(_SCALAR):
            raise Problem('a list must be non-empty and of one type (bool, int, float or str), '
                          f'got {short(value)}')
    elif not isinstance(value, _SCALAR):
        raise Problem(f'unsupported value {short(value)} (bool, int, float, str or a list of one '
                      'of them)')
    return value


def _parameter_name(name: str) -> str:
    if not _NAME.match(name):
        raise Problem(f'invalid parameter name {name!r}')
    return name


def _topic(name: str) -> str:
    if not _TOPIC.match(name):
        raise ValueError(f'invalid topic name {name!r} in remappings')
    return name


def _entry(text: str) -> str:
    if not _ENTRY.match(text):
        raise ValueError(f"python must be 'module:NodeClass', got {text!r}")
    return text


Namespace = Annotated[str, on_error('must be a string, got {input}'), AfterValidator(_namespace)]
ParameterName = Annotated[str, AfterValidator(_parameter_name)]
#: A ROS parameter value: bool, int, float, str, or a non-empty list of one of them.
ParameterValue = Annotated[Any, PlainValidator(_parameter_value)]
Topic = Annotated[str, on_error('invalid topic name {input} in remappings', whole=True),
                  AfterValidator(_topic)]
PythonEntry = Annotated[str, on_error("python must be 'module:NodeClass', got {input}", whole=True),
                        AfterValidator(_entry)]


class NodeEntry(Schema):
    """One entry of ``nodes:``: ``package`` + ``executable``, or ``python: module:NodeClass``
    (then ``name`` is required); null is the same as absent, except for ``required`` (true or
    false)."""

    package: str | None = None
    executable: str | None = None
    python: PythonEntry | None = None
    name: str | None = None
    namespace: Namespace | None = None
    parameters: dict[ParameterName, ParameterValue] | None = None
    remappings: dict[Topic, Topic] | None = None
    required: bool = True     # false: the graph runs on if this node fails

    @model_validator(mode='after')
    def _what_to_run(self):
        if self.python is not None:
            if self.package is not None or self.executable is not None:
                raise ValueError('give either package + executable or python, not both')
            if self.name is None:
                raise ValueError('name is required for a python entry')
        elif self.package is None or self.executable is None:
            raise ValueError('needs package and executable (or python: module:NodeClass)')
        if not _NAME.match(self.node_name):
            raise ValueError(f'invalid node name {self.node_name!r}')
        return self

    @property
    def node_name(self) -> str:
        """``name``, default the executable's."""
        return self.executable if self.name is None else self.name


class GraphDocument(Schema):
    """``{nodes: [...]}``, in start order."""

    nodes: Annotated[list[NodeEntry], Field(min_length=1),
                     on_error("'nodes' must be a non-empty list", whole=True)]


def describe_node(found: list[Issue], item, index: int) -> str:
    """``node 2 (classifier_node): namespace must be a string, got 3`` for one entry's issues."""
    label = next((item[k] for k in ('name', 'executable', 'python')
                  if isinstance(item, dict) and isinstance(item.get(k), str)), None)
    who = f'node {index}' + (f' ({label})' if label else '')
    first = found[0]
    if first.kind == 'model_type' and not first.loc:
        return f'node {index}: expected a mapping, got {type(item).__name__}'
    unknown = fields_with(found, UNKNOWN)
    if unknown:
        return (f'{who}: unknown key(s) {", ".join(sorted(map(str, unknown)))}; allowed: '
                f'{", ".join(NODE_KEYS)}')
    loc = first.loc
    if first.whole:
        return f'{who}: {first.problem}'
    if loc[:1] == ('parameters',) and len(loc) > 1:
        if loc[-1] == '[key]':
            return f'{who}: invalid parameter name {loc[1]!r}'
        return f'{who}: parameter {loc[1]}: {first.problem}'
    return f'{who}: {first.field} {first.problem}'


def describe(found: list[Issue], data) -> str:
    """The first problem, naming the node (``node 0 (compressor_node): ...``)."""
    first = found[0]
    if fields_with(found, UNKNOWN) or not first.loc or first.loc == ('nodes',) \
            and first.kind == 'missing':
        return "expected a mapping with one key, 'nodes' (a list of nodes)"
    if first.loc == ('nodes',):
        return first.problem
    index = first.loc[1]
    return describe_node(below(found, ('nodes', index)), data['nodes'][index], index)
