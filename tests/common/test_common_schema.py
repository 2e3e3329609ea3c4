"""Declared file formats: the shared schema base turns pydantic's errors into messages naming the
file, the entry and the field; every loader uses it, and none imports pydantic until it loads."""

import json
import subprocess
import sys
from typing import Annotated

import numpy as np
import pytest
from pydantic import AfterValidator, Field, ValidationError, model_validator

from tactile_common.core.errors import InvalidFileError
from tactile_common.core.schema import (
    MISSING,
    UNKNOWN,
    Problem,
    Schema,
    const,
    fields_with,
    model_at,
    on_error,
    validate,
)

pytestmark = pytest.mark.pure


def _positive(value):
    if value <= 0:
        raise Problem(f'must be positive, got {value}')
    return value


class Part(Schema):
    size: Annotated[list[float], Field(min_length=3, max_length=3),
                    on_error('must be a list of 3 numbers, got {input}')]
    grid: Annotated[list[list[float]], on_error('must hold numbers only', deep=True)] = []


class Doc(Schema):
    format: const('demo', 'not a demo file: format {input}')
    version: const(1, 'version {input} is not supported')
    count: Annotated[int, AfterValidator(_positive)]
    parts: list[Part] = []

    @model_validator(mode='after')
    def _enough_parts(self):
        if len(self.parts) > self.count:
            raise Problem(f'more parts than count={self.count}', at=('parts',))
        return self


GOOD = {'format': 'demo', 'version': 1, 'count': 2, 'parts': [{'size': [1, 2, 3]}]}


def issues_of(data):
    found = []
    with pytest.raises(ValueError):
        validate(Doc, data, lambda issues: found.extend(issues) or 'x')
    return found


def test_a_valid_document_is_a_frozen_strict_model():
    doc = validate(Doc, GOOD)
    assert doc.parts[0].size == [1.0, 2.0, 3.0] and isinstance(doc.parts[0].size[0], float)
    with pytest.raises(ValidationError, match='frozen'):
        doc.count = 3


@pytest.mark.parametrize('change, where, text', [
    ({'count': '2'}, ('count',), "must be an integer, got '2'"),
    ({'count': 2.0}, ('count',), 'must be an integer, got 2.0'),
    ({'count': True}, ('count',), 'must be an integer, got True'),
    ({'count': 0}, ('count',), 'must be positive, got 0'),
    ({'parts': [{'size': [1, 2]}]}, ('parts', 0, 'size'), 'a list of 3 numbers, got [1, 2]'),
    ({'parts': [{'size': [1, 2, 'x']}]}, ('parts', 0, 'size', 2), "must be a number, got 'x'"),
    ({'parts': [{'size': [1, 2, np.nan]}]}, ('parts', 0, 'size', 2), 'must be a finite number'),
    ({'parts': [{'size': [1, 2, 3], 'grid': [[1, 'a']]}]}, ('parts', 0, 'grid'),
     'must hold numbers only'),
    ({'parts': [{'size': [1, 2, 3]}] * 3}, ('parts',), 'more parts than count=2'),
    ({'parts': [5]}, ('parts', 0), 'must be a mapping, got 5'),
])
def test_issues_name_the_location_and_the_problem(change, where, text):
    (first, *_) = issues_of({**GOOD, **change})
    assert first.loc == where and text in first.problem and not first.whole


def test_tags_are_whole_sentences_and_refuse_lookalikes():
    for value in (True, 1.0, '1', 2):
        (first,) = issues_of({**GOOD, 'version': value})
        assert first.whole and first.problem == f'version {value!r} is not supported'
    (first,) = issues_of({**GOOD, 'format': 'other'})
    assert first.problem == "not a demo file: format 'other'"


def test_missing_and_unknown_fields_are_listed_with_the_known_ones():
    found = issues_of({'format': 'demo', 'colour': 'red', 'parts': [{'size': [1, 2, 3], 'x': 1}]})
    assert fields_with(found, MISSING) == ['version', 'count']
    assert fields_with(found, UNKNOWN) == ['colour']
    assert fields_with(found, UNKNOWN, ('parts', 0)) == ['x']
    (extra,) = [i for i in found if i.loc == ('parts', 0, 'x')]
    assert extra.problem == 'unknown field; known: size, grid'
    assert model_at(Doc, ('parts', 0)) is Part and model_at(Doc, ('count',)) is None


def test_validate_with_a_path_raises_invalidfileerror_naming_the_file(tmp_path):
    path = tmp_path / 'demo.json'
    with pytest.raises(InvalidFileError) as info:
        validate(Doc, {**GOOD, 'parts': [{'size': [1, 2, 1e3]}, {'size': 3}]}, path=path)
    assert str(info.value) == f'{path}: parts[1].size: must be a list of 3 numbers, got 3'
    assert info.value.path == str(path)


def test_long_inputs_are_cut_in_messages():
    (first,) = issues_of({**GOOD, 'count': list(range(1000))})
    assert len(first.problem) < 100 and first.problem.endswith('...')


# ------------------------------------------------------------------ every format, one bad file

def _model_files(tmp_path):
    from tactile_classify.core.dagsvm import DAGSVM
    from tactile_classify.core.features import FeatureSpec
    from tactile_classify.core.model_io import save_model
    from tactile_cs.core.sbhe import make_operator
    rng = np.random.default_rng(0)
    y = np.repeat([0, 1, 2], 10)
    spec = FeatureSpec.compressed(make_operator('sbhe', 4096, 4, 32, 0).spec)
    X = rng.normal(size=(30, 4)) + y[:, None]
    return save_model(DAGSVM(C=1.0).fit(X, y), spec, tmp_path / 'm')


def test_each_loader_names_file_entry_and_field(tmp_path):
    from tactile_classify.core.model_io import load_model
    from tactile_driver.core.calibration import load_calibration
    from tactile_sim.core.catalogue import load_catalogue
    from tactile_tools.core.graph import load_graph

    cat = tmp_path / 'cat.yaml'
    cat.write_text('format: tactile_sim.catalogue\nversion: 1\nclasses:\n'
                   '  - {name: a, ball: {radius: 0.02}}\n'
                   '  - {name: b, union: [{ball: {radius: 0.02}}, {can: {diameter: 0.05}}]}\n')
    graph = tmp_path / 'g.yaml'
    graph.write_text('nodes:\n  - {python: "m:N", name: first}\n'
                     '  - {python: "m:N", name: second, parameters: {rate: {x: 1}}}\n')
    cal = tmp_path / 'cal.json'
    cal.write_text(json.dumps({'format': 'tactile_driver.calibration', 'version': 1, 'n_side': 1,
                               'offset': [[0.0]], 'gain': [[1.0]], 'tare_frames': 1.5}))
    _, model = _model_files(tmp_path)
    meta = json.loads(model.read_text())
    meta['feature_spec']['measurement']['seed'] = '0'
    model.write_text(json.dumps(meta))
    cases = [
        (load_catalogue, cat, "classes[1] 'b': union[1].can.height: missing"),
        (load_graph, graph, 'node 1 (second): parameter rate: unsupported value'),
        (load_calibration, cal, 'tare_frames must be a non-negative integer, got 1.5'),
        (load_model, model, "bad feature spec: measurement: seed must be an integer, got '0'"),
    ]
    for load, path, text in cases:
        with pytest.raises(InvalidFileError) as info:
            load(path)
        assert str(info.value).startswith(f'{path}: {text}'), str(info.value)


@pytest.mark.processes
def test_loaders_and_nodes_import_no_pydantic_until_a_file_is_loaded():
    code = ('import sys\n'
            'import tactile_sim.core.catalogue, tactile_tools.core.graph, tactile_cs.core.spec\n'
            'import tactile_classify.core.model_io, tactile_driver.core.calibration\n'
            'import tactile_sim.io.dataset_bag\n'
            'import tactile_sim.nodes.simulator_node, tactile_cs.nodes.compressor_node\n'
            'import tactile_cs.nodes.recovery_node, tactile_classify.nodes.classifier_node\n'
            'import tactile_driver.nodes.serial_driver_node\n'
            'before = "pydantic" in sys.modules\n'
            'from tactile_cs.core.sbhe import make_operator\n'
            'from tactile_cs.core.spec import MeasurementSpec\n'
            'MeasurementSpec.from_json(make_operator("sbhe", m=4, seed=0).spec.to_json())\n'
            'print(before, "pydantic" in sys.modules)\n')
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ['False', 'True']
