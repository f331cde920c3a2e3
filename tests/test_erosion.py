"""Erosion rates of a fed cut (awj_jax/erosion.py): the fits, the grains a stream delivers, a run's rates."""

import numpy as np
import pytest

from awj_jax.config import load_scene
from awj_jax.erosion import REMOVED, Stream, removed_mass, run_rates, slopes, stream_of, target_surface


@pytest.fixture(scope="module")
def fed():
    return load_scene("cutting-long")[0]


def test_slopes_are_least_squares_over_t0_on():
    t = np.linspace(0.0, 1.0, 11)
    rows = np.stack([2.0 + 3.0 * t, np.where(t < 0.5, 0.0, 5.0 * (t - 0.5)), np.full_like(t, np.nan)])
    got = slopes(t, rows, t0=0.5)
    np.testing.assert_allclose(got[:2], [3.0, 5.0], rtol=1e-12)  # the kink before t0 is left out
    assert np.isnan(got[2])  # no finite values
    assert np.isnan(slopes(t, rows[0], t0=0.85)[0])  # two points are not a fit


def test_stream_books():
    s = Stream(arrivals=np.asarray([1.0, 2.0, 2.0, 5.0]), grain_mass=0.25, diameter=2.0, speed=2.0)
    assert [s.delivered(t) for t in (0.5, 1.0, 2.0, 4.9, 9.0)] == [0, 1, 3, 3, 4]
    assert s.delivered_mass(3.0) == 0.25 * 3  # grains arrived by 3 - D / v = 2 s
    assert removed_mass({k: np.ones((2, 3)) * (i + 1) for i, k in enumerate(REMOVED)}).tolist() == [[6.0] * 3] * 2


def test_stream_of_a_fed_scene(fed):
    stream = stream_of(fed)
    assert stream.arrivals.size > 0 and np.all(np.diff(stream.arrivals) >= 0.0)
    jet = next(b for b in fed.blocks if b.name == fed.inflow.jet)
    assert stream.speed == pytest.approx(abs(jet.velocity[1]))
    assert stream.grain_mass > 0.0 and stream.diameter > 0.0
    # the first grain is in the jet above the target: it arrives after at least its gap over the speed
    assert stream.arrivals[0] >= (jet.lower[1] - target_surface(fed) - stream.diameter) / stream.speed - 1e-12
    assert not np.array_equal(stream_of(fed, seed=11).arrivals, stream.arrivals)  # another seed, other grains


def test_target_surface_and_a_scene_without_target(fed):
    assert target_surface(fed) == max(b.bounds[1][1] for b in fed.blocks if b.role == "solid")
    water, _ = load_scene("water-hammer")
    with pytest.raises(ValueError, match="has no target"):
        target_surface(water)
    with pytest.raises(ValueError, match="no grains fed through an inlet"):
        stream_of(water)


def test_run_rates_of_a_kerf_table(fed):
    stream = stream_of(fed)
    t0 = max(0.0, float(stream.arrivals[0]))
    t = np.linspace(0.0, 2 * t0 + 4e-6, 21)
    grow = np.clip(t - t0, 0.0, None)
    table = {"time": t, "depth": 7.0 * grow, "mass_detached": 0.5 * grow, "mass_eroded": 0.25 * grow,
             "mass_outflow": 0.25 * grow}
    r = run_rates(fed, table)
    assert r["t0"] == t0
    assert r["depth_rate"] == pytest.approx(7.0, rel=1e-9) and r["removal_rate"] == pytest.approx(1.0, rel=1e-9)
    assert r["removed_mass"] == pytest.approx(grow[-1])
    assert r["grains_arrived"] == stream.delivered(t[-1])
    assert r["delivered_mass"] == stream.delivered_mass(t[-1])
    assert r["delivered_mass"] > 0.0
    assert r["erosion_ratio"] == pytest.approx(grow[-1] / r["delivered_mass"], rel=1e-12)
