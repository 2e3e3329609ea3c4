"""Declared file formats: the pydantic base of every loader's schema, and the one translation of
pydantic's ``ValidationError`` into a message that names the entry and the field.

A file format is a :class:`Schema` subclass (strict types: ``'1'``, ``1.0`` or ``true`` is not an
integer; unknown fields refused; frozen). A loader validates its parsed document with
:func:`validate`, which turns a ``ValidationError`` into one ``ValueError`` (or, given ``path``,
an :class:`~tactile_common.core.errors.InvalidFileError` naming the file). The text comes from the
loader's ``describe``, which gets the :class:`Issue` list and names the entry its own way
(``classes[3] 'mug': ball.radius: ...``, ``node 2 (classifier_node): ...``).

Validators report a problem in one of two ways:

* :class:`Problem` -- a problem *of the value at the validator's location* ("must be positive"),
  optionally deeper (``Problem('missing', at=('size',))``); the loader prefixes the field.
* a plain ``ValueError`` -- a complete sentence that names what it is about; shown as it is.

Importing this module imports pydantic (what that costs a node: benchmarks/bench_startup.py): a
loader imports its schema module only when it loads a file, so a process that loads none does
not pay for it.
The schema modules take pydantic's names (``Field``, ``model_validator``, ...) from here.
Uses pydantic 2.0 features only (the file-format tests pass with 2.0.3, 2.4.2, 2.5.3, 2.14.4).
"""

from __future__ import annotations

import os
import types
import typing
from dataclasses import dataclass
from typing import Any, Callable, Literal, TypeVar

from pydantic import (
    AfterValidator,
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Field,
    PlainValidator,
    ValidationError,
    WrapValidator,
    model_validator,
)

from tactile_common.core.errors import InvalidFileError

# the pydantic names the schema modules use, from here: pydantic is tactile_common's dependency
__all__ = ['AfterValidator', 'BeforeValidator', 'ConfigDict', 'Field', 'PlainValidator',
           'WrapValidator', 'model_validator', 'Schema', 'Problem', 'Issue', 'MISSING', 'UNKNOWN',
           'short', 'on_error', 'const', 'field_name', 'model_at', 'issues', 'fields_with',
           'below', 'describe', 'validate']

S = TypeVar('S', bound='Schema')


class Schema(BaseModel):
    """Base of every file schema: strict types, unknown fields refused, frozen, finite floats
    (a format that must see NaN to report it in its own words sets ``allow_inf_nan=True``)."""

    model_config = ConfigDict(strict=True, extra='forbid', frozen=True, allow_inf_nan=False)


class Problem(ValueError):
    """Raised by a validator: ``problem`` of the value it validates, or of the part of it at
    ``at`` (a location relative to it, e.g. ``('length',)``)."""

    def __init__(self, problem: str, at: tuple = ()):
        super().__init__(problem)
        self.at = tuple(at)


def short(value, limit: int = 60) -> str:
    """``repr(value)``, cut to ``limit`` characters (a whole 64 x 64 array helps no message)."""
    text = repr(value)
    return text if len(text) <= limit else text[:limit - 3] + '...'


def on_error(problem: str, *, whole: bool = False, deep: bool = False) -> WrapValidator:
    """``Annotated`` metadata: an error of the value itself in the check it wraps becomes
    ``problem`` (``{input}`` = the value's short repr); errors inside it (an item of a list, a
    field of a mapping) keep their own location and words unless ``deep``. Put it before (inside)
    the domain validators, whose own messages it would otherwise replace. ``whole``: ``problem``
    is a complete sentence."""
    def wrap(value, handler):
        try:
            return handler(value)
        except ValidationError as exc:
            if not deep and any(e['loc'] for e in exc.errors()):
                raise
            text = problem.format(input=short(value))
        raise ValueError(text) if whole else Problem(text)
    return WrapValidator(wrap)


def const(value, sentence: str):
    """A field that must be exactly ``value`` of exactly its type (a format tag, a version: ``1``,
    not ``true`` or ``1.0``); anything else is ``sentence`` (``{input}`` = the value's repr)."""
    def check(v):
        if type(v) is not type(value) or v != value:
            raise ValueError(sentence.format(input=short(v)))
        return v
    return typing.Annotated[Literal[value], PlainValidator(check)]


@dataclass(frozen=True)
class Issue:
    """One problem found in a document.

    ``loc``: where, as pydantic gives it (``('classes', 3, 'ball', 'radius')``); ``kind``:
    pydantic's error type (``'missing'``, ``'extra_forbidden'``, ``'int_type'``, ...) or
    ``'problem'`` for a validator's; ``problem``: the text, relative to the field unless ``whole``.
    """

    loc: tuple
    kind: str
    problem: str
    whole: bool = False
    input: Any = None

    @property
    def field(self) -> str:
        return field_name(self.loc)


def field_name(loc) -> str:
    """``('box', 'size', 0)`` -> ``'box.size[0]'``."""
    out = ''
    for part in loc:
        out += f'[{part}]' if isinstance(part, int) else (f'.{part}' if out else str(part))
    return out


# pydantic error type -> problem text ({input}: the value's short repr; other names: its ctx)
_TEXTS = {
    'missing': 'missing',
    'extra_forbidden': 'unknown field',
    'invalid_key': 'keys must be text',
    'int_type': 'must be an integer, got {input}',
    'int_from_float': 'must be an integer, got {input}',
    'int_parsing': 'must be an integer, got {input}',
    'float_type': 'must be a number, got {input}',
    'float_parsing': 'must be a number, got {input}',
    'finite_number': 'must be a finite number, got {input}',
    'bool_type': 'must be true or false, got {input}',
    'bool_parsing': 'must be true or false, got {input}',
    'string_type': 'must be text, got {input}',
    'list_type': 'must be a list, got {input}',
    'tuple_type': 'must be a list, got {input}',
    'dict_type': 'must be a mapping, got {input}',
    'model_type': 'must be a mapping, got {input}',
    'model_attributes_type': 'must be a mapping, got {input}',
    'literal_error': 'must be {expected}, got {input}',
    'too_short': 'must have at least {min_length} item(s), got {actual_length}',
    'too_long': 'must have at most {max_length} item(s), got {actual_length}',
    'string_too_short': 'must have at least {min_length} character(s), got {input}',
    'string_too_long': 'must have at most {max_length} character(s), got {input}',
    'string_pattern_mismatch': 'must match {pattern}, got {input}',
    'greater_than': 'must be > {gt}, got {input}',
    'greater_than_equal': 'must be >= {ge}, got {input}',
    'less_than': 'must be < {lt}, got {input}',
    'less_than_equal': 'must be <= {le}, got {input}',
}


def _unwrap(tp):
    """The one model/container type behind ``Annotated[...]`` and ``X | None``, else None."""
    while True:
        origin = typing.get_origin(tp)
        if origin is typing.Annotated:
            tp = typing.get_args(tp)[0]
        elif origin in (typing.Union, types.UnionType):
            args = [a for a in typing.get_args(tp) if a is not type(None)]
            if len(args) != 1:
                return None
            tp = args[0]
        else:
            return tp


def model_at(schema: type[BaseModel], loc) -> type[BaseModel] | None:
    """The schema class of the mapping at ``loc`` in a document of ``schema`` (None: no model)."""
    tp = schema
    for part in loc:
        tp = _unwrap(tp)
        origin, args = typing.get_origin(tp), typing.get_args(tp)
        if isinstance(tp, type) and issubclass(tp, BaseModel) and part in tp.model_fields:
            tp = tp.model_fields[part].annotation
        elif origin in (list, tuple) and isinstance(part, int) and args:
            tp = args[0]
        elif origin is dict and len(args) == 2:
            tp = args[1]
        else:
            return None
    tp = _unwrap(tp)
    return tp if isinstance(tp, type) and issubclass(tp, BaseModel) else None


def issues(error: ValidationError, schema: type[BaseModel] | None = None) -> list[Issue]:
    """The problems of ``error`` in pydantic's order (declared fields in order, then unknown ones).
    With ``schema``, an unknown field's problem lists the fields its mapping takes."""
    out = []
    for err in error.errors(include_url=False):
        kind, loc, ctx = err['type'], tuple(err['loc']), err.get('ctx') or {}
        cause = ctx.get('error')
        if isinstance(cause, Problem):
            out.append(Issue(loc + cause.at, 'problem', str(cause), False, err.get('input')))
        elif isinstance(cause, BaseException):
            out.append(Issue(loc, 'problem', str(cause), True, err.get('input')))
        else:
            try:
                text = _TEXTS[kind].format_map({**ctx, 'input': short(err.get('input'))})
            except KeyError:  # a type (or context) this table does not know: pydantic's words
                text = f"{err['msg'][:1].lower()}{err['msg'][1:]}, got {short(err.get('input'))}"
            if kind == 'extra_forbidden' and schema is not None:
                model = model_at(schema, loc[:-1])
                if model is not None:
                    text += f'; known: {", ".join(model.model_fields)}'
            out.append(Issue(loc, kind, text, False, err.get('input')))
    return out


MISSING = ('missing',)
UNKNOWN = ('extra_forbidden', 'invalid_key')   # an unknown name, or a key that is not text


def fields_with(found: list[Issue], kinds: tuple, at: tuple = ()) -> list:
    """The field names of the mapping at ``at`` whose issue is of one of ``kinds``
    (:data:`MISSING`, :data:`UNKNOWN`), in document order."""
    n = len(at) + 1
    return [i.loc[-1] for i in found if i.kind in kinds and len(i.loc) == n and i.loc[:-1] == at]


def below(found: list[Issue], at: tuple) -> list[Issue]:
    """The issues inside the value at ``at``, their locations made relative to it (for a format
    nested in another, described by the inner format's own ``describe``)."""
    n = len(at)
    return [Issue(i.loc[n:], i.kind, i.problem, i.whole, i.input) for i in found if i.loc[:n] == at]


def describe(found: list[Issue]) -> str:
    """The default message: the first issue as ``field: problem``."""
    first = found[0]
    return first.problem if first.whole or not first.loc else f'{first.field}: {first.problem}'


def validate(schema: type[S], data, describe: Callable[[list[Issue]], str] = describe,
             path: str | os.PathLike | None = None,
             error: type[InvalidFileError] = InvalidFileError) -> S:
    """``schema.model_validate(data)``; a ValidationError becomes a ``ValueError`` with the text
    ``describe(issues)`` -- an ``error`` (:class:`InvalidFileError` or a subclass) naming ``path``
    when it is given."""
    try:
        return schema.model_validate(data)
    except ValidationError as exc:
        text = describe(issues(exc, schema))
    if path is not None:
        raise error(path, text)
    raise ValueError(text)
