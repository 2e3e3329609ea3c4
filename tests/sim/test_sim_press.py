"""Presses in time (tactile_sim.core.press): the schedule, the contact onset, the press dataset."""

import numpy as np
import pytest

from tactile_sim.core.contact import contact_onset_depth, press_batch, press_clearance
from tactile_sim.core.press import (
    HOLD,
    PRESS,
    RELEASE,
    PressProfile,
    generate_press_dataset,
    press_schedule,
)
from tactile_sim.core.spheres import SphereObject

pytestmark = pytest.mark.pure


def ball(r=0.03, x=0.0021, y=-0.0013, name='ball'):
    """One sphere off the taxel grid, so its first contact is at a known positive depth."""
    return SphereObject(name, np.array([[x, y, 0.0]]), np.array([r]))


def block():
    return SphereObject('block', np.array([[x, y, 0.0] for x in np.arange(-0.02, 0.021, 0.004)
                                           for y in np.arange(-0.01, 0.011, 0.004)]),
                        np.full(66, 0.003))


def test_default_schedule_is_150_frames_at_1khz_with_the_press_starting_at_frame_10():
    s = press_schedule(PressProfile(), 1000.0)
    assert len(s) == 150 and s.rate_hz == 1000.0
    np.testing.assert_allclose(np.diff(s.times), 1e-3, rtol=0, atol=1e-12)
    assert s.times[10] == 0.0 and s.depths[10] == 0.0
    assert np.all(s.depths[:10] < 0) and np.all(s.phases[:10] == 0)


def test_depth_deepens_monotonically_holds_then_releases():
    s = press_schedule(PressProfile(depth=0.010, press_s=0.1, hold_s=0.02, release_s=0.02), 1000.0)
    press = s.phases == PRESS
    assert np.all(np.diff(s.depths[press]) > 0)
    np.testing.assert_allclose(s.depths[press][1:] - s.depths[press][:-1], 1e-4, atol=1e-12)
    assert np.all(s.depths[s.phases == HOLD] == 0.010) and (s.phases == HOLD).sum() == 20
    rel = s.depths[s.phases == RELEASE]
    assert rel[0] == 0.010 and np.all(np.diff(rel) < 0) and rel[-1] == pytest.approx(5e-4)


@pytest.mark.parametrize('shape', ['linear', 'smooth'])
def test_time_at_depth_inverts_the_profile(shape):
    prof = PressProfile(press_s=0.03, shape=shape)
    # (the smooth ramp ends with zero velocity: its last instant is ill-conditioned to invert)
    t = np.linspace(0.0, 0.03, 31)[:-1]
    np.testing.assert_allclose(prof.time_at_depth(prof.depth_at(t)), t, atol=1e-12)
    assert prof.time_at_depth(0.02) == np.inf and prof.time_at_depth(-1.0) == 0.0


def test_smooth_profile_starts_and_ends_at_rest():
    s = press_schedule(PressProfile(press_s=0.1, shape='smooth'), 1000.0)
    d = s.depths[s.phases == PRESS]
    assert np.all(np.diff(d) >= 0)
    assert d[1] - d[0] < 1e-6 and d[-1] > 0.00999      # zero velocity at both ends


def test_contact_onset_is_where_the_first_taxel_touches():
    obj = ball()
    clear = press_clearance(obj, 64, [[0.0, 0.0, 0.0]])[0]
    onset = contact_onset_depth(clear)
    # the taxel centre nearest the apex, at planar distance rho: onset = a - sqrt(a^2 - rho^2)
    pitch, a = 0.004, 0.03 + 0.002
    c = (np.arange(64) - 31.5) * pitch
    rho2 = np.min((c[None, :] - 0.0021) ** 2 + (-c[:, None] + 0.0013) ** 2)
    assert onset == pytest.approx(a - np.sqrt(a * a - rho2), abs=1e-15) and onset > 0
    sched = press_schedule(PressProfile(), 1000.0)
    ds = generate_press_dataset([obj], sched, perturbations=[0], noise_sigma=0.0, progress=False)
    touching = np.flatnonzero(ds.frames[0].max(axis=1) > 0)
    first = touching[0]
    assert sched.depths[first] > onset >= sched.depths[first - 1]
    assert ds.onset_time[0] == pytest.approx(onset / 0.01 * 0.1)
    tso = ds.time_since_onset[0]
    assert tso[first - 1] < 0 <= tso[first]


def test_every_frame_is_the_single_press_at_that_depth():
    obj = block()
    sched = press_schedule(PressProfile(press_s=0.02, hold_s=0.002, release_s=0.002,
                                        approach_s=0.002), 1000.0)
    pose = [[4.0, 2.0, 15.0]]
    ds = generate_press_dataset([obj], sched, n_side=16, perturbations=np.array(pose),
                                noise_sigma=0.0, progress=False)
    for f in np.flatnonzero(sched.depths >= 0):
        ref = press_batch(obj, pose, 16, float(sched.depths[f]))[0]
        np.testing.assert_array_equal(ds.frames[0, f].reshape(16, 16), ref)
    assert np.all(ds.frames[0, sched.depths < 0] == 0)


def test_press_noise_is_seeded_per_press():
    sched = press_schedule(PressProfile(press_s=0.005, hold_s=0.0, release_s=0.0,
                                        approach_s=0.001), 1000.0)
    kw = dict(n_side=8, progress=False)
    a = generate_press_dataset([block(), ball()], sched, perturbations=[0, 7], seed=3, **kw)
    b = generate_press_dataset([block(), ball()], sched, perturbations=[0, 7], seed=3, **kw)
    c = generate_press_dataset([block(), ball()], sched, perturbations=[0, 7], seed=4, **kw)
    alone = generate_press_dataset([block()], sched, perturbations=[7], seed=3, **kw)
    assert a.frames.tobytes() == b.frames.tobytes()
    assert a.frames.tobytes() != c.frames.tobytes()
    # one press's noise does not depend on the other presses simulated with it
    assert alone.frames[0].tobytes() == a.frames[1].tobytes()
    assert a.frames.dtype == np.float32 and a.frames.min() >= 0 and a.frames.max() <= 0.02


def test_transform_stores_features_and_the_dataset_describes_every_press():
    sched = press_schedule(PressProfile(press_s=0.004, hold_s=0.001, release_s=0.0,
                                        approach_s=0.001), 1000.0)
    rows = np.random.default_rng(0).standard_normal((5, 64)).astype(np.float32)

    def measure(flat):
        return flat @ rows.T
    ds = generate_press_dataset([block(), ball()], sched, n_side=8, perturbations=[0, 1, 2],
                                transform=measure, transform_name='gauss5', progress=False)
    img = generate_press_dataset([block(), ball()], sched, n_side=8, perturbations=[0, 1, 2],
                                 progress=False)
    assert ds.frames.shape == (6, len(sched), 5) and img.frames.shape == (6, len(sched), 64)
    np.testing.assert_array_equal(ds.frames, img.frames @ rows.T)
    assert ds.meta['transform'] == 'gauss5' and img.meta['transform'] == 'image'
    assert ds.labels.tolist() == [0, 0, 0, 1, 1, 1] and ds.perturbation.tolist() == [0, 1, 2] * 2
    assert ds.time_since_onset.shape == (6, len(sched))
    sub = ds.subset(ds.labels == 1)
    assert len(sub) == 3 and np.array_equal(sub.frames, ds.frames[3:])


@pytest.mark.parametrize('kwargs, match', [
    ({'depth': 0.0}, 'depth'), ({'depth': 0.03}, 'depth'), ({'press_s': 0.0}, 'press_s'),
    ({'hold_s': -1.0}, 'hold_s'), ({'shape': 'cubic'}, 'shape'),
])
def test_bad_profiles_are_rejected(kwargs, match):
    with pytest.raises(ValueError, match=match):
        PressProfile(**kwargs)


def test_bad_schedule_and_dataset_arguments_are_rejected():
    with pytest.raises(ValueError, match='rate_hz'):
        press_schedule(PressProfile(), 0.0)
    with pytest.raises(ValueError, match='PressProfile'):
        press_schedule('fast', 1000.0)
    with pytest.raises(ValueError, match='seed'):
        generate_press_dataset([ball()], seed=-1, progress=False)
    with pytest.raises(ValueError, match='transform'):
        generate_press_dataset([ball()], press_schedule(PressProfile(press_s=0.002, hold_s=0,
                                                                     release_s=0, approach_s=0)),
                               n_side=4, perturbations=[0], transform=lambda x: x[:1],
                               progress=False)
