"""Object catalogues: the paper's catalogue file reproduces today's objects byte for byte, and every
bad catalogue is refused naming the entry and the field, before anything is written."""

from pathlib import Path

import numpy as np
import pytest

from tactile_sim.core.catalogue import PAPER_CATALOGUE, CatalogueError, load_catalogue
from tactile_sim.core.dataset import generate_dataset
from tactile_sim.core.objects import CLASS_NAMES, DISPLAY_NAMES, load_object

pytestmark = pytest.mark.pure

YCB = Path('/work/shared/ycb')
PERT = np.arange(0, 360, 45)


def test_paper_catalogue_lists_the_16_classes_in_label_order():
    cat = load_catalogue(PAPER_CATALOGUE)
    assert cat.class_names == CLASS_NAMES
    assert {e.name: e.display for e in cat.entries} == DISPLAY_NAMES


@pytest.mark.parametrize('mesh_dir', [None, pytest.param(YCB, marks=pytest.mark.skipif(
    not YCB.is_dir(), reason='no real YCB meshes in ../shared/ycb'))])
def test_paper_catalogue_objects_are_byte_identical(mesh_dir):
    for obj in load_catalogue(PAPER_CATALOGUE).objects(mesh_dir):
        ref = load_object(obj.name, mesh_dir)
        assert obj.centers.tobytes() == ref.centers.tobytes(), obj.name
        assert obj.radii.tobytes() == ref.radii.tobytes(), obj.name
        assert obj.source == ref.source


def test_paper_catalogue_gives_a_byte_identical_dataset():
    ref = generate_dataset(None, resolutions=(64, 8), perturbations=PERT, seed=3, progress=False)
    cat = generate_dataset(load_catalogue(PAPER_CATALOGUE).objects(), resolutions=(64, 8),
                           perturbations=PERT, seed=3, progress=False)
    assert cat.class_names == ref.class_names
    for n in (64, 8):
        assert cat.raw[n].tobytes() == ref.raw[n].tobytes()
        assert cat.clean[n].tobytes() == ref.clean[n].tobytes()
    assert cat.labels.tobytes() == ref.labels.tobytes() and cat.meta == ref.meta


def test_user_catalogue_with_mesh_primitives_and_union(tmp_path):
    import trimesh
    (tmp_path / 'meshes').mkdir()
    trimesh.creation.icosphere(subdivisions=2, radius=0.03).export(tmp_path / 'meshes/blob.ply')
    (tmp_path / 'cat.yaml').write_text('''
format: tactile_sim.catalogue
version: 1
classes:
  - {name: blob, mesh: meshes/blob.ply, rotation: [[x, 90]]}
  - {name: pen, cylinder: {radius: 0.005, length: 0.14}}
  - name: toy
    union:
      - {ball: {radius: 0.02}, offset: [0, 0, 0.03]}
      - {box: {size: [0.05, 0.05, 0.01], sphere_radius: 0.0015}, rotation: [[z, 45]]}
''')
    cat = load_catalogue(tmp_path / 'cat.yaml')
    objs = cat.objects()
    assert [o.name for o in objs] == ['blob', 'pen', 'toy']
    assert objs[0].source.startswith('mesh:')
    # vertex top + the sphere radius rule
    assert abs(objs[0].top() - (0.03 + objs[0].radii[0])) < 1e-6
    ds = generate_dataset(objs, resolutions=(16,), perturbations=[0], progress=False)
    assert ds.class_names == ('blob', 'pen',
                              'toy') and (ds.clean[16].reshape(3, -1).max(1) > 0).all()


GOOD = "format: tactile_sim.catalogue\nversion: 1\nclasses:\n"


@pytest.mark.parametrize('classes, problem', [
    ('  - {name: mug, mesh: nowhere/mug.ply}', "classes[0] 'mug': mesh: file not found"),
    ('  - {name: mug, mesh: big.ply}', "classes[0] 'mug': mesh: extent"),  # millimetres mesh
    ('  - {name: box1, box: {size: [158, 60, 6], sphere_radius: 1.5}}',
     "classes[0] 'box1': box.size[0]: 158 m is larger than 1 m: this looks like millimetres"),
    ('  - {name: ball1, ball: {radius: 28.5}}', "classes[0] 'ball1': ball.radius: 28.5 m"),
    ('  - {name: cone, cone: {radius: 0.02}}', "classes[0] 'cone': cone: unknown field"),
    ('  - {name: x, sphere: {radius: 0.02}}', "classes[0] 'x': sphere: unknown field"),
    ('  - {name: a, ball: {radius: 0.02}}\n  - {name: a, ball: {radius: 0.03}}',
     "classes[1] 'a': name: duplicate of classes[0]"),
    ('  - {name: "", ball: {radius: 0.02}}', 'classes[0]: name: missing or empty'),
    ('  - {ball: {radius: 0.02}}', 'classes[0]: name: missing or empty'),
    ('  - {name: a}', "classes[0] 'a': shape: needs exactly one of mesh, box"),
    ('  - {name: a, ball: {radius: 0.02}, box: {size: [0.1, 0.1, 0.1], sphere_radius: 0.001}}',
     "classes[0] 'a': shape: needs exactly one"),
    ('  - {name: a, box: {size: [0.1, 0.1], sphere_radius: 0.001}}',
     "box.size: must be a list of 3"),
    ('  - {name: a, can: {diameter: 0.05, height: 0.04}}',
     "classes[0] 'a': can.sphere_radius: missing"),
    ('  - {name: a, can: {diameter: 0.05, height: 0.04, sphere_radius: 0.005, fill: full}}',
     "classes[0] 'a': can.fill: must be 'shell' (the default) or 'solid', got 'full'"),
    ('  - {name: a, ball: {radius: -0.02}}', 'ball.radius: must be positive'),
    ('  - {name: a, ball: {radius: 0.02}, rotation: [[w, 90]]}',
     'rotation[0]: must be [x|y|z, degrees]'),
    ('  - {name: a, union: [{cone: {radius: 0.1}}]}', "union[0].cone: unknown primitive"),
    ('  - {name: a, mesh: m.ply, standin: teapot}', "standin: unknown built-in stand-in 'teapot'"),
    ('  []', 'classes: no classes'),
])
def test_bad_catalogues_name_the_entry_and_the_field(tmp_path, classes, problem):
    import trimesh
    trimesh.creation.box(extents=(150.0, 60.0, 200.0)).export(tmp_path / 'big.ply')   # mm
    path = tmp_path / 'cat.yaml'
    path.write_text(GOOD + classes if not classes.strip() == '[]'
                    else GOOD.replace('classes:\n', 'classes: []\n'))
    with pytest.raises(CatalogueError) as info:
        load_catalogue(path).objects()
    assert problem in str(info.value) and str(path) in str(info.value)


@pytest.mark.parametrize('text, problem', [
    ('format: other\nversion: 1\nclasses: []', "format is 'other'"),
    (GOOD.replace('version: 1', 'version: 7') + '  - {name: a, ball: {radius: 0.02}}', 'version 7'),
    ('classes: [', 'not valid YAML'),
    ('- just\n- a list', 'must be a YAML mapping'),
    ('format: tactile_sim.catalogue\nversion: 1\n', 'classes: no classes'),
    ('!!python/object/apply:os.system ["true"]', 'not valid YAML'),   # safe_load: no code runs
])
def test_bad_catalogue_files(tmp_path, text, problem):
    path = tmp_path / 'cat.yaml'
    path.write_text(text)
    with pytest.raises(CatalogueError, match=problem):
        load_catalogue(path)


CANS = ('gravy_can', 'tuna_can', 'salmon_can')


@pytest.mark.parametrize('ablation', ['icra17_solid_cans.yaml', 'icra17_other_can_sizes.yaml'])
def test_can_ablation_catalogues_change_only_the_cans(ablation):
    """The shipped ablations of the open question (docs/classification.md) are the paper's
    catalogue with three other cans: every other object is byte-identical."""
    paper = {o.name: o for o in load_catalogue(PAPER_CATALOGUE).objects()}
    other = {o.name: o for o in load_catalogue(PAPER_CATALOGUE.parent / ablation).objects()}
    assert list(other) == list(paper)
    for name in paper:
        same = paper[name].centers.tobytes() == other[name].centers.tobytes()
        assert same == (name not in CANS), name


def test_solid_can_is_the_shell_plus_filled_inner_stations():
    from tactile_sim.core import shapes
    shell, _ = shapes.cylinder_shell(0.0436, 0.046, 0.005)
    solid, radii = shapes.cylinder_shell(0.0436, 0.046, 0.005, solid=True)
    assert solid[:len(shell)].tobytes() == shell.tobytes()      # the shell first, unchanged
    inner = solid[len(shell):]
    z_top, z_bottom = shell[:, 2].max(), shell[:, 2].min()
    assert inner.size and np.all((inner[:, 2] < z_top) & (inner[:, 2] > z_bottom))
    assert np.hypot(inner[:, 0], inner[:, 1]).min() == 0.0    # the axis is filled
    assert np.all(radii == 0.005)


def test_solid_cans_press_exactly_like_shells():
    """The open question's 'solid vs shell cans', measured: pressed from above, the filled inner
    stations never reach a taxel past the top disk, so every image is byte-identical (the
    reproduce ablation with icra17_solid_cans.yaml therefore equals the default run)."""
    def cans(catalogue):
        return [o for o in load_catalogue(catalogue).objects() if o.name in CANS]
    shell = generate_dataset(cans(PAPER_CATALOGUE), resolutions=(64, 8, 4), perturbations=PERT,
                             seed=3, progress=False)
    solid = generate_dataset(cans(PAPER_CATALOGUE.parent / 'icra17_solid_cans.yaml'),
                             resolutions=(64, 8, 4), perturbations=PERT, seed=3, progress=False)
    assert all(len(a.centers) > len(b.centers) for a, b in
               zip(cans(PAPER_CATALOGUE.parent / 'icra17_solid_cans.yaml'), cans(PAPER_CATALOGUE)))
    for n in (64, 8, 4):
        assert shell.clean[n].max() > 0
        assert solid.clean[n].tobytes() == shell.clean[n].tobytes()
