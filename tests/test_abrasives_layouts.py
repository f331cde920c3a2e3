"""Abrasive layouts: geometry constraints, distributions (KS tests), determinism, batching, errors."""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from awj_jax.abrasives import (
    check_layout,
    explicit_layout,
    grain_vertices,
    layer_capacity,
    layers_capacity,
    layout_params,
    polygon_area,
    sample_layout,
    square,
    triangle,
)

H = 1.0e-4  # triangle height [m]
TRI = triangle(H)
R_C = 2 * H / 3  # circumradius
D = 4 * H / 3  # circumscribed diameter
N_KEYS = 200
KEYS = jax.random.split(jax.random.key(2021), N_KEYS)
batched = jax.jit(jax.vmap(sample_layout, in_axes=(None, 0)))

# Sparse layers: 2 grains on a usable line of 29 D. Dense: 6 grains on 6.5 D (7 fit).
SPARSE = dict(width=30 * D, length=15 * D)
DENSE_WIDTH = 7.5 * D  # usable line 6.5 D


# ---------------------------------------------------------------- Kolmogorov-Smirnov helpers


def kolmogorov_sf(lam):
    """P(K > lam) for the Kolmogorov distribution."""
    if lam < 0.2:
        return 1.0
    j = np.arange(1, 101)
    return float(np.clip(2.0 * np.sum((-1.0) ** (j - 1) * np.exp(-2.0 * j**2 * lam**2)), 0.0, 1.0))


def ks_1samp(x, cdf):
    """(D, asymptotic p-value) of the one-sample KS test, Stephens' small-sample correction."""
    x = np.sort(np.asarray(x, dtype=np.float64))
    n = x.size
    f = cdf(x)
    d = max(np.max(np.arange(1, n + 1) / n - f), np.max(f - np.arange(n) / n))
    sn = math.sqrt(n)
    return d, kolmogorov_sf((sn + 0.12 + 0.11 / sn) * d)


def ks_2samp(a, b):
    """(D, asymptotic p-value) of the two-sample KS test."""
    a, b = np.sort(np.asarray(a, np.float64)), np.sort(np.asarray(b, np.float64))
    grid = np.concatenate([a, b])
    cdf_a = np.searchsorted(a, grid, side="right") / a.size
    d = np.max(np.abs(cdf_a - np.searchsorted(b, grid, side="right") / b.size))
    ne = math.sqrt(a.size * b.size / (a.size + b.size))
    return d, kolmogorov_sf((ne + 0.12 + 0.11 / ne) * d)


def uniform_cdf(lo, hi):
    return lambda x: np.clip((x - lo) / (hi - lo), 0.0, 1.0)


def uniform_configuration_cdf(k, lo, usable, d):
    """Exact one-grain marginal CDF of the uniform distribution over non-overlapping layers.

    Grain i (1-based, left to right) sits at lo + U_(i) + (i-1) d, U_(i) the i-th order statistic of
    k uniforms on [0, usable - (k-1) d]: P(U_(i) <= t) = P(Binomial(k, t / free) >= i).
    """
    free = usable - (k - 1) * d
    i = np.arange(1, k + 1)

    def cdf(x):
        t = np.clip((np.asarray(x)[..., None] - lo - (i - 1) * d) / free, 0.0, 1.0)
        total = np.zeros(t.shape)
        for j in range(k + 1):
            total += np.where(j >= i, math.comb(k, j) * t**j * (1.0 - t) ** (k - j), 0.0)
        return total.mean(axis=-1)

    return cdf


def reference_rsa(rng, n_layers, k, lo, hi, d, tries):
    """The source paper's procedure written plainly: grain after grain, re-draw until it overlaps nothing."""
    out = []
    for _ in range(n_layers):
        xs = []
        for _ in range(k):
            for _ in range(tries):
                c = rng.uniform(lo, hi)
                if all(abs(c - x) >= d for x in xs):
                    xs.append(c)
                    break
            else:
                break
        if len(xs) == k:
            out.append(np.sort(xs))
    return np.array(out)


def test_ks_helpers_agree_with_scipy():
    stats = pytest.importorskip("scipy.stats")
    rng = np.random.default_rng(0)
    x, y = rng.uniform(size=500), rng.uniform(size=300) ** 1.2
    d, p = ks_1samp(y, uniform_cdf(0.0, 1.0))
    ref = stats.kstest(y, "uniform", method="asymp")
    assert d == pytest.approx(ref.statistic, rel=1e-12) and p == pytest.approx(ref.pvalue, rel=0.1, abs=1e-3)
    d, p = ks_2samp(x, y)
    ref = stats.ks_2samp(x, y, method="asymp")
    assert d == pytest.approx(ref.statistic, rel=1e-12) and p == pytest.approx(ref.pvalue, rel=0.1, abs=1e-3)


# ---------------------------------------------------------------- layouts as numpy, for the checks


def as_numpy(layout, n_layers, k):
    c = np.asarray(layout.centres, np.float64)
    return c[..., 0].reshape(*c.shape[:-2], n_layers, k), c[..., 1].reshape(*c.shape[:-2], n_layers, k)


def assert_valid_random(params, layout, tol=1e-6):
    n_l, k = params.n_layers, params.per_layer
    x, y = as_numpy(layout, n_l, k)
    assert np.all(np.asarray(layout.ok))
    assert np.all(np.diff(x, axis=-1) >= D * (1 - tol))  # >= 2 r_c apart
    assert np.all(x >= -params.width / 2 + R_C * (1 - tol)) and np.all(x <= params.width / 2 - R_C * (1 - tol))
    spacing = params.length / n_l
    assert spacing >= D * (1 - tol)
    np.testing.assert_allclose(y, (np.arange(n_l)[:, None] + 0.5) * spacing + 0 * x, rtol=1e-6)


@pytest.fixture(scope="module")
def sparse():
    params = layout_params("random", TRI, layers=15, per_layer=2, **SPARSE)
    return params, batched(params, KEYS)


@pytest.fixture(scope="module")
def sparse_sequential():
    params = layout_params("random", TRI, layers=15, per_layer=2, sampler="sequential", tries=200, **SPARSE)
    return params, batched(params, KEYS)


@pytest.fixture(scope="module")
def dense():
    params = layout_params("random", TRI, DENSE_WIDTH, 10 * D, layers=10, per_layer=6, orientation="full")
    return params, batched(params, KEYS)


# ---------------------------------------------------------------- the random layout


def test_concentration_and_counts():
    width, length, phi = 1.0e-3, 3.0e-3, 0.10
    params = layout_params("random", TRI, width, length, phi=phi)
    n_all = round(phi * width * length / TRI.area)
    assert n_all == 52 and params.n_grains == 52 and (params.n_layers, params.per_layer) == (13, 4)
    assert abs(params.concentration - phi) <= 0.5 * TRI.area / (width * length)
    assert params.n_layers <= layers_capacity(TRI, length) == 22
    assert params.per_layer <= layer_capacity(TRI, width) == 7
    layout = sample_layout(params, jax.random.key(0))
    assert layout.centres.shape == (52, 2) and layout.angles.shape == (52,) and bool(layout.ok)
    check_layout(TRI, width, length, layout.centres, layout.angles)
    # A prime count is met as closely as the same-count-per-layer rule allows.
    params = layout_params("random", TRI, width, length, n_grains=31)
    assert abs(params.n_grains - 31) <= 1


def test_random_layout_geometry_over_keys(sparse, dense):
    for params, layouts in (sparse, dense):
        assert layouts.centres.shape == (N_KEYS, params.n_grains, 2)
        assert_valid_random(params, layouts)
    params, layouts = dense
    for b in range(0, N_KEYS, 40):  # exact polygon test on a few
        check_layout(TRI, params.width, params.length, layouts.centres[b], layouts.angles[b])


def test_generated_grains_are_the_intended_triangle(dense):
    _, layouts = dense
    verts = np.asarray(grain_vertices(TRI, layouts), np.float64)  # (keys, N, 3, 2)
    sides = np.linalg.norm(np.roll(verts, -1, axis=-2) - verts, axis=-1)
    np.testing.assert_allclose(sides, 2 * H / math.sqrt(3), rtol=1e-5)
    np.testing.assert_allclose(verts.mean(axis=-2), np.asarray(layouts.centres), rtol=0, atol=1e-6 * H)
    np.testing.assert_allclose(polygon_area(verts), math.sqrt(3) * H**2 / 3, rtol=1e-5)


def test_sparse_layer_is_uniform(sparse):
    params, layouts = sparse
    lo, hi = -params.width / 2 + R_C, params.width / 2 - R_C
    x = np.asarray(layouts.centres[..., 0]).ravel()
    _, p = ks_1samp(x, uniform_cdf(lo, hi))
    assert p > 1e-3, p


def test_dense_uniform_configuration_matches_its_exact_marginal(dense):
    params, layouts = dense
    lo, usable = -params.width / 2 + R_C, params.width - 2 * R_C
    x = np.asarray(layouts.centres[..., 0]).ravel()
    _, p_exact = ks_1samp(x, uniform_configuration_cdf(6, lo, usable, D))
    assert p_exact > 1e-3, p_exact
    _, p_uniform = ks_1samp(x, uniform_cdf(lo, lo + usable))  # the marginal piles up at the walls
    assert p_uniform < 1e-10, p_uniform
    # The k+1 gaps of a uniform configuration are exchangeable: each is free * Beta(1, k).
    xs, _ = as_numpy(layouts, params.n_layers, 6)
    free = usable - 5 * D
    gaps = np.concatenate([xs[..., :1] - lo, np.diff(xs, axis=-1) - D, lo + usable - xs[..., -1:]], axis=-1) / free
    _, p_gaps = ks_1samp(gaps.ravel(), lambda t: 1.0 - (1.0 - np.clip(t, 0, 1)) ** 6)
    assert p_gaps > 1e-3, p_gaps


def test_orientations_uniform(sparse, dense):
    _, layouts = sparse  # "symmetric": [0, 2 pi / 3) for the triangle
    theta = np.asarray(layouts.angles).ravel()
    assert theta.min() >= 0.0 and theta.max() < 2 * np.pi / 3
    _, p = ks_1samp(theta, uniform_cdf(0.0, 2 * np.pi / 3))
    assert p > 1e-3, p
    _, layouts = dense  # "full": [0, 2 pi)
    _, p = ks_1samp(np.asarray(layouts.angles).ravel(), uniform_cdf(0.0, 2 * np.pi))
    assert p > 1e-3, p


def test_same_key_same_layout_different_keys_differ(sparse):
    params, layouts = sparse
    keys = jnp.stack([KEYS[0], KEYS[1], KEYS[0]])
    again = batched(params, jnp.concatenate([keys, KEYS[3:64]]))  # 64 keys in one call
    assert again.centres.shape == (64, params.n_grains, 2)
    np.testing.assert_array_equal(np.asarray(again.centres[0]), np.asarray(again.centres[2]))
    np.testing.assert_array_equal(np.asarray(again.angles[0]), np.asarray(again.angles[2]))
    np.testing.assert_array_equal(np.asarray(again.centres[0]), np.asarray(layouts.centres[0]))
    assert not np.any(np.asarray(again.centres[0, :, 0]) == np.asarray(again.centres[1, :, 0]))
    one = jax.jit(sample_layout)(params, KEYS[5])  # unbatched call == its row of the batch
    np.testing.assert_allclose(np.asarray(one.centres), np.asarray(layouts.centres[5]), rtol=1e-6)
    np.testing.assert_allclose(np.asarray(one.angles), np.asarray(layouts.angles[5]), rtol=1e-6)


def test_full_layer_fits_with_uniform_configuration():
    width = 8 * D  # usable 7 D: exactly 8 grains fit, touching
    params = layout_params("random", TRI, width, 2 * D, layers=2, per_layer=8)
    assert layer_capacity(TRI, width) == 8
    layout = sample_layout(params, jax.random.key(3))
    x, _ = as_numpy(layout, 2, 8)
    np.testing.assert_allclose(np.diff(x, axis=-1), D, rtol=1e-5)
    np.testing.assert_allclose(x[:, 0], -width / 2 + R_C, rtol=1e-5)


# ---------------------------------------------------------------- the sequential (source paper's) sampler


def test_sequential_sparse_agrees_with_uniform(sparse, sparse_sequential):
    params, layouts = sparse_sequential
    assert_valid_random(params, layouts)
    lo, hi = -params.width / 2 + R_C, params.width / 2 - R_C
    x = np.asarray(layouts.centres[..., 0]).ravel()
    _, p = ks_1samp(x, uniform_cdf(lo, hi))
    assert p > 1e-3, p
    _, p2 = ks_2samp(x, np.asarray(sparse[1].centres[..., 0]).ravel())
    assert p2 > 1e-3, p2


def test_sequential_dense_matches_reference_rsa():
    k, width = 10, 16 * D  # 10 grains on a usable line of 15 D
    params = layout_params("random", TRI, width, 10 * D, layers=10, per_layer=k, sampler="sequential", tries=300)
    layouts = batched(params, KEYS)
    ok = np.asarray(layouts.ok)
    assert ok.mean() > 0.9
    x, _ = as_numpy(layouts, 10, k)
    good = np.asarray(layouts.placed).reshape(N_KEYS, 10, k).all(axis=-1)
    x = x[good]  # (layers that filled, k)
    assert np.all(np.diff(x, axis=-1) >= D * (1 - 1e-6))
    lo, usable = -width / 2 + R_C, width - 2 * R_C
    ref = reference_rsa(np.random.default_rng(7), 600, k, lo, lo + usable, D, 300)
    _, p = ks_2samp(x.ravel(), ref.ravel())
    assert p > 1e-3, p
    _, p_gap = ks_2samp(np.diff(x, axis=-1).ravel(), np.diff(ref, axis=-1).ravel())
    assert p_gap > 1e-3, p_gap
    # ... and sequential adsorption is not the uniform distribution over configurations: its gaps
    # between neighbours are not free * Beta(1, k).
    free = usable - (k - 1) * D
    gaps = (np.diff(x, axis=-1) - D).ravel() / free
    _, p_uc = ks_1samp(gaps, lambda t: 1.0 - (1.0 - np.clip(t, 0, 1)) ** k)
    assert p_uc < 1e-6, p_uc


def test_sequential_jam_returns_failure():
    params = layout_params("random", TRI, DENSE_WIDTH, 2 * D, layers=2, per_layer=7, sampler="sequential", tries=100)
    layouts = batched(params, KEYS[:16])  # 7 fit only packed tight: adsorption jams first
    ok, placed = np.asarray(layouts.ok), np.asarray(layouts.placed)
    assert not ok.any()
    n_placed = placed.reshape(16, 2, 7).sum(axis=-1)
    assert n_placed.min() >= 4 and n_placed.max() <= 6
    x = np.asarray(layouts.centres[..., 0])
    assert np.all(np.isnan(x[~placed])) and np.all(np.isfinite(x[placed]))


def test_sequential_profile_inverse_cdf():
    profile = (1.0, 0.0, 2.0, 1.0)  # the source paper's p_k over four equal sub-intervals
    params = layout_params("random", TRI, layers=15, per_layer=1, sampler="sequential", tries=10, profile=profile,
                           **SPARSE)
    layouts = batched(params, KEYS)
    lo, hi = -params.width / 2 + R_C, params.width / 2 - R_C
    knots = np.linspace(lo, hi, 5)
    cum = np.concatenate([[0.0], np.cumsum(profile) / sum(profile)])
    x = np.asarray(layouts.centres[..., 0]).ravel()
    _, p = ks_1samp(x, lambda v: np.interp(v, knots, cum))
    assert p > 1e-3, p
    assert not np.any((x > knots[1]) & (x < knots[2]))


# ---------------------------------------------------------------- rows, lattice, explicit


def test_rows_and_uniform_lattice():
    width, length = 1.0e-3, 3.0e-3
    for kind in ("single-row", "double-row", "uniform"):
        params = layout_params(kind, TRI, width, length, phi=0.04)
        layout = sample_layout(params, jax.random.key(0))
        c = np.asarray(layout.centres, np.float64)
        n = params.n_grains
        assert n == round(0.04 * width * length / TRI.area) == 21
        check_layout(TRI, width, length, c, layout.angles)
        np.testing.assert_allclose(np.asarray(layout.angles), 0.0)  # fixed orientation by default
        if kind == "single-row":
            np.testing.assert_allclose(c[:, 0], 0.0)
            np.testing.assert_allclose(c[:, 1], (np.arange(n) + 0.5) * length / n, rtol=1e-6)
        elif kind == "double-row":
            np.testing.assert_allclose(c[:, 0], np.where(np.arange(n) % 2 == 0, -width / 4, width / 4), rtol=1e-6)
            left, right = c[0::2, 1], c[1::2, 1]
            row = 2 * length / n
            np.testing.assert_allclose(np.diff(left), row, rtol=1e-5)
            np.testing.assert_allclose(right - left[: right.size], row / 2, rtol=1e-5)  # staggered by half
        else:
            k = params.per_layer
            x, _ = as_numpy(layout, params.n_layers, k)
            np.testing.assert_allclose(x, np.broadcast_to((np.arange(k) + 0.5) * width / k - width / 2, x.shape),
                                       rtol=1e-5, atol=1e-9)
            assert abs(params.concentration - 0.04) <= 0.5 * TRI.area / (width * length)
            assert (params.n_layers, k) == (7, 3)  # near-square cells: 1/3 mm across, 3/7 mm along


def test_explicit_layout_validation():
    width, length = 1.0e-3, 1.0e-3
    # Two triangles back to back, closer than 2 r_c, not overlapping: accepted by the exact test.
    centres = [[-0.5 * R_C - 1e-7, 5e-4], [0.5 * R_C + 1e-7, 5e-4]]
    layout = explicit_layout(TRI, width, length, centres, [np.pi, 0.0])
    assert bool(layout.ok) and layout.centres.shape == (2, 2)
    with pytest.raises(ValueError, match="grains 0 and 1 overlap"):
        explicit_layout(TRI, width, length, [[0.0, 5e-4], [0.5 * R_C, 5e-4]], [0.0, 0.0])
    with pytest.raises(ValueError, match="grain 1 .* pokes out of the jet"):
        explicit_layout(TRI, width, length, [[0.0, 5e-4], [width / 2 - 0.5 * R_C, 5e-4]], [0.0, 0.0])
    a = 1.0e-4  # squares side by side, touching
    sq = square(a)
    explicit_layout(sq, width, length, [[0.0, 5e-4], [a, 5e-4]], [np.pi / 4, np.pi / 4])
    with pytest.raises(ValueError, match="overlap"):
        explicit_layout(sq, width, length, [[0.0, 5e-4], [0.99 * a, 5e-4]], [np.pi / 4, np.pi / 4])
    with pytest.raises(ValueError, match=r"centres must be \(N, 2\)"):
        explicit_layout(sq, width, length, [[0.0, 5e-4]], [0.0, 1.0])


# ---------------------------------------------------------------- impossible requests


@pytest.mark.parametrize(
    ("kwargs", "words"),
    [
        (dict(kind="random", width=1e-3, length=3e-3, layers=3, per_layer=9), "at most 7 grains fit in a layer"),
        (dict(kind="random", width=1e-3, length=3e-3, layers=30, per_layer=2), "at most 22 layers fit"),
        (dict(kind="random", width=1e-3, length=3e-3, phi=0.5), "at most 154 grains fit in the jet"),
        (dict(kind="uniform", width=1e-3, length=3e-3, n_grains=200), "at most 154 grains fit"),
        (dict(kind="single-row", width=1e-3, length=3e-3, n_grains=23), "at most 22 grains fit"),
        (dict(kind="double-row", width=2.5e-4, length=3e-3, n_grains=4), "0 grains fit in a double row"),
        (dict(kind="random", width=1e-4, length=3e-3, n_grains=4), "0 grains fit"),
        (dict(kind="random", width=1e-3, length=3e-3, phi=1e-4), "N_all = 0"),
        (dict(kind="random", width=1e-3, length=3e-3, phi=0.1, layers=3, per_layer=2), "either phi"),
        (dict(kind="random", width=1e-3, length=3e-3, phi=0.1, profile=(1, 2)), "non-uniform profile"),
        (dict(kind="random", width=1e-3, length=3e-3, phi=0.1, sampler="rejection"), "unknown sampler"),
        (dict(kind="spiral", width=1e-3, length=3e-3, phi=0.1), "unknown layout kind"),
        (dict(kind="single-row", width=1e-3, length=3e-3, phi=0.01, layers=3), "not to 'single-row'"),
    ],
)
def test_impossible_requests_say_what_fits(kwargs, words):
    kind = kwargs.pop("kind")
    with pytest.raises(ValueError, match=words):
        layout_params(kind, TRI, **kwargs)
