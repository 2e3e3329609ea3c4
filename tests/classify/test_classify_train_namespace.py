"""``tactile train``: one skin of a recording of several skins (``--namespace``; each skin's topics
under its namespace stay separable) and the calibrator of ``--calibrate``."""

import json

import numpy as np
import pytest
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

from tactile_classify.cli import train

pytestmark = pytest.mark.pure

TS = get_typestore(Stores.ROS2_JAZZY)
IMAGE, HEADER = 'sensor_msgs/msg/Image', 'std_msgs/msg/Header'


def _header(stamp_ns, frame_id):
    Time = TS.types['builtin_interfaces/msg/Time']
    return TS.types[HEADER](stamp=Time(sec=stamp_ns // 10**9, nanosec=stamp_ns % 10**9),
                            frame_id=frame_id)


def _image(stamp_ns, frame_id, a):
    return TS.types[IMAGE](header=_header(stamp_ns, frame_id), height=a.shape[0], width=a.shape[1],
                           encoding='32FC1', is_bigendian=0, step=4 * a.shape[1],
                           data=np.frombuffer(a.astype('<f4').tobytes(), np.uint8))


def two_skin_bag(path, n_per_class=40):
    """/left touches 'puck' and 'brick', /right touches 'ball' and 'stick' (distinct images)."""
    rng = np.random.default_rng(0)
    skins = {'/left': ('puck', 'brick'), '/right': ('ball', 'stick')}
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        conns = {(ns, kind): w.add_connection(f'{ns}/tactile/{kind}', msgtype, typestore=TS)
                 for ns in skins for kind, msgtype in (('image', IMAGE), ('true_label', HEADER))}
        t = 10**9
        for _ in range(n_per_class):
            for ns, names in skins.items():
                for c, name in enumerate(names):
                    a = np.abs(rng.normal(0, 0.001, (64, 64))).astype(np.float32)
                    a[:, c * 32:(c + 1) * 32] += 0.01      # class c presses one half
                    t += 1_000_000
                    frame = f'{ns[1:]}/tactile_skin'
                    w.write(conns[(ns, 'image')], t, TS.serialize_cdr(_image(t, frame, a), IMAGE))
                    w.write(conns[(ns, 'true_label')], t,
                            TS.serialize_cdr(_header(t, name), HEADER))
    return path


def test_train_reads_the_skin_of_the_given_namespace(tmp_path, capsys):
    bag = two_skin_bag(tmp_path / 'two_skins')
    for ns, names in (('/left', ['brick', 'puck']), ('right', ['ball', 'stick'])):
        out = tmp_path / f'model_{ns.strip("/")}'
        assert train.main(['--dataset', str(bag), '--out', str(out), '--m', '16',
                           '--namespace', ns]) == 0, capsys.readouterr().err
        meta = json.loads(out.with_suffix('.json').read_text())
        assert sorted(meta['class_names']) == names


def test_train_without_the_namespace_names_the_topics_it_looked_for(tmp_path, capsys):
    bag = two_skin_bag(tmp_path / 'two_skins', n_per_class=2)
    assert train.main(['--dataset', str(bag), '--out', str(tmp_path / 'm')]) == 2
    err = capsys.readouterr().err
    assert '/tactile/image' in err and '--namespace' in err and '/left/tactile/image' in err


@pytest.mark.parametrize('method', ['pairwise_coupling', 'softmax'])
def test_train_calibrate_stores_a_calibrator_and_prints_its_calibration_error(tmp_path, capsys,
                                                                              method):
    from tactile_classify.core.model_io import load_model
    bag = two_skin_bag(tmp_path / 'two_skins')
    out = tmp_path / 'model'
    assert train.main(['--dataset', str(bag), '--out', str(out), '--m', '16', '--namespace',
                       '/left', '--calibrate', method]) == 0, capsys.readouterr().err
    printed = capsys.readouterr().out
    meta = json.loads(out.with_suffix('.json').read_text())
    assert meta['calibration']['method'] == method
    cal = meta['training']['calibration']
    assert cal['method'] == method and 0.0 <= cal['test_ece'] <= 1.0 and cal['test_nll'] >= 0.0
    assert f"expected calibration error {cal['test_ece']:.3f}" in printed
    model, _ = load_model(out)
    assert type(model.calibrator_).__name__ == {'pairwise_coupling': 'PairwiseCouplingCalibrator',
                                                'softmax': 'SoftmaxCalibrator'}[method]


def test_train_without_calibrate_writes_no_calibration(tmp_path, capsys):
    bag = two_skin_bag(tmp_path / 'two_skins', n_per_class=10)
    out = tmp_path / 'model'
    assert train.main(['--dataset', str(bag), '--out', str(out), '--m', '16', '--namespace',
                       '/left']) == 0, capsys.readouterr().err
    meta = json.loads(out.with_suffix('.json').read_text())
    assert 'calibration' not in meta and 'calibration' not in meta['training']
