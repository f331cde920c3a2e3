"""Axisymmetric (r-z) rates and mirror planes on prescribed fields with known answers."""

import jax.numpy as jnp
import numpy as np
import pytest
from scenes import one_block_toml

from awj_jax.config import parse_scene
from awj_jax.integrate import compute_rates
from awj_jax.pytree import replace
from awj_jax.scene import build
from awj_jax.schema import ConfigError

DX = 1.0e-3


def _axi(extra_domain="", nr=20, nz=30):
    return build(parse_scene(one_block_toml("copper-ofhc", (0.0, 0.0), (nr * DX, nz * DX), name="axi",
                                            lower=(0.0, 0.0), upper=((nr + 10) * DX, nz * DX), dx=DX,
                                            precision="float64", t_end=1e-6,
                                            domain='geometry = "axisymmetric"\n' + extra_domain)))


def _rates(built, v=None, rho=None):
    p = built.particles
    if v is not None:
        p = replace(p, v=jnp.asarray(v))
    if rho is not None:
        p = replace(p, rho=jnp.asarray(rho))
    nbrs = built.model.search.allocate(p.x)
    return compute_rates(built.model, built.params, p, nbrs.idx)


def _interior(x, nr=20, nz=30, margin=4):
    return (x[:, 0] < (nr - margin) * DX) & (x[:, 1] > margin * DX) & (x[:, 1] < (nz - margin) * DX)


def test_masses_are_per_radian(x64):
    b = _axi()
    x = np.asarray(b.particles.x)
    assert np.allclose(np.asarray(b.particles.mass), 8960.0 * x[:, 0] * DX * DX)


def test_radial_expansion_divergence_and_hoop_rate(x64):
    """v = (a r, 0): div v = 2a everywhere, the axis rows included; eps_dot_thth = a."""
    b = _axi()
    x = np.asarray(b.particles.x)
    a = 100.0
    r, _ = _rates(b, v=np.c_[a * x[:, 0], 0 * x[:, 0]])
    inner = _interior(x)
    rel = np.asarray(r.drho)[inner] / np.asarray(b.particles.rho)[inner] / (-2 * a) - 1
    print(f"divergence error: max {np.abs(rel).max():.2e} (axis rows {np.abs(rel[x[inner, 0] < 2 * DX]).max():.2e})")
    assert np.abs(rel).max() < 0.02  # cubic-spline sum error at h = 1.3 dx, not an axis artefact
    G = 46.27e9
    dS = np.asarray(r.dS)[inner]
    # eps_dot = diag(a, 0, a) (r, z, theta): deviator rate 2G (a/3, -2a/3, 0, a/3)
    assert np.allclose(dS[:, 3], 2 * G * a / 3, rtol=0.02)
    assert np.allclose(dS[:, 1], -4 * G * a / 3, rtol=0.02)


def test_uniform_pressure_equilibrium_and_the_known_axis_imbalance(x64):
    """(1/r rho) d(r sigma)/dr of the pair sum must cancel the hoop term. It does to 1e-3 beyond
    the first two rows; on the first row the even axis ghosts leave the documented outward push
    of about p/(rho dx) (physics/fluid.py, known limitation), which is measured and bounded here."""
    b = _axi()
    x = np.asarray(b.particles.x)
    r, q = _rates(b, v=np.zeros((b.particles.n, 2)), rho=np.full(b.particles.n, 8960.0 * 1.01))
    p = float(q.p[0])
    scale = p / (8960.0 * DX)
    a = np.abs(np.asarray(r.dv)) / scale
    inner = _interior(x)
    rows = {k: a[inner & (np.abs(x[:, 0] - (k + 0.5) * DX) < 0.1 * DX)].max() for k in range(4)}
    beyond = a[inner & (x[:, 0] > 2 * DX)].max()
    print(f"uniform p = {p / 1e6:.0f} MPa: |dv/dt| / (p / rho dx) by row {rows}; beyond row 2: {beyond:.2e}")
    assert beyond < 1e-3
    assert rows[0] < 1.5 and rows[1] < 0.1
    assert np.all(np.asarray(r.dv)[inner & (x[:, 0] < DX), 0] > 0)  # outward, as documented


def test_anvil_mirror_is_a_frictionless_rigid_wall(x64):
    """With mirror_y a bar moving down at uniform speed sees the anvil: the bottom rows decelerate,
    and a tangential velocity feels no friction from the mirror."""
    b = _axi(extra_domain="mirror_y = true")
    x = np.asarray(b.particles.x)
    n = b.particles.n
    r, _ = _rates(b, v=np.tile([0.0, -50.0], (n, 1)))
    bottom = (x[:, 1] < DX) & (x[:, 0] < 15 * DX)
    top = (x[:, 1] > 10 * DX) & (x[:, 1] < 20 * DX) & (x[:, 0] < 15 * DX)
    assert np.all(np.asarray(r.dv)[bottom, 1] > 0)  # pushed up by the anvil
    assert np.abs(np.asarray(r.dv)[top]).max() < 1e-6 * np.abs(np.asarray(r.dv)[bottom, 1]).max()
    # a plane-strain block sliding along an anvil mirror: no tangential force from the mirror
    text = one_block_toml("copper-ofhc", (0.0, 0.0), (30 * DX, 10 * DX), name="slide", lower=(0.0, 0.0),
                          upper=(30 * DX, 20 * DX), dx=DX, periodic_x=True, domain="mirror_y = true",
                          precision="float64", t_end=1e-6)
    bs = build(parse_scene(text))
    r, _ = _rates(bs, v=np.tile([20.0, 0.0], (bs.particles.n, 1)))
    assert np.abs(np.asarray(r.dv)).max() < 1e-6


def test_a_particle_crossing_a_symmetry_plane_is_reflected_not_lost(x64):
    """drift swaps a particle that crossed the anvil (y = 0) or the axis (x = 0) with its ghost image:
    position and normal velocity mirrored, S_xy sign changed, still active (it used to leave the box)."""
    from awj_jax import integrate

    b = _axi(extra_domain="mirror_y = true")
    model, parts = b.model, b.particles
    x = np.asarray(parts.x)
    low = int(np.argmin(x[:, 1] + 1e-3 * x[:, 0]))  # bottom row, nearest the axis
    side = int(np.argmin(x[:, 0] + 1e-3 * np.abs(x[:, 1] - 15 * DX)))  # axis column, mid-height
    x = x.copy()
    v = np.zeros_like(x)
    x[low] = [5 * DX, 0.01 * DX]
    v[low] = [3.0, -1000.0]
    x[side] = [0.01 * DX, 15.5 * DX]
    v[side] = [-1000.0, 2.0]
    S = np.zeros((parts.n, 4))
    S[[low, side], 2] = 1.0e6
    parts = replace(parts, x=jnp.asarray(x), v=jnp.asarray(v), solid=replace(parts.solid, S=jnp.asarray(S)))
    state = integrate.init_state(model, b.params, parts, model.search.allocate(parts.x))
    dt = 3.0e-8  # drifts 0.03 dx: both cross their plane by 0.02 dx
    state = replace(state, dt=jnp.asarray(dt))
    half, _ = integrate.drift(model, state)
    a = np.asarray(state.rates.dv)
    dS = np.asarray(state.rates.dS)
    for i, axis in ((low, 1), (side, 0)):
        v_half = v[i] + 0.5 * dt * a[i]
        x_free = x[i] + dt * v_half
        assert x_free[axis] < 0.0  # it did cross
        mirror = np.ones(2)
        mirror[axis] = -1.0
        np.testing.assert_allclose(np.asarray(half.x)[i], mirror * x_free, rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(np.asarray(half.v)[i], mirror * v_half, rtol=1e-12)
        assert float(half.solid.S[i, 2]) == pytest.approx(-(1.0e6 + 0.5 * dt * dS[i, 2]), rel=1e-12)
        assert bool(half.active[i])
    assert bool(np.all(np.asarray(half.active)))


@pytest.mark.parametrize("domain, msg", [
    ('lower = [1.0e-3, 0.0]\nupper = [0.03, 0.03]\ngeometry = "axisymmetric"', "must be 0"),
    ('lower = [0.0, 0.0]\nupper = [0.03, 0.03]\ngeometry = "axisymmetric"\nmirror_x = false', "mirror_x"),
    ('lower = [0.0, 0.0]\nupper = [0.03, 0.03]\nperiodic_y = true\nmirror_y = true', "exclude"),
])
def test_geometry_errors_name_the_field(domain, msg):
    text = one_block_toml("copper-ofhc", (1.0e-3, 0.0), (0.01, 0.01), name="bad", lower=None, upper=None,
                          domain=domain, dx=DX, t_end=1e-6)
    with pytest.raises(ConfigError, match=msg):
        parse_scene(text)
