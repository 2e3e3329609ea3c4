"""Object catalogues: the classes to simulate as data (YAML), validated before anything is built.

A catalogue lists the classes, in label order::

    format: tactile_sim.catalogue
    version: 1
    classes:
      - name: mug                       # class id (labels, datasets, models use it)
        display: coffee mug             # optional, for figures
        mesh: meshes/mug.ply            # PLY / OBJ / STL in metres; relative to --mesh-dir, else to this file
        sphere_radius: auto             # mesh rule: auto = 2 x mean nearest-neighbour vertex distance, or metres
        rotation: [[x, 90]]             # optional: R = R_x(90 deg) ... (listed factors multiplied left to right),
                                        # applied after centring on the vertex centroid; puts the pressed face up
      - name: cracker_box
        box: {size: [0.158, 0.060, 0.006], sphere_radius: 0.0015}     # L x W x H shell, metres
      - name: racquetball
        ball: {radius: 0.0285}                                         # one sphere
      - name: tuna_can
        can: {diameter: 0.0683, height: 0.0397, sphere_radius: 0.005}  # upright can shell
                                        # (fill: solid adds a filled disk at every side station)
      - name: pen
        cylinder: {radius: 0.005, length: 0.14}                        # string of spheres along x
      - name: toy
        union:                                                         # parts, each with an offset (m)
          - {ball: {radius: 0.02}, offset: [0, 0, 0.03]}
          - {box: {size: [0.05, 0.05, 0.01], sphere_radius: 0.0015}}

An entry may also name a built-in ``standin`` (the paper's six YCB stand-ins), used for a mesh
entry when no mesh directory is given, as the paper catalogue does. Every problem is reported as
``<file>: classes[i] '<name>': <field>: <problem>`` before any object is built (and, in the
CLIs, before anything is written).
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from tactile_common.core.errors import InvalidFileError

from tactile_sim.core.spheres import SphereObject

FORMAT = 'tactile_sim.catalogue'
VERSION = 1
PRIMITIVES = ('box', 'ball', 'can', 'cylinder', 'union')
SHAPE_KEYS = ('mesh',) + PRIMITIVES
ENTRY_KEYS = {'name', 'display', 'rotation', 'sphere_radius', 'standin'} | set(SHAPE_KEYS)
#: Objects for a 256 mm skin: any dimension above this is almost surely millimetres.
MAX_DIMENSION_M = 1.0
#: The paper's 16 classes (shipped inside the package).
PAPER_CATALOGUE = Path(__file__).resolve().parents[1] / 'catalogues' / 'icra17.yaml'


class CatalogueError(InvalidFileError):
    """A catalogue problem; the message names the file, the entry and the field."""


@dataclass(frozen=True)
class CatalogueEntry:
    name: str
    display: str
    spec: dict            # the validated YAML mapping of the entry
    index: int


@dataclass(frozen=True)
class Catalogue:
    path: Path
    entries: tuple[CatalogueEntry, ...]

    @property
    def class_names(self) -> tuple[str, ...]:
        return tuple(e.name for e in self.entries)

    def objects(self, mesh_dir: str | os.PathLike | None = None) -> list[SphereObject]:
        """Every class as a :class:`SphereObject` in the press frame (all validated first)."""
        return [build_object(self, e, mesh_dir) for e in self.entries]


def _rot(axis: str, degrees: float) -> np.ndarray:
    a = math.radians(degrees)
    c, s = math.cos(a), math.sin(a)
    if axis == 'x':
        return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])
    if axis == 'y':
        return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


class _Where:
    """Error factory for one entry: ``fail('box.size', 'must be ...')``."""

    def __init__(self, path, index, name):
        self.path, self.index, self.name = path, index, name

    def fail(self, field, problem):
        who = f"classes[{self.index}]" + (f" '{self.name}'" if self.name else '')
        raise CatalogueError(self.path, f'{who}: {field}: {problem}')


def _number(where, field, value, *, positive=True, length=False):
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        where.fail(field, f'must be a number, got {value!r}')
    if positive and value <= 0:
        where.fail(field, f'must be positive, got {value!r}')
    if length and value > MAX_DIMENSION_M:
        where.fail(field, f'{value!r} m is larger than {MAX_DIMENSION_M:g} m: this looks like '
                          'millimetres; catalogue lengths are in metres')
    return float(value)


def _vector(where, field, value, n=3, **kw):
    if not isinstance(value, list) or len(value) != n:
        where.fail(field, f'must be a list of {n} numbers, got {value!r}')
    return [_number(where, f'{field}[{i}]', v, **kw) for i, v in enumerate(value)]


def _rotation(where, field, value) -> np.ndarray | None:
    if value is None:
        return None
    if not isinstance(value, list) or not value:
        where.fail(field, f'must be a list of [axis, degrees] pairs, got {value!r}')
    r = None
    for i, item in enumerate(value):
        if not (isinstance(item, list) and len(item) == 2 and item[0] in ('x', 'y', 'z')):
            where.fail(f'{field}[{i}]', f'must be [x|y|z, degrees], got {item!r}')
        factor = _rot(item[0], _number(where, f'{field}[{i}][1]', item[1], positive=False))
        r = factor if r is None else r @ factor
    return r


def _check_shape(where, key, spec, prefix=''):
    """Validate one primitive mapping (``spec``) of kind ``key``."""
    field = prefix + key
    if key == 'union':
        if not isinstance(spec, list) or not spec:
            where.fail(field, 'must be a non-empty list of parts')
        return
    if not isinstance(spec, dict):
        where.fail(field, f'must be a mapping, got {spec!r}')

    def need(*names, optional=()):
        missing = [n for n in names if n not in spec]
        unknown = sorted(set(spec) - set(names) - set(optional))
        if missing:
            where.fail(f'{field}.{missing[0]}', 'missing')
        if unknown:
            where.fail(f'{field}.{unknown[0]}', f'unknown field (expected {", ".join(names + tuple(optional))})')
    if key == 'box':
        need('size', 'sphere_radius')
        _vector(where, f'{field}.size', spec['size'], length=True)
        _number(where, f'{field}.sphere_radius', spec['sphere_radius'], length=True)
    elif key == 'ball':
        need('radius')
        _number(where, f'{field}.radius', spec['radius'], length=True)
    elif key == 'can':
        need('diameter', 'height', 'sphere_radius', optional=('fill',))
        for k in ('diameter', 'height', 'sphere_radius'):
            _number(where, f'{field}.{k}', spec[k], length=True)
        if spec.get('fill', 'shell') not in ('shell', 'solid'):
            where.fail(f'{field}.fill', f"must be 'shell' (the default) or 'solid', got {spec['fill']!r}")
    elif key == 'cylinder':
        need('radius', 'length', optional=('spacing',))
        for k in ('radius', 'length') + (('spacing',) if 'spacing' in spec else ()):
            _number(where, f'{field}.{k}', spec[k], length=True)
        if spec['length'] < 2 * spec['radius']:
            where.fail(f'{field}.length', 'must be at least 2 x radius')
    else:
        where.fail(field, f'unknown primitive; expected one of {", ".join(SHAPE_KEYS)}')


def _check_part(where, i, part):
    field = f'union[{i}]'
    if not isinstance(part, dict):
        where.fail(field, f'must be a mapping, got {part!r}')
    shapes_ = [k for k in part if k not in ('offset', 'rotation')]
    if len(shapes_) != 1:
        where.fail(field, f'needs exactly one of box, ball, can, cylinder; got {shapes_ or "none"}')
    key = shapes_[0]
    if key not in ('box', 'ball', 'can', 'cylinder'):
        where.fail(f'{field}.{key}', 'unknown primitive; expected one of box, ball, can, cylinder')
    _check_shape(where, key, part[key], f'{field}.')
    if 'offset' in part:
        _vector(where, f'{field}.offset', part['offset'], positive=False, length=True)
    _rotation(where, f'{field}.rotation', part.get('rotation'))


def parse_catalogue(doc, path: str | os.PathLike = '<catalogue>') -> Catalogue:
    """Validate a loaded YAML document; raises :class:`CatalogueError` naming entry and field."""
    from tactile_sim.core import objects as builtin
    path = Path(path)
    if not isinstance(doc, dict):
        raise CatalogueError(path, 'a catalogue must be a YAML mapping with format, version, classes')
    if doc.get('format') != FORMAT:
        raise CatalogueError(path, f'format is {doc.get("format")!r}, expected {FORMAT!r}')
    if doc.get('version') != VERSION:
        raise CatalogueError(path, f'version {doc.get("version")!r} is not supported (expected {VERSION})')
    unknown = sorted(set(doc) - {'format', 'version', 'classes'})
    if unknown:
        raise CatalogueError(path, f'unknown top-level field {unknown[0]!r}')
    classes = doc.get('classes')
    if not isinstance(classes, list) or not classes:
        raise CatalogueError(path, 'classes: no classes (need a non-empty list)')
    entries, seen = [], {}
    for i, item in enumerate(classes):
        where = _Where(path, i, item.get('name') if isinstance(item, dict) and isinstance(item.get('name'), str) else None)
        if not isinstance(item, dict):
            where.fail('entry', f'must be a mapping, got {item!r}')
        name = item.get('name')
        if not isinstance(name, str) or not name.strip():
            where.fail('name', f'missing or empty ({name!r})')
        if name != name.strip() or any(c.isspace() for c in name):
            where.fail('name', f'{name!r} must not contain whitespace')
        if name in seen:
            where.fail('name', f'duplicate of classes[{seen[name]}]')
        seen[name] = i
        unknown = sorted(set(item) - ENTRY_KEYS)
        if unknown:
            where.fail(unknown[0], f'unknown field; known: {", ".join(sorted(ENTRY_KEYS))}')
        shape = [k for k in SHAPE_KEYS if k in item]
        if len(shape) != 1:
            where.fail('shape', f'needs exactly one of {", ".join(SHAPE_KEYS)}; got {shape or "none"}')
        key = shape[0]
        if key == 'mesh':
            if not isinstance(item['mesh'], str) or not item['mesh']:
                where.fail('mesh', f'must be a file path, got {item["mesh"]!r}')
            sr = item.get('sphere_radius', 'auto')
            if sr != 'auto':
                _number(where, 'sphere_radius', sr, length=True)
        else:
            if 'sphere_radius' in item:
                where.fail('sphere_radius', f'only for meshes; a {key} gives its sphere radius inside')
            _check_shape(where, key, item[key])
            if key == 'union':
                for j, part in enumerate(item['union']):
                    _check_part(where, j, part)
        if 'standin' in item and item['standin'] not in builtin._STANDINS:
            where.fail('standin', f'unknown built-in stand-in {item["standin"]!r}; known: '
                                  f'{", ".join(builtin._STANDINS)}')
        _rotation(where, 'rotation', item.get('rotation'))
        display = item.get('display', name.replace('_', ' '))
        if not isinstance(display, str):
            where.fail('display', f'must be text, got {display!r}')
        entries.append(CatalogueEntry(name, display, item, i))
    return Catalogue(path, tuple(entries))


def load_catalogue(path: str | os.PathLike) -> Catalogue:
    """Read and validate a catalogue YAML file (``yaml.safe_load``: no objects are constructed)."""
    import yaml
    path = Path(path)
    try:
        text = path.read_text(encoding='utf-8')
    except UnicodeDecodeError:
        raise CatalogueError(path, 'not UTF-8 text') from None
    except OSError as exc:
        raise CatalogueError(path, f'cannot read ({exc.strerror or exc})') from None
    try:
        doc = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise CatalogueError(path, f'not valid YAML ({str(exc).splitlines()[0]})') from None
    except RecursionError:
        raise CatalogueError(path, 'not valid YAML (nested too deeply)') from None
    return parse_catalogue(doc, path)


def _primitive(key, spec):
    from tactile_sim.core import shapes
    if key == 'box':
        length, width, height = spec['size']
        return shapes.box_shell(float(length), float(width), float(height), float(spec['sphere_radius']))
    if key == 'ball':
        return shapes.ball(float(spec['radius']))
    if key == 'can':
        return shapes.cylinder_shell(float(spec['diameter']) / 2, float(spec['height']),
                                     float(spec['sphere_radius']),
                                     solid=spec.get('fill', 'shell') == 'solid')
    # cylinder: initSimpleCylinderObject, a string of spheres of the cylinder's radius along x
    r, length = float(spec['radius']), float(spec['length'])
    spacing = float(spec.get('spacing', r / 2))
    n = max(2, int(math.ceil((length - 2 * r) / spacing)) + 1)
    centers = np.zeros((n, 3))
    centers[:, 0] = np.linspace(-(length / 2 - r), length / 2 - r, n)
    return centers, np.full(n, r)


def _rotated(centers, rotation):
    return centers if rotation is None else centers @ rotation.T


def build_object(cat: Catalogue, entry: CatalogueEntry, mesh_dir=None) -> SphereObject:
    """One entry as a :class:`SphereObject` (press frame: the pressed face up, origin = centre)."""
    from tactile_sim.core import objects as builtin
    from tactile_sim.core.meshes import MESH_SUFFIXES, mesh_spheres
    spec, where = entry.spec, _Where(cat.path, entry.index, entry.name)
    rotation = _rotation(where, 'rotation', spec.get('rotation'))
    if 'mesh' in spec:
        if mesh_dir is None and 'standin' in spec:
            base = builtin._builtin_object(spec['standin'])
            return SphereObject(entry.name, base.centers, base.radii, builtin.STANDIN_SOURCE)
        root = Path(mesh_dir) if mesh_dir is not None else cat.path.parent
        candidate = root / spec['mesh']
        options = [candidate] if candidate.suffix.lower() in MESH_SUFFIXES else \
            [candidate.with_name(candidate.name + s) for s in MESH_SUFFIXES]
        found = next((p for p in options if p.is_file()), None)
        if found is None:
            where.fail('mesh', f'file not found: {" or ".join(str(p) for p in options)}')
        try:
            vertices, radius = mesh_spheres(found)
        except InvalidFileError as exc:
            where.fail('mesh', exc.problem + f' ({found})')
        if spec.get('sphere_radius', 'auto') != 'auto':
            radius = float(spec['sphere_radius'])
        centers = _rotated(vertices - vertices.mean(axis=0), rotation)
        kind = 'ycb-mesh' if 'standin' in spec else 'mesh'
        return SphereObject(entry.name, centers, np.full(len(centers), radius),
                            f'{kind}:{found.resolve()}')
    if 'union' in spec:
        parts_c, parts_r = [], []
        for j, part in enumerate(spec['union']):
            key = next(k for k in part if k not in ('offset', 'rotation'))
            c, r = _primitive(key, part[key])
            c = _rotated(c, _rotation(where, f'union[{j}].rotation', part.get('rotation')))
            if 'offset' in part:
                c = c + np.asarray(part['offset'], dtype=np.float64)
            parts_c.append(c)
            parts_r.append(r)
        centers, radii = np.concatenate(parts_c), np.concatenate(parts_r)
    else:
        key = next(k for k in PRIMITIVES if k in spec)
        centers, radii = _primitive(key, spec[key])
    return SphereObject(entry.name, _rotated(centers, rotation), radii, builtin.PRIMITIVE_SOURCE)
