import jax.numpy as jnp
import numpy as np
from helpers import box

from awj_jax.physics.gradients import velocity_gradient
from awj_jax.pytree import replace


def _linear_field(prep, grad, jitter=0.0, seed=0):
    p = prep.built.particles
    rng = np.random.default_rng(seed)
    x = np.asarray(p.x) + jitter * prep.scene.discretisation.dx * rng.uniform(-0.5, 0.5, p.x.shape)
    v = x @ np.asarray(grad).T
    return replace(p, x=jnp.asarray(x), v=jnp.asarray(v))


def test_corrected_gradient_is_exact_for_linear_fields_on_disordered_particles(x64):
    # A non-periodic box: the linear field is not periodic, and edge rows check the correction
    scene, prep = box(n=16, overrides=["domain.periodic_x=false", "domain.periodic_y=false"])
    grad = np.array([[3.0, -1.5], [0.7, 2.0]])
    parts = _linear_field(prep, grad, jitter=0.3)
    nbrs = prep.runner.search.allocate(parts.x)
    lc = np.asarray(velocity_gradient(prep.built.model, parts, nbrs.idx, corrected=True))
    np.testing.assert_allclose(lc, np.broadcast_to(grad, lc.shape), rtol=1e-9, atol=1e-9)
    # the plain SPH gradient is close in the interior of a regular lattice, wrong at the edges
    parts0 = _linear_field(prep, grad, jitter=0.0)
    l0 = np.asarray(velocity_gradient(prep.built.model, parts0, nbrs.idx))
    x = np.asarray(parts0.x)
    L = 16 * scene.discretisation.dx
    inner = np.all((x > 3 * scene.h) & (x < L - 3 * scene.h), axis=1)
    assert np.abs(l0[inner] - grad).max() < 0.02 * np.abs(grad).max()
    assert np.abs(l0[~inner] - grad).max() > 0.2 * np.abs(grad).max()


def test_row_blocks_do_not_change_the_result(x64):
    import dataclasses

    scene, prep = box(n=16)
    parts = _linear_field(prep, [[0.0, 1.0], [-1.0, 0.0]], jitter=0.2)
    nbrs = prep.runner.search.allocate(parts.x)
    m = prep.built.model
    a = velocity_gradient(dataclasses.replace(m, row_block=0), parts, nbrs.idx)
    b = velocity_gradient(dataclasses.replace(m, row_block=37), parts, nbrs.idx)
    np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=1e-12, atol=1e-12)  # same sums, other order
