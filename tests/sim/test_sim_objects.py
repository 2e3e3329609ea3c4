"""The object catalogue: ids, primitives, YCB meshes and their stand-ins, loader errors."""

import math
import os
from pathlib import Path

import numpy as np
import pytest
import trimesh

from tactile_common.core.errors import InvalidFileError
from tactile_sim.core import objects, shapes
from tactile_sim.core.meshes import mesh_spheres

pytestmark = pytest.mark.pure

REPO_ROOT = Path(__file__).resolve().parents[2]
YCB_DIR = Path(os.environ.get('TACTILE_YCB_DIR', REPO_ROOT.parent / 'shared' / 'ycb'))
needs_ycb = pytest.mark.skipif(not (YCB_DIR / 'banana.ply').is_file(),
                               reason=f'YCB meshes not found in {YCB_DIR} (set TACTILE_YCB_DIR)')

YCB_CLASSES = ('banana', 'cup', 'drill', 'large_clamp', 'mustard_side', 'mustard_up')
# Fact sheet 2.1: world extents x, y, z (mm) of the vertices in the ICRA17 pose.
ICRA17_EXTENTS_MM = {
    'banana': (161.2, 125.1, 47.3), 'cup': (100.4, 101.4, 95.8), 'drill': (191.5, 180.3, 57.6),
    'large_clamp': (197.6, 173.3, 42.1), 'mustard_side': (178.8, 90.2, 56.2),
    'mustard_up': (56.2, 90.2, 178.8),
}
MESH_FACTS = {   # file stem: vertex count, sphere radius (mm)
    'banana': (7451, 1.808), 'cup': (13914, 2.152), 'drill': (14298, 1.932),
    'largeclamp': (9911, 2.181), 'mustard': (8822, 2.106),
}


def outer_extent(obj):
    """(3,) extent of the union of spheres, metres."""
    return ((obj.centers + obj.radii[:, None]).max(axis=0)
            - (obj.centers - obj.radii[:, None]).min(axis=0))


def test_class_ids_in_paper_figure_order():
    assert objects.CLASS_NAMES == (
        'banana', 'cup', 'drill', 'large_clamp', 'mustard_side', 'mustard_up', 'cracker_box',
        'cereal_box',
        'jello_box', 'granola_box', 'racquetball', 'volleyball', 'basketball', 'gravy_can',
        'tuna_can', 'salmon_can')
    assert tuple(objects.DISPLAY_NAMES) == objects.CLASS_NAMES
    assert objects.DISPLAY_NAMES['large_clamp'] == 'large clamp'
    assert objects.YCB_MESH_FILES == {'banana': 'banana', 'cup': 'cup', 'drill': 'drill',
                                      'large_clamp': 'largeclamp', 'mustard_side': 'mustard',
                                      'mustard_up': 'mustard'}
    assert [o.name for o in objects.load_objects()] == list(objects.CLASS_NAMES)


def test_round_half_away_differs_from_python_round():
    assert [shapes.round_half_away(v) for v in (0.5, 1.5, 2.5, -2.5, 2.49)] == [1, 2, 3, -3, 2]


@pytest.mark.parametrize('name, count, size_mm', [
    ('cracker_box', 8970, (158, 60)), ('cereal_box', 9558, (197, 51)),
    ('jello_box', 4112, (85, 50)), ('granola_box', 13230, (141, 100))])
def test_boxes_are_icra17_slabs(name, count, size_mm):
    box = objects.load_object(name)
    assert len(box.radii) == count
    assert np.all(box.radii == 0.0015)
    np.testing.assert_allclose(outer_extent(box), [size_mm[0] * 1e-3, size_mm[1] * 1e-3, 0.006],
                               atol=1e-12)
    np.testing.assert_allclose(box.centers.mean(axis=0), 0.0, atol=1e-12)
    # three centre layers of the 6 mm slab at -1.5, 0, +1.5 mm
    np.testing.assert_allclose(np.unique(np.round(box.centers[:, 2], 9)), [-0.0015, 0.0, 0.0015])


@pytest.mark.parametrize('name, radius',
                         [('racquetball', 0.0285), ('volleyball', 0.1035), ('basketball', 0.1194)])
def test_balls_are_single_spheres(name, radius):
    ball = objects.load_object(name)
    assert ball.radii.tolist() == [radius]
    assert ball.centers.tolist() == [[0.0, 0.0, 0.0]]
    assert ball.top() == radius


def expected_can_count(can_radius, height, r):
    """Sphere count of initCylinderObject restated independently (1/N-rad ring step)."""
    def ring_count(rho):
        return 1 if rho == 0 else math.floor(2 * math.pi * math.ceil(2 * math.pi * rho / r)) + 1
    outer = ring_count(can_radius - r)
    n_inner = math.floor((can_radius - 2 * r) / r + 1e-9) + 1
    disk = outer + sum(ring_count(k * r) for k in range(n_inner))
    return shapes.round_half_away(height / r) * outer + 2 * disk


@pytest.mark.parametrize('name', ['gravy_can', 'tuna_can', 'salmon_can'])
def test_cans_follow_init_cylinder_object(name):
    code, diameter, height = objects.CAN_SIZES[name]
    can = objects.load_object(name)
    assert np.all(can.radii == 0.005)
    assert len(can.radii) == expected_can_count(diameter / 2, height, 0.005)
    np.testing.assert_allclose(outer_extent(can), [diameter, diameter, height], atol=1e-4)
    assert can.top() == pytest.approx(height / 2)          # upright, centred
    # quirk: about 2*pi*N spheres on the outer ring, i.e. ~2*pi times the "natural" count
    top_layer = can.centers[np.isclose(can.centers[:, 2], height / 2 - 0.005)]
    on_rim = np.isclose(np.hypot(top_layer[:, 0], top_layer[:, 1]), diameter / 2 - 0.005)
    natural = math.ceil(2 * math.pi * (diameter / 2 - 0.005) / 0.005)
    assert on_rim.sum() == 2 * (math.floor(2 * math.pi * natural) + 1)  # side ring + end-disk ring


def test_can_tops_differ_by_several_taxels():
    diameters = sorted(d for _, d, _ in objects.CAN_SIZES.values())
    assert min(np.diff(diameters)) >= 3 * 0.004
    gravy_diameter = objects.CAN_SIZES['gravy_can'][1]
    volleyball_contact_diameter = 2 * math.sqrt(2 * 0.1035 * 0.010 - 0.010 ** 2)
    assert abs(gravy_diameter - volleyball_contact_diameter) < 0.004


def test_cylinder_shell_rejects_tall_cans():
    with pytest.raises(ValueError, match='short cans only'):
        shapes.cylinder_shell(0.0405, 0.1111, 0.005)


@pytest.mark.parametrize('name', objects.CLASS_NAMES)
def test_builtin_objects_fit_the_array(name):
    obj = objects.load_object(name)
    assert math.isfinite(obj.top()) and obj.top() > 0
    lower = (obj.centers - obj.radii[:, None]).min(axis=0)
    upper = (obj.centers + obj.radii[:, None]).max(axis=0)
    assert np.all(lower[:2] > -0.128) and np.all(upper[:2] < 0.128)
    assert not obj.centers.flags.writeable
    expected_source = objects.STANDIN_SOURCE if name in YCB_CLASSES else 'primitive'
    assert obj.source == expected_source


@pytest.mark.parametrize('name', YCB_CLASSES)
def test_standin_extents_match_the_real_meshes(name):
    extent_mm = outer_extent(objects.load_object(name)) * 1e3
    np.testing.assert_allclose(extent_mm[:2], ICRA17_EXTENTS_MM[name][:2], rtol=0.15)
    np.testing.assert_allclose(extent_mm[2], ICRA17_EXTENTS_MM[name][2], rtol=0.2)


def test_mustard_poses_are_the_same_bottle_turned():
    rot_y = np.array([[0.0, 0.0, -1.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0]])     # R_y(3 pi / 2)
    up, side = objects.load_object('mustard_up'), objects.load_object('mustard_side')
    np.testing.assert_allclose(side.centers, up.centers @ rot_y.T, atol=1e-12)
    assert up.top() > 0.08 > side.top()      # upright: cap 82 mm above the centroid; lying: 27 mm


def test_unknown_name_lists_valid_ids():
    with pytest.raises(ValueError, match=r"unknown object 'mug'.*banana.*salmon_can"):
        objects.load_object('mug')
    with pytest.raises(ValueError, match='unknown object'):
        objects.load_objects(['cup', 'mug'])
    with pytest.raises(ValueError, match='sequence of class ids'):
        objects.load_objects('cup')


@needs_ycb
@pytest.mark.parametrize('stem', sorted(MESH_FACTS))
def test_real_mesh_vertices_and_radius(stem):
    vertices, radius = mesh_spheres(YCB_DIR / f'{stem}.ply')
    count, radius_mm = MESH_FACTS[stem]
    assert vertices.shape == (count, 3)
    assert radius * 1e3 == pytest.approx(radius_mm, abs=0.01)


@needs_ycb
@pytest.mark.parametrize('name', YCB_CLASSES)
def test_real_mesh_objects_in_icra17_pose(name):
    obj = objects.load_object(name, YCB_DIR)
    stem = objects.YCB_MESH_FILES[name]
    assert obj.source == f'ycb-mesh:{(YCB_DIR / f"{stem}.ply").resolve()}'
    assert len(obj.radii) == MESH_FACTS[stem][0]
    np.testing.assert_allclose(obj.centers.mean(axis=0), 0.0, atol=1e-9)  # vertex-centroid centring
    np.testing.assert_allclose(np.ptp(obj.centers, axis=0) * 1e3, ICRA17_EXTENTS_MM[name],
                               atol=0.06)


@needs_ycb
def test_primitives_ignore_mesh_dir():
    assert objects.load_object('jello_box', YCB_DIR) is objects.load_object('jello_box')


@needs_ycb
@pytest.mark.parametrize('name', YCB_CLASSES)
def test_standin_presses_like_the_real_mesh(name):
    from tactile_sim.core.contact import press
    standin, real = objects.load_object(name), objects.load_object(name, YCB_DIR)
    touched_standin = press(standin.centers, standin.radii, 64, 0.010) > 0
    touched_real = press(real.centers, real.radii, 64, 0.010) > 0
    overlap = (touched_standin & touched_real).sum() / (touched_standin | touched_real).sum()
    assert overlap > 0.6, f'{name}: contact IoU {overlap:.2f}'


def write_obj(path, vertices):
    """One triangle; extra vertices are unreferenced, which the loader must still keep."""
    path.write_text(''.join(f'v {x} {y} {z}\n' for x, y, z in vertices) + 'f 1 2 3\n')


def test_mesh_dir_reads_obj_and_stl_in_metres(tmp_path):
    sphere = trimesh.creation.icosphere(subdivisions=2, radius=0.05)
    sphere.export(tmp_path / 'cup.obj')
    sphere.export(tmp_path / 'banana.stl')
    cup = objects.load_object('cup', tmp_path)
    assert len(cup.radii) == len(sphere.vertices)
    assert cup.source == f'ycb-mesh:{(tmp_path / "cup.obj").resolve()}'
    assert np.ptp(cup.centers[:, 2]) == pytest.approx(0.1, rel=0.01)
    banana = objects.load_object('banana', tmp_path)
    assert len(banana.radii) == len(sphere.vertices)        # STL's repeated corners merged
    assert banana.radii[0] == pytest.approx(cup.radii[0], rel=1e-6)     # STL stores float32


def test_mesh_cache_reloads_a_changed_file(tmp_path):
    write_obj(tmp_path / 'drill.obj', [(0, 0, 0), (0.01, 0, 0), (0, 0.01, 0)])
    first = objects.load_object('drill', tmp_path)
    write_obj(tmp_path / 'drill.obj', [(0, 0, 0), (0.02, 0, 0), (0, 0.02, 0), (0.02, 0.02, 0.0)])
    second = objects.load_object('drill', tmp_path)
    assert (len(first.radii), len(second.radii)) == (3, 4)


def test_missing_mesh_names_path_and_expected_files(tmp_path):
    with pytest.raises(InvalidFileError,
                       match=r'largeclamp\.\{ply,obj,stl\}.*largeclamp\.ply, largeclamp\.obj'):
        objects.load_object('large_clamp', tmp_path)
    with pytest.raises(InvalidFileError, match='not a directory'):
        objects.load_object('cup', tmp_path / 'nowhere')


def test_millimetre_mesh_is_rejected(tmp_path):
    trimesh.creation.box(extents=(150.0, 60.0, 200.0)).export(tmp_path / 'mustard.stl')
    with pytest.raises(InvalidFileError,
                       match=r'mustard\.stl.*looks like millimetres; meshes must be in metres'):
        objects.load_object('mustard_up', tmp_path)


def test_empty_mesh_is_rejected(tmp_path):
    (tmp_path / 'banana.obj').write_text('')
    with pytest.raises(InvalidFileError, match=r'banana\.obj: mesh has 0 vertices'):
        objects.load_object('banana', tmp_path)


def test_nan_vertex_is_rejected(tmp_path):
    write_obj(tmp_path / 'cup.obj', [(0, 0, 0), ('nan', 0, 0), (0, 0.01, 0)])
    with pytest.raises(InvalidFileError,
                       match=r'cup\.obj: 1 vertices are NaN or infinite \(first at index 1\)'):
        objects.load_object('cup', tmp_path)


def test_unreadable_mesh_is_rejected(tmp_path):
    (tmp_path / 'drill.ply').write_bytes(b'not a mesh at all')
    with pytest.raises(InvalidFileError, match=r'drill\.ply: cannot be read as a mesh'):
        objects.load_object('drill', tmp_path)
