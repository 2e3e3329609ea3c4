"""Object catalogues: the classes to simulate as data (YAML), validated before anything is built.

A catalogue lists the classes, in label order::

    format: tactile_sim.catalogue
    version: 1
    classes:
      - name: mug                       # class id (labels, datasets, models use it)
        display: coffee mug             # optional, for figures
        mesh: meshes/mug.ply            # PLY / OBJ / STL in metres; relative to --mesh-dir,
                                        # else to this file
        sphere_radius: auto             # mesh rule: auto = 2 x mean nearest-neighbour vertex
                                        # distance, or metres
        rotation: [[x, 90]]             # optional: R = R_x(90 deg) ... (listed factors multiplied
                                        # left to right), applied after centring on the vertex
                                        # centroid; puts the pressed face up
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
        union:                                                         # parts, each with an
                                                                       # offset (m)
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
from tactile_common.core.exact import ordered_matmul
from tactile_sim.core.spheres import SphereObject

FORMAT = 'tactile_sim.catalogue'
VERSION = 1
PRIMITIVES = ('box', 'ball', 'can', 'cylinder', 'union')
SHAPE_KEYS = ('mesh',) + PRIMITIVES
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


def _rotation(turns) -> np.ndarray | None:
    """``R = R_1 R_2 ...`` of validated ``[axis, degrees]`` factors (None: no rotation)."""
    r = None
    for axis, degrees in turns or ():
        factor = _rot(axis, float(degrees))
        r = factor if r is None else ordered_matmul(r, factor)
    return r


def parse_catalogue(doc, path: str | os.PathLike = '<catalogue>') -> Catalogue:
    """Validate a loaded YAML document against the catalogue schema
    (:class:`tactile_sim.core.catalogue_schema.CatalogueDocument`); raises
    :class:`CatalogueError` naming the entry and the field."""
    from tactile_common.core.schema import validate
    from tactile_sim.core.catalogue_schema import CatalogueDocument, describe
    path = Path(path)
    cat = validate(CatalogueDocument, doc, lambda found: describe(found, doc), path, CatalogueError)
    entries = []
    for i, (entry, item) in enumerate(zip(cat.classes, doc['classes'], strict=True)):
        display = entry.display if entry.display is not None else entry.name.replace('_', ' ')
        entries.append(CatalogueEntry(entry.name, display, item, i))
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
        return shapes.box_shell(float(length), float(width), float(height),
                                float(spec['sphere_radius']))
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
    return centers if rotation is None else ordered_matmul(centers, rotation.T)


def build_object(cat: Catalogue, entry: CatalogueEntry, mesh_dir=None) -> SphereObject:
    """One entry as a :class:`SphereObject` (press frame: the pressed face up, origin = centre)."""
    from tactile_sim.core import objects as builtin
    from tactile_sim.core.meshes import MESH_SUFFIXES, mesh_spheres
    spec = entry.spec

    def fail(field, problem):
        raise CatalogueError(cat.path, f"classes[{entry.index}] '{entry.name}': {field}: {problem}")
    rotation = _rotation(spec.get('rotation'))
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
            fail('mesh', f'file not found: {" or ".join(str(p) for p in options)}')
        try:
            vertices, radius = mesh_spheres(found)
        except InvalidFileError as exc:
            fail('mesh', exc.problem + f' ({found})')
        if spec.get('sphere_radius', 'auto') != 'auto':
            radius = float(spec['sphere_radius'])
        centers = _rotated(vertices - vertices.mean(axis=0), rotation)
        kind = 'ycb-mesh' if 'standin' in spec else 'mesh'
        return SphereObject(entry.name, centers, np.full(len(centers), radius),
                            f'{kind}:{found.resolve()}')
    if 'union' in spec:
        parts_c, parts_r = [], []
        for part in spec['union']:
            key = next(k for k in part if k not in ('offset', 'rotation'))
            c, r = _primitive(key, part[key])
            c = _rotated(c, _rotation(part.get('rotation')))
            if 'offset' in part:
                c = c + np.asarray(part['offset'], dtype=np.float64)
            parts_c.append(c)
            parts_r.append(r)
        centers, radii = np.concatenate(parts_c), np.concatenate(parts_r)
    else:
        key = next(k for k in PRIMITIVES if k in spec)
        centers, radii = _primitive(key, spec[key])
    return SphereObject(entry.name, _rotated(centers, rotation), radii, builtin.PRIMITIVE_SOURCE)
