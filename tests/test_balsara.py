"""The Balsara factor f = |div v| / (|div v| + |curl v| + 1e-4 c / h) (physics/balsara.py) on prescribed
velocity fields of a water block: ~1 in uniform compression, ~0 in rigid rotation and in simple shear.
(test_av_switch.py checks what the factor does to the artificial viscosity's heating.)"""

import jax.numpy as jnp
import numpy as np
from scenes import one_block_toml

from awj_jax.config import parse_scene
from awj_jax.physics import balsara
from awj_jax.physics.pair_inputs import PairInputs
from awj_jax.physics.pairs import build_pairs
from awj_jax.pytree import replace
from awj_jax.scene import build

DX, N = 1.0e-4, 20  # a 20 x 20 block of water
RATE = 1.0e5  # velocity gradient scale [1/s], well above the floor 1e-4 c / h ~ 1e3 / s


def _factor(field):
    """(f (N,), x (N, 2), interior (N,) bool) for v = field(x - centre)."""
    b = build(parse_scene(one_block_toml("water", (0.0, 0.0), (N * DX, N * DX), role="fluid", name="balsara",
                                         lower=(0.0, 0.0), upper=(N * DX, N * DX), dx=DX, precision="float64",
                                         t_end=1e-6)))
    model, params, p = b.model, b.params, b.particles
    x = np.asarray(p.x)
    v = field(x - 0.5 * N * DX)
    _, c = params.materials.pressure_and_sound_speed(model.kinds, p.mat, p.rho, p.e)
    p = replace(p, v=jnp.asarray(v), c=c)
    inp = PairInputs(mass=p.mass, rho=p.rho, c=p.c, vx=p.v[:, 0], vy=p.v[:, 1], ux=p.v[:, 0], uy=p.v[:, 1],
                     mat=p.mat, moving=p.moving, eta=p.rho, Ap=jnp.zeros_like(p.rho))
    idx = model.search.allocate(p.x).idx
    f = balsara.factor(model, inp, p, idx, lambda ib, r: build_pairs(model, p.x, p.active, ib, r))
    margin = 3 * DX  # beyond the kernel support from the free surface
    interior = np.all((x > margin) & (x < N * DX - margin), axis=1)
    return np.asarray(f), x, interior


def test_uniform_compression_keeps_the_viscosity(x64):
    """v = -a (x - x_c): div v = -2a, curl v = 0, so f = 2a / (2a + 1e-4 c / h) ~ 1."""
    f, _, interior = _factor(lambda r: -RATE * r)
    assert interior.sum() > 100
    assert np.all(f[interior] > 0.99) and np.all(f < 1.0)


def test_rigid_rotation_drops_the_viscosity(x64):
    """v = w (-(y - y_c), x - x_c): div v = 0, curl v = 2w, so f ~ 0."""
    f, _, interior = _factor(lambda r: RATE * np.c_[-r[:, 1], r[:, 0]])
    assert np.all(f[interior] < 1e-6)


def test_simple_shear_drops_the_viscosity(x64):
    """v = (s (y - y_c), 0): div v = 0, |curl v| = s, so f ~ 0."""
    f, _, interior = _factor(lambda r: RATE * np.c_[r[:, 1], 0 * r[:, 0]])
    assert np.all(f[interior] < 1e-6)


def test_the_factor_is_the_ratio_of_the_pass_sums(x64):
    """A mix of compression and rotation, v = a (-(x - x_c) - k (y - y_c), k (x - x_c) - (y - y_c)), has
    div v = -2a and curl v = 2 a k: f = 1 / (1 + k + floor) in the interior (k = 3: f ~ 1/4)."""
    k = 3.0
    f, _, interior = _factor(lambda r: RATE * np.c_[-r[:, 0] - k * r[:, 1], k * r[:, 0] - r[:, 1]])
    np.testing.assert_allclose(f[interior], 1.0 / (1.0 + k), rtol=0.01)
