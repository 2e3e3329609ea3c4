"""The object catalogue's declared YAML format (:mod:`tactile_sim.core.catalogue`), a pydantic
schema; imported when a catalogue is parsed.

Optional keys that must not be null are declared ``name: Type = None``: absent gives None, an
explicit ``null`` is refused by the type. Which shape an entry (or a union part) has is the one
of its shape keys that was given (``model_fields_set``).
"""

from typing import Annotated, Literal

from tactile_common.core.schema import (
    AfterValidator,
    BeforeValidator,
    Field,
    Issue,
    Problem,
    Schema,
    WrapValidator,
    const,
    field_name,
    model_validator,
    on_error,
)
from tactile_sim.core.catalogue import FORMAT, MAX_DIMENSION_M, SHAPE_KEYS, VERSION

PART_KEYS = ('box', 'ball', 'can', 'cylinder')
CatalogueFormat = const(FORMAT, f'format is {{input}}, expected {FORMAT!r}')
CatalogueVersion = const(VERSION, f'version {{input}} is not supported (expected {VERSION})')


def _length(value, handler):
    number = handler(value)      # a finite number (an integer is fine); messages show it as given
    if number <= 0:
        raise Problem(f'must be positive, got {value!r}')
    return _at_most_a_metre(value, number)


def _coordinate(value, handler):
    return _at_most_a_metre(value, handler(value))


def _at_most_a_metre(value, number: float) -> float:
    if number > MAX_DIMENSION_M:
        raise Problem(f'{value!r} m is larger than {MAX_DIMENSION_M:g} m: this looks like '
                      'millimetres; catalogue lengths are in metres')
    return number


def _auto_or(value, handler):
    return value if value == 'auto' else handler(value)


def _as_tuple(value):
    return tuple(value) if isinstance(value, list) else value   # YAML has no tuples


#: A length in metres: positive, and at most MAX_DIMENSION_M (a larger one is millimetres).
Length = Annotated[float, WrapValidator(_length)]
#: An offset coordinate in metres (any sign).
Coordinate = Annotated[float, WrapValidator(_coordinate)]
#: One rotation factor ``[x|y|z, degrees]``.
Turn = Annotated[tuple[Literal['x', 'y', 'z'], float], BeforeValidator(_as_tuple),
                 on_error('must be [x|y|z, degrees], got {input}', deep=True)]
#: ``R = R_1 R_2 ...``: the listed factors multiplied left to right.
Rotation = Annotated[list[Turn], Field(min_length=1),
                     on_error('must be a list of [axis, degrees] pairs, got {input}')]


def vector(item):
    return Annotated[list[item], Field(min_length=3, max_length=3),
                     on_error('must be a list of 3 numbers, got {input}')]


class Box(Schema):
    """An L x W x H shell (metres) of spheres of ``sphere_radius``."""

    size: vector(Length)
    sphere_radius: Length


class Ball(Schema):
    """One sphere."""

    radius: Length


class Can(Schema):
    """An upright can shell; ``fill: solid`` adds a filled disk at every side station."""

    diameter: Length
    height: Length
    sphere_radius: Length
    fill: Annotated[Literal['shell', 'solid'],
                    on_error("must be 'shell' (the default) or 'solid', got {input}")] = 'shell'


class Cylinder(Schema):
    """Spheres of the cylinder's radius in a row along x, ``spacing`` apart (default radius / 2)."""

    radius: Length
    length: Length
    spacing: Length = None

    @model_validator(mode='after')
    def _long_enough(self):
        if self.length < 2 * self.radius:
            raise Problem('must be at least 2 x radius', at=('length',))
        return self


class Part(Schema):
    """One part of a ``union``: a primitive, shifted by ``offset`` (metres) after ``rotation``."""

    box: Box = None
    ball: Ball = None
    can: Can = None
    cylinder: Cylinder = None
    offset: vector(Coordinate) = None
    rotation: Rotation = None

    @model_validator(mode='before')
    @classmethod
    def _one_primitive(cls, data):
        if isinstance(data, dict):
            keys = [k for k in data if k not in ('offset', 'rotation')]
            if len(keys) != 1:
                raise Problem(f'needs exactly one of {", ".join(PART_KEYS)}; got {keys or "none"}')
            if keys[0] not in PART_KEYS:
                raise Problem(f'unknown primitive; expected one of {", ".join(PART_KEYS)}',
                              at=(keys[0],))
        return data


def _class_id(name: str) -> str:
    if not name.strip():
        raise Problem(f'missing or empty ({name!r})')
    if any(c.isspace() for c in name):
        raise Problem(f'{name!r} must not contain whitespace')
    return name


def _standin(name: str) -> str:
    from tactile_sim.core import objects as builtin
    if name not in builtin._STANDINS:
        raise Problem(f'unknown built-in stand-in {name!r}; known: {", ".join(builtin._STANDINS)}')
    return name


class Entry(Schema):
    """One class: its id, and exactly one shape -- a mesh file or a primitive."""

    name: Annotated[str, on_error('missing or empty ({input})'), AfterValidator(_class_id)] = \
        Field(None, validate_default=True)
    display: str = None
    mesh: Annotated[str, Field(min_length=1), on_error('must be a file path, got {input}')] = None
    box: Box = None
    ball: Ball = None
    can: Can = None
    cylinder: Cylinder = None
    union: Annotated[list[Part], Field(min_length=1),
                     on_error('must be a non-empty list of parts')] = None
    sphere_radius: Annotated[Length, WrapValidator(_auto_or)] = 'auto'
    rotation: Rotation = None
    standin: Annotated[str, AfterValidator(_standin)] = None

    @model_validator(mode='after')
    def _one_shape(self):
        shapes = [k for k in SHAPE_KEYS if k in self.model_fields_set]
        if len(shapes) != 1:
            raise Problem(f'needs exactly one of {", ".join(SHAPE_KEYS)}; got {shapes or "none"}',
                          at=('shape',))
        if shapes[0] != 'mesh' and 'sphere_radius' in self.model_fields_set:
            raise Problem(f'only for meshes; a {shapes[0]} gives its sphere radius inside',
                          at=('sphere_radius',))
        return self


class CatalogueDocument(Schema):
    """``format``, ``version`` and the ``classes`` in label order (names unique)."""

    # absent = None, refused in the same words as a wrong value (as is an absent name, list)
    format: CatalogueFormat = Field(None, validate_default=True)
    version: CatalogueVersion = Field(None, validate_default=True)
    classes: Annotated[list[Entry], Field(min_length=1),
                       on_error('no classes (need a non-empty list)')] = \
        Field(None, validate_default=True)

    @model_validator(mode='after')
    def _unique_names(self):
        seen = {}
        for i, entry in enumerate(self.classes):
            if entry.name in seen:
                raise Problem(f'duplicate of classes[{seen[entry.name]}]',
                              at=('classes', i, 'name'))
            seen[entry.name] = i
        return self


def describe(found: list[Issue], doc) -> str:
    """``classes[3] 'mug': ball.radius: must be positive, got -0.02`` and the file-level
    problems (``format is ...``, ``unknown top-level field 'x'``, ``classes: no classes ...``)."""
    first = found[0]
    if first.kind == 'model_type' and not first.loc:
        return 'a catalogue must be a YAML mapping with format, version, classes'
    unknown = [i for i in found if len(i.loc) == 1 and i.kind in ('extra_forbidden', 'invalid_key')]
    if unknown and not (first.loc in (('format',), ('version',)) and first.whole):
        return f'unknown top-level field {unknown[0].loc[0]!r}'
    loc = first.loc
    if len(loc) >= 2 and loc[0] == 'classes' and isinstance(loc[1], int):
        item = doc['classes'][loc[1]]
        name = item.get('name') if isinstance(item, dict) else None
        who = f'classes[{loc[1]}]' + (f" '{name}'" if isinstance(name, str) and name else '')
        return f'{who}: {field_name(loc[2:]) or "entry"}: {first.problem}'
    return first.problem if first.whole else f'{first.field}: {first.problem}'
