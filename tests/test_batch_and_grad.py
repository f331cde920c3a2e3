"""The step is vmappable over a leading batch axis and differentiable."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import box, stirred

from awj_jax import integrate
from awj_jax.pytree import replace
from awj_jax.rollout import advance


@pytest.mark.slow  # ~1 min; test_batch covers vmap
def test_vmap_over_two_states_equals_two_runs(x64):
    scene, prep = box()
    model, mats = prep.built.model, prep.built.params
    members = [stirred(prep, amplitude=20.0, seed=s) for s in (1, 2)]
    singles = []
    for parts in members:
        st, nb = prep.start(parts)
        st, nb, _ = advance(model, mats, st, nb, 60, jnp.asarray(1.0))
        singles.append(st)

    nbrs = prep.runner.search.allocate_batch([p.x for p in members])
    states = [integrate.init_state(model, mats, p, jax.tree_util.tree_map(lambda a, i=i: a[i], nbrs))
              for i, p in enumerate(members)]
    batch = jax.tree_util.tree_map(lambda *a: jnp.stack(a), *states)
    run = jax.vmap(lambda s, nb: advance(model, mats, s, nb, 60, jnp.asarray(1.0)))
    out, out_nb, _ = run(batch, nbrs)
    assert not bool(jnp.any(out_nb.did_buffer_overflow))
    for i, single in enumerate(singles):
        np.testing.assert_allclose(np.asarray(out.particles.x[i]), np.asarray(single.particles.x),
                                   rtol=0, atol=1e-15)
        np.testing.assert_allclose(np.asarray(out.particles.v[i]), np.asarray(single.particles.v),
                                   rtol=1e-12, atol=1e-12)
    # and the two members really differ
    assert float(jnp.abs(out.particles.v[0] - out.particles.v[1]).max()) > 1.0


def test_grad_of_short_rollout_is_finite_and_matches_finite_differences(x64):
    """d(kinetic energy after 40 steps)/d(sound speed), fixed dt, vs central differences."""
    scene, prep = box(overrides=["time.dt=3e-9"])
    model, mats = prep.built.model, prep.built.params
    parts = stirred(prep, amplitude=20.0, seed=3)
    _, nb0 = prep.start(parts)

    def kinetic(c0):
        m = replace(mats, materials=replace(mats.materials, c0=mats.materials.c0 * 0 + c0))
        st = integrate.init_state(model, m, parts, nb0)
        st, _, _ = integrate.scan_steps(model, m, st, nb0, 40, checkpoint=True)
        return 0.5 * jnp.sum(st.particles.mass * jnp.sum(st.particles.v**2, axis=-1))

    c0 = 1480.0
    g = jax.jit(jax.grad(kinetic))(c0)
    eps = 1e-3
    ke = jax.jit(kinetic)  # one compile for both sides of the difference
    fd = (ke(c0 + eps) - ke(c0 - eps)) / (2 * eps)
    print(f"dKE/dc0 autodiff {float(g):.10e}, central FD {float(fd):.10e}")
    assert np.isfinite(float(g)) and float(g) != 0.0
    assert abs(float(g) / float(fd) - 1.0) < 1e-5
