"""Save / load a DAGSVM with its FeatureSpec: ``<stem>.npz`` + ``<stem>.json``, no pickle.

``<stem>.npz`` holds plain numeric arrays: coef (P, d) float64, intercept (P,) float64,
pairs (P, 2) int64, classes (M,) int64 (class indices, i.e. dataset labels), mean (d,) float64,
scale (d,) float64. It is written with fixed zip timestamps, so the same model gives the same bytes.

``<stem>.json`` holds the format and version, class names (indexed by class index), C and the
other hyper-parameters, the feature spec (with the measurement spec and its checksum), the sha256
of the npz bytes, a free-form training summary and, optionally, ``calibration``: the fitted
class-probability calibrator (``calibration.calibrator_to_dict``; ``load_model`` sets
``model.calibrator_``, None for files without it).

:func:`load_model` validates everything and raises :class:`InvalidFileError` naming the file and
the problem.
"""

from __future__ import annotations

import hashlib
import io
import json
import math
import os
import zipfile
import zlib
from pathlib import Path

import numpy as np

from tactile_classify.core.dagsvm import DAGSVM, pair_list
from tactile_classify.core.features import FeatureSpec
from tactile_common.core.errors import InvalidFileError, parse_json

FORMAT = 'tactile_classify.dagsvm'
FORMAT_VERSION = 1
_ARRAYS = {'coef': np.float64, 'intercept': np.float64, 'pairs': np.int64, 'classes': np.int64,
           'mean': np.float64, 'scale': np.float64}
# refuse absurd sizes before reading: a 16-class model at d = 4096 is ~4 MB
MAX_NPZ_BYTES = 256 * 2 ** 20
MAX_JSON_BYTES = 2 ** 20
MAX_CLASSES = 1024
_ZIP_DATE = (1980, 1, 1, 0, 0, 0)


def _stem(path) -> Path:
    p = Path(path)
    return p.with_suffix('') if p.suffix in ('.npz', '.json') else p


def save_model(model: DAGSVM, feature_spec: FeatureSpec, path_stem, *, class_names=None,
               training: dict | None = None, calibrator=None) -> tuple[Path, Path]:
    """Write ``<stem>.npz`` and ``<stem>.json``.

    Args:
        model: a fitted DAGSVM whose ``classes_`` are integer class indices.
        feature_spec: how its inputs are made; ``feature_spec.dim`` must equal the model's d.
        path_stem: output path without suffix (a '.npz'/'.json' suffix is stripped).
        class_names: name of each class index (sequence indexed by label, covering every index in
            ``classes_``); default: the indices as strings.
        training: JSON-serialisable summary (dataset meta, split, validation scores...).
        calibrator: optional fitted calibrator of the model's pair scores (``calibration.py``),
            over the model's classes.
    Returns:
        (npz path, json path).
    """
    if not hasattr(model, 'coef_'):
        raise ValueError('model is not fitted')
    classes = np.asarray(model.classes_)
    if not np.issubdtype(classes.dtype, np.integer) or classes.min() < 0:
        raise ValueError(f'model classes must be non-negative integer class indices, got {classes}')
    if feature_spec.dim != model.coef_.shape[1]:
        raise ValueError(f'feature spec {feature_spec.name} has dim {feature_spec.dim}, model has '
                         f'{model.coef_.shape[1]} features')
    if class_names is None:
        names = [str(c) for c in range(int(classes.max()) + 1)]
    else:
        if len(class_names) <= classes.max():
            raise ValueError(f'{len(class_names)} class names do not cover class index '
                             f'{classes.max()}')
        names = [str(n) for n in class_names]
    calibration = None
    if calibrator is not None:
        from tactile_classify.core.calibration import calibrator_to_dict
        if not np.array_equal(np.asarray(calibrator.classes_), classes):
            raise ValueError(f'calibrator classes {np.asarray(calibrator.classes_).tolist()} are '
                             f'not the model classes {classes.tolist()}')
        calibration = calibrator_to_dict(calibrator)
    stem = _stem(path_stem)
    stem.parent.mkdir(parents=True, exist_ok=True)
    arrays = {'coef': model.coef_, 'intercept': model.intercept_, 'pairs': model.pairs_,
              'classes': classes, 'mean': model.mean_, 'scale': model.scale_}
    data = _npz_bytes(arrays, _ARRAYS)
    meta = {'format': FORMAT, 'format_version': FORMAT_VERSION, 'class_names': names,
            'C': float(model.C), 'standardize': bool(model.standardize), 'tol': float(model.tol),
            'max_iter': int(model.max_iter), 'feature_spec': feature_spec.to_dict(),
            'npz_sha256': hashlib.sha256(data).hexdigest(), 'training': training or {}}
    if calibration is not None:
        meta['calibration'] = calibration
    npz_path, json_path = stem.with_suffix('.npz'), stem.with_suffix('.json')
    npz_path.write_bytes(data)
    json_path.write_text(json.dumps(meta, indent=1, sort_keys=True) + '\n', encoding='utf-8')
    return npz_path, json_path


def _npz_bytes(arrays: dict, dtypes: dict) -> bytes:
    """Plain arrays as npz bytes with fixed zip timestamps (the same arrays, the same bytes)."""
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, 'w', compression=zipfile.ZIP_STORED) as zf:
        for key, dtype in dtypes.items():
            member = io.BytesIO()
            np.lib.format.write_array(member, np.ascontiguousarray(arrays[key], dtype=dtype),
                                      allow_pickle=False)
            zf.writestr(zipfile.ZipInfo(key + '.npy', date_time=_ZIP_DATE), member.getvalue())
    return buf.getvalue()


def _read_capped(path: Path, cap: int) -> bytes:
    try:
        size = os.path.getsize(path)
        if size > cap:
            raise InvalidFileError(path, f'file is {size} bytes, larger than the {cap}-byte limit')
        with open(path, 'rb') as f:
            return f.read(cap + 1)
    except OSError as exc:
        raise InvalidFileError(path, f'cannot read ({exc.strerror or exc})') from None


def _load_json(path: Path):
    """The validated metadata (a :class:`~tactile_classify.core.model_schema.ModelDocument`)."""
    from tactile_classify.core.model_schema import ModelDocument, describe
    from tactile_common.core.schema import validate

    raw = _read_capped(path, MAX_JSON_BYTES)
    try:
        meta = parse_json(raw.decode('utf-8'), 'model metadata')
    except (UnicodeDecodeError, ValueError) as exc:
        raise InvalidFileError(path,
                               f'not valid UTF-8 JSON (truncated or corrupt?): {exc}') from None
    return validate(ModelDocument, meta, describe, path)


def _member_header(zf: zipfile.ZipFile, info: zipfile.ZipInfo) -> tuple[np.dtype, int, int]:
    """(dtype, bytes of data its .npy header declares = prod(shape) * itemsize, bytes after the
    header)."""
    with zf.open(info) as f:
        version = np.lib.format.read_magic(f)
        if version == (1, 0):
            shape, _, dtype = np.lib.format.read_array_header_1_0(f)
        elif version == (2, 0):
            shape, _, dtype = np.lib.format.read_array_header_2_0(f)
        else:
            raise ValueError(f'unsupported .npy format version {version}')
        return dtype, math.prod(shape) * dtype.itemsize, info.file_size - f.tell()


def _check_members(path: Path, zf: zipfile.ZipFile, keys=_ARRAYS) -> None:
    """Check the member names, total size and each .npy header before np.load allocates anything
    (a consistent-sha256 header saying (10**7, 10**7) float64 would otherwise ask for 800 TB)."""
    infos = {i.filename: i for i in zf.infolist()}
    expected = {k + '.npy' for k in keys}
    if set(infos) != expected:
        raise InvalidFileError(path,
                               f'archive members {sorted(infos)} != expected {sorted(expected)}')
    total = sum(i.file_size for i in infos.values())
    if total > MAX_NPZ_BYTES:
        raise InvalidFileError(path,
                               f'arrays would take {total} bytes, over the {MAX_NPZ_BYTES} limit')
    for name, info in sorted(infos.items()):
        try:
            dtype, declared, held = _member_header(zf, info)
        except (ValueError, OSError, EOFError, RuntimeError, NotImplementedError,
                zipfile.BadZipFile, zlib.error) as exc:
            raise InvalidFileError(path, f'cannot read arrays: {name} has a bad .npy '
                                         f'header: {exc}') from None
        if dtype.hasobject:
            raise InvalidFileError(path, f'cannot read arrays: {name} has object dtype (loading it '
                                         'would unpickle)')
        if declared < 0 or declared > held:
            raise InvalidFileError(path, f'cannot read arrays: {name} header declares {declared} '
                                         f'bytes of data but the member holds only {held} (corrupt '
                                         'or hostile file)')


def _load_arrays(path: Path, data: bytes, dtypes=_ARRAYS) -> dict:
    try:
        with zipfile.ZipFile(io.BytesIO(data)) as zf:
            _check_members(path, zf, dtypes)
    except zipfile.BadZipFile as exc:
        raise InvalidFileError(path,
                               f'not a valid npz archive (truncated or corrupt?): {exc}') from None
    try:
        with np.load(io.BytesIO(data), allow_pickle=False) as npz:
            arrays = {k: npz[k] for k in dtypes}
    except (ValueError, OSError, zipfile.BadZipFile, EOFError, MemoryError) as exc:
        raise InvalidFileError(path, f'cannot read arrays: {exc}') from None
    for key, dtype in dtypes.items():
        if arrays[key].dtype != dtype:
            raise InvalidFileError(path, f'array {key!r} has dtype {arrays[key].dtype}, expected '
                                         f'{np.dtype(dtype)}')
        if not np.all(np.isfinite(arrays[key])):
            raise InvalidFileError(path, f'array {key!r} has NaN or infinite values')
    return arrays


def load_model(path) -> tuple[DAGSVM, FeatureSpec]:
    """Load and validate a model saved by :func:`save_model`.

    Args:
        path: the stem, or either file of the pair.
    Returns:
        (fitted DAGSVM, FeatureSpec). The model also carries ``class_names_`` (tuple of str indexed
        by class index), ``training_`` (the JSON training summary dict) and ``calibrator_`` (the
        class-probability calibrator, or None).
    Raises:
        InvalidFileError: naming the file and the problem.
    """
    stem = _stem(path)
    json_path, npz_path = stem.with_suffix('.json'), stem.with_suffix('.npz')
    meta = _load_json(json_path)
    spec = _spec_of(meta, json_path)
    data = _read_capped(npz_path, MAX_NPZ_BYTES)
    if hashlib.sha256(data).hexdigest() != meta.npz_sha256:
        raise InvalidFileError(npz_path, 'sha256 mismatch with the .json (file is corrupt, was '
                                         'edited, or belongs to another model)')
    a = _load_arrays(npz_path, data)
    M = len(a['classes']) if a['classes'].ndim == 1 else -1
    if M < 2 or M > MAX_CLASSES:
        raise InvalidFileError(npz_path, f'classes must be a 1-D array of 2..{MAX_CLASSES} '
                                         f'indices, got shape {a["classes"].shape}')
    if np.any(np.diff(a['classes']) <= 0) or a['classes'][0] < 0:
        raise InvalidFileError(npz_path, 'classes must be strictly increasing non-negative indices')
    if a['classes'][-1] >= len(meta.class_names):
        raise InvalidFileError(json_path, f'{len(meta.class_names)} class names do not cover class '
                                          f'index {a["classes"][-1]}')
    P, d = M * (M - 1) // 2, spec.dim
    shapes = {'coef': (P, d), 'intercept': (P,), 'pairs': (P, 2), 'mean': (d,), 'scale': (d,)}
    for key, shape in shapes.items():
        if a[key].shape != shape:
            raise InvalidFileError(npz_path, f'array {key!r} has shape {a[key].shape}, expected '
                                             f'{shape} for {M} classes and {spec.name} (dim {d})')
    if not np.array_equal(a['pairs'], pair_list(M)):
        raise InvalidFileError(npz_path, 'pairs are not the DAGSVM pair order (0,1), (0,2), ...')
    if np.any(a['scale'] <= 0):
        raise InvalidFileError(npz_path, 'scale must be positive')
    # the one evaluator: folded weights and the pair table are built here, once
    model = DAGSVM.from_arrays(a['classes'], a['coef'], a['intercept'], a['mean'], a['scale'],
                               C=meta.C, standardize=meta.standardize, tol=meta.tol,
                               max_iter=meta.max_iter)
    model.class_names_ = tuple(meta.class_names)
    model.training_ = meta.training
    model.calibrator_ = None
    if meta.calibration is not None:
        from tactile_classify.core.calibration import calibrator_from_dict
        try:
            model.calibrator_ = calibrator_from_dict(meta.calibration.to_dict(), model.classes_)
        except (ValueError, TypeError) as exc:
            raise InvalidFileError(json_path, str(exc)) from None
    return model, spec


# ---------------------------------------------------------------- depth-binned models
DEPTH_BINNED_FORMAT = 'tactile_classify.depth_binned'
DEPTH_BINNED_VERSION = 1
#: each bin's DAGSVM arrays, ``bin<b>_<name>.npy`` in the npz (float64)
BIN_ARRAYS = ('coef', 'intercept', 'mean', 'scale')
MAX_BINS = 256


def _bin_dtypes(n_bins: int) -> dict:
    return {f'bin{b}_{k}': np.float64 for b in range(n_bins) for k in BIN_ARRAYS}


def save_depth_binned_model(model, feature_spec: FeatureSpec, path_stem, *, class_names=None,
                            training: dict | None = None) -> tuple[Path, Path]:
    """Write a fitted :class:`~tactile_classify.core.partial.DepthBinnedClassifier`.

    ``<stem>.npz``: per bin b ``bin<b>_coef`` (P_b, d), ``bin<b>_intercept`` (P_b,),
    ``bin<b>_mean`` / ``bin<b>_scale`` (d,), float64. ``<stem>.json``
    (``model_schema.DepthBinnedModelDocument``): the format, class names, all classes, the bin
    edges (m), ``absent_proba``, per bin its classes, C and calibration (as ``save_model``'s
    ``calibration``), the feature spec, the npz's sha256 and the training summary.
    Arguments as :func:`save_model`; returns (npz path, json path).
    """
    from tactile_classify.core.calibration import calibrator_to_dict

    model._check_fitted()
    classes = np.asarray(model.classes_)
    if not np.issubdtype(classes.dtype, np.integer) or classes.min() < 0:
        raise ValueError(f'model classes must be non-negative integer class indices, got {classes}')
    if feature_spec.dim != model.n_features_in_:
        raise ValueError(f'feature spec {feature_spec.name} has dim {feature_spec.dim}, model has '
                         f'{model.n_features_in_} features')
    if class_names is None:
        names = [str(c) for c in range(int(classes.max()) + 1)]
    elif len(class_names) <= classes.max():
        raise ValueError(f'{len(class_names)} class names do not cover class index {classes.max()}')
    else:
        names = [str(n) for n in class_names]
    arrays, bins = {}, []
    for b, (m, cal) in enumerate(zip(model.models_, model.calibrators_, strict=True)):
        arrays.update({f'bin{b}_{k}': getattr(m, k + '_') for k in BIN_ARRAYS})
        bins.append({'classes': [int(c) for c in m.classes_], 'C': float(m.C),
                     'calibration': calibrator_to_dict(cal)})
    data = _npz_bytes(arrays, _bin_dtypes(len(bins)))
    meta = {'format': DEPTH_BINNED_FORMAT, 'format_version': DEPTH_BINNED_VERSION,
            'class_names': names, 'classes': [int(c) for c in classes],
            'edges_m': [float(e) for e in model.bin_edges()],
            'absent_proba': float(model.absent_proba), 'bins': bins,
            'feature_spec': feature_spec.to_dict(),
            'npz_sha256': hashlib.sha256(data).hexdigest(), 'training': training or {}}
    stem = _stem(path_stem)
    stem.parent.mkdir(parents=True, exist_ok=True)
    npz_path, json_path = stem.with_suffix('.npz'), stem.with_suffix('.json')
    npz_path.write_bytes(data)
    json_path.write_text(json.dumps(meta, indent=1, sort_keys=True) + '\n', encoding='utf-8')
    return npz_path, json_path


def _spec_of(meta, json_path: Path) -> FeatureSpec:
    spec = meta.feature_spec.to_spec()
    if spec.measurement is not None:
        try:
            spec.measurement.build()
        except ValueError as exc:
            raise InvalidFileError(json_path, f'bad feature spec: {exc}') from None
    return spec


def load_depth_binned_model(path):
    """Load and validate a model saved by :func:`save_depth_binned_model`.

    Returns (DepthBinnedClassifier, FeatureSpec); the model also carries ``class_names_`` and
    ``training_``. Raises InvalidFileError naming the file, the entry and the problem.
    """
    from tactile_classify.core.calibration import calibrator_from_dict
    from tactile_classify.core.model_schema import DepthBinnedModelDocument, describe_binned
    from tactile_classify.core.partial import DepthBinnedClassifier
    from tactile_common.core.schema import validate

    stem = _stem(path)
    json_path, npz_path = stem.with_suffix('.json'), stem.with_suffix('.npz')
    raw = _read_capped(json_path, MAX_JSON_BYTES)
    try:
        doc = parse_json(raw.decode('utf-8'), 'model metadata')
    except (UnicodeDecodeError, ValueError) as exc:
        raise InvalidFileError(json_path, f'not valid UTF-8 JSON (truncated or corrupt?): '
                                          f'{exc}') from None
    meta = validate(DepthBinnedModelDocument, doc, describe_binned, json_path)
    spec = _spec_of(meta, json_path)
    data = _read_capped(npz_path, MAX_NPZ_BYTES)
    if hashlib.sha256(data).hexdigest() != meta.npz_sha256:
        raise InvalidFileError(npz_path, 'sha256 mismatch with the .json (file is corrupt, was '
                                         'edited, or belongs to another model)')
    a = _load_arrays(npz_path, data, _bin_dtypes(len(meta.bins)))
    classes = np.asarray(meta.classes, dtype=np.int64)
    if classes[-1] >= len(meta.class_names):
        raise InvalidFileError(json_path, f'{len(meta.class_names)} class names do not cover class '
                                          f'index {classes[-1]}')
    d = spec.dim
    models, calibrators = [], []
    for b, entry in enumerate(meta.bins):
        cb = np.asarray(entry.classes, dtype=np.int64)
        if not np.isin(cb, classes).all():
            raise InvalidFileError(json_path, f'bins[{b}].classes {cb.tolist()} are not all among '
                                              f'classes {classes.tolist()}')
        P = len(cb) * (len(cb) - 1) // 2
        shapes = {'coef': (P, d), 'intercept': (P,), 'mean': (d,), 'scale': (d,)}
        for key, shape in shapes.items():
            got = a[f'bin{b}_{key}'].shape
            if got != shape:
                raise InvalidFileError(npz_path, f'array bin{b}_{key} has shape {got}, expected '
                                                 f'{shape} for bin {b} ({len(cb)} classes) and '
                                                 f'{spec.name} (dim {d})')
        if np.any(a[f'bin{b}_scale'] <= 0):
            raise InvalidFileError(npz_path, f'array bin{b}_scale must be positive')
        models.append(DAGSVM.from_arrays(cb, *(a[f'bin{b}_{k}'] for k in BIN_ARRAYS),
                                         C=entry.C))
        try:
            calibrators.append(calibrator_from_dict(entry.calibration.to_dict(), cb))
        except (ValueError, TypeError) as exc:
            raise InvalidFileError(json_path, f'bins[{b}]: {exc}') from None
    model = DepthBinnedClassifier.from_bins(meta.edges_m, classes, models, calibrators,
                                            absent_proba=meta.absent_proba)
    model.class_names_ = tuple(meta.class_names)
    model.training_ = meta.training
    return model, spec


def model_format(path) -> str:
    """The ``format`` of a model's JSON (a cheap look before loading), '' if it has none."""
    raw = _read_capped(_stem(path).with_suffix('.json'), MAX_JSON_BYTES)
    try:
        doc = parse_json(raw.decode('utf-8'), 'model metadata')
    except (UnicodeDecodeError, ValueError):
        return ''   # load_model reports it in full
    return doc.get('format', '') if isinstance(doc, dict) else ''


def load_any_model(path):
    """:func:`load_model` or :func:`load_depth_binned_model`, by the JSON's format."""
    if model_format(path) == DEPTH_BINNED_FORMAT:
        return load_depth_binned_model(path)
    return load_model(path)
