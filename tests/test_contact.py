"""Contact between bodies (physics/contact.py, source paper eq. 30)."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scenes import block, scene_toml

from awj_jax.config import parse_scene
from awj_jax.physics import contact, fluid, rigid
from awj_jax.pytree import replace
from awj_jax.simulate import prepare


def two_grains_toml(x2, *blocks):
    """A triangle (h = 160 um) at x = 0.4 mm and a square (120 um) at x = ``x2`` [m] at rest in an empty 1 mm box
    (with the ``blocks``, if any)."""
    return scene_toml(*blocks, lower=(0.0, 0.0), upper=(1.0e-3, 1.0e-3), dx=2.0e-5, name="two", precision="float64",
                      t_end=1e-7, time="dt = 1e-9", extra=f"""[[grains]]
size = 1.6e-4
centres = [[0.4e-3, 0.5e-3]]
angles = [0.0]
[[grains]]
shape = "square"
size = 1.2e-4
centres = [[{x2}, 0.53e-3]]
angles = [0.3]
""")


def _rates(prep, parts):
    _, nb = prep.start()
    return fluid.rates(prep.built.model, prep.built.params, parts, nb.idx)[0]


@pytest.mark.slow  # ~2 min on 2 cores
def test_contact_force_is_minus_the_gradient_of_the_contact_energy(x64):
    prep = prepare(parse_scene(two_grains_toml(0.605e-3)))
    model, mats = prep.built.model, prep.built.params
    assert model.contact
    parts = rigid.place_nodes(model, prep.built.particles, prep.built.bodies)
    _, nb = prep.start()

    def energy(x):
        r, _ = fluid.rates(model, mats, replace(parts, x=x), nb.idx)
        return jnp.sum(r.contact)

    r, _ = fluid.rates(model, mats, parts, nb.idx)
    e = float(jnp.sum(r.contact))
    grad = np.asarray(jax.grad(energy)(parts.x))
    force = np.asarray(r.force)
    print(f"contact energy {e:.4e} J/m, max |F| {np.abs(force).max():.3e} N/m")
    assert e > 0.0
    np.testing.assert_allclose(force, -grad, rtol=1e-9, atol=1e-9 * np.abs(force).max())
    # equal and opposite: the two bodies' totals cancel, and so do their torques about the origin
    body = np.asarray(parts.body)
    f0, f1 = force[body == 0].sum(0), force[body == 1].sum(0)
    np.testing.assert_allclose(f0, -f1, rtol=1e-12)
    x = np.asarray(parts.x)
    t = np.sum(x[:, 0] * force[:, 1] - x[:, 1] * force[:, 0])
    assert abs(t) < 1e-12 * np.abs(x[:, 0] * force[:, 1]).sum()
    # repulsive: the triangle (left) is pushed to -x
    assert f0[0] < 0.0


def test_no_contact_out_of_reach_and_within_one_body(x64):
    prep = prepare(parse_scene(two_grains_toml(0.75e-3)))
    model = prep.built.model
    parts = rigid.place_nodes(model, prep.built.particles, prep.built.bodies)
    r = _rates(prep, parts)
    assert float(jnp.sum(r.contact)) == 0.0  # the grains' own nodes are within 2h of each other: no self-contact
    assert float(jnp.abs(r.force).max()) == 0.0


def test_contact_groups(x64):
    text = two_grains_toml(0.75e-3, block("ti6al4v", (0.0, 0.0), (1.0e-3, 1.0e-4), role="solid"),
                           block("water", (0.0, 0.8e-3), (1.0e-3, 1.0e-3)))
    prep = prepare(parse_scene(text))
    p = prep.built.particles
    g = np.asarray(contact.groups(prep.built.model.kinds, p))
    body = np.asarray(p.body)
    mat = np.asarray(p.mat)
    names = prep.built.materials.names
    assert set(g[body >= 0]) == {0, 1}
    assert np.all(g[(body < 0) & (mat == names.index("ti6al4v"))] == contact.TARGET)
    assert np.all(g[(body < 0) & (mat == names.index("water"))] == contact.NO_CONTACT)
    # grain nodes carry the fluid's material (they are its moving boundary) and its rho0 in their mass
    assert np.all(mat[body >= 0] == names.index("water"))
    # default K: 0.1 x the smallest bulk modulus of the grain and solid materials (TC4 here)
    k = float(contact.stiffness(prep.built.model, prep.built.params))
    assert k == pytest.approx(0.1 * 4430.0 * 5130.0**2, rel=1e-6)
