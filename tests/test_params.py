"""Traced parameters: paths, the initial state they make, and that changing them does not recompile."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scenes import block, periodic_box_toml

from awj_jax.config import load_scene, parse_scene
from awj_jax.params import ParamError, get_param, set_param, set_params
from awj_jax.rollout import advance
from awj_jax.scene import build, initial_particles
from awj_jax.simulate import prepare

# TC4 filling the lower half of a 1.2 mm periodic box, a water jet the upper half moving down at 50 m/s
SOLID_ON_WATER = periodic_box_toml(n=12, material="ti6al4v", role="solid", height=0.5, extra="""
[numerics]
artificial_stress = 0.3
""", extra_blocks=block("water", (0.0, 6.0e-4), (1.2e-3, 1.2e-3), name="jet", velocity=(0.0, -50.0)))


def test_paths_read_and_write_one_leaf(x64):
    built = build(parse_scene(SOLID_ON_WATER))
    p = built.params
    assert float(get_param(p, "materials.ti6al4v.jc_a")) == pytest.approx(1060e6)
    assert float(get_param(p, "numerics.av_alpha")) == 1.0
    np.testing.assert_allclose(np.asarray(get_param(p, "blocks.jet.velocity")), [0.0, -50.0])
    assert float(get_param(p, "blocks[1].velocity[1]")) == -50.0
    q = set_params(p, {"materials.ti6al4v.jc_a": 9e8, "blocks.jet.velocity[1]": -70.0, "numerics.av_beta": 0.5})
    assert float(q.materials.jc_a[q.materials.index("ti6al4v")]) == pytest.approx(9e8)
    assert float(q.materials.jc_a[q.materials.index("water")]) == float(p.materials.jc_a[p.materials.index("water")])
    assert float(q.initial.block_velocity[1, 1]) == -70.0 and float(q.numerics.av_beta) == 0.5
    assert float(get_param(p, "materials.ti6al4v.jc_a")) == pytest.approx(1060e6)  # p itself unchanged
    # the Johnson-Cook view reads the same leaf: one constant, held once
    jc = q.materials.jc(built.model.kinds)
    assert float(jc.A[q.materials.index("ti6al4v")]) == pytest.approx(9e8)
    assert float(jc.G[0]) == float(q.materials.shear_modulus[0])


@pytest.mark.parametrize("path, msg", [
    ("materials.copper-ofhc.jc_a", "not in this scene"),
    ("materials.ti6al4v.jc_q", "not a material constant"),
    ("numerics.av_gamma", "no traced field"),
    ("blocks.nozzle.velocity", "no block named 'nozzle'"),
    ("blocks[7].velocity", "out of range"),
    ("time.t_end", "names nothing"),
    ("materials..jc_a", "is not a path such as"),
])
def test_bad_paths_are_clear_errors(path, msg, x64):
    built = build(parse_scene(SOLID_ON_WATER))
    with pytest.raises(ParamError, match=msg):
        get_param(built.params, path)


def test_set_param_checks_the_shape(x64):
    built = build(parse_scene(SOLID_ON_WATER))
    with pytest.raises(ParamError, match="expected"):
        set_param(built.params, "blocks.jet.velocity", 3.0)
    with pytest.raises(ParamError, match="component"):
        set_param(built.params, "numerics.av_alpha[0]", 3.0)


def test_initial_particles_follow_the_parameters(x64):
    built = build(parse_scene(SOLID_ON_WATER))
    parts, _ = initial_particles(built, built.params)
    for a, b in zip(jax.tree_util.tree_leaves(parts), jax.tree_util.tree_leaves(built.particles)):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))  # the scene's particles are these
    q = set_params(built.params, {"materials.ti6al4v.rho0": 4000.0, "blocks.jet.velocity[1]": -90.0,
                                  "materials.ti6al4v.t_room": 400.0})
    parts, _ = initial_particles(built, q)
    solid = np.asarray(built.block) == 0
    np.testing.assert_allclose(np.asarray(parts.mass)[solid], 4000.0 * built.area[solid], rtol=1e-12)
    np.testing.assert_allclose(np.asarray(parts.rho)[solid], 4000.0)
    np.testing.assert_allclose(np.asarray(parts.v)[~solid, 1], -90.0)
    np.testing.assert_allclose(np.asarray(parts.v)[solid], 0.0)
    np.testing.assert_allclose(np.asarray(parts.solid.T)[solid], 400.0)


def test_grains_follow_their_jet_velocity(x64):
    scene, _ = load_scene("cutting", ["discretisation.dx=2e-5"])
    built = build(scene)
    jet = next(i for i, b in enumerate(scene.blocks) if b.name == scene.grains[0].jet)
    q = set_param(built.params, f"blocks[{jet}].velocity[1]", -450.0)
    _, bodies = initial_particles(built, q)
    np.testing.assert_allclose(np.asarray(bodies.V)[:, 1], -450.0)
    with pytest.raises(ParamError, match="moves with its jet"):
        set_param(built.params, "grains[0].velocity[1]", -450.0)


def test_changing_a_traced_parameter_does_not_recompile(x64):
    prep = prepare(parse_scene(SOLID_ON_WATER))
    state, nbrs = prep.start()
    model, p = prep.built.model, prep.built.params
    t_end = jnp.asarray(1.0)
    advance(model, p, state, nbrs, 3, t_end)
    before = advance._cache_size()
    out = []
    for values in ({"materials.ti6al4v.jc_a": 5e8}, {"numerics.av_alpha": 0.3, "numerics.artificial_stress": 0.1},
                   {"materials.water.c0": 1500.0, "materials.ti6al4v.shear_modulus": 3e10}):
        s, _, _ = advance(model, set_params(p, values), state, nbrs, 3, t_end)
        out.append(np.asarray(s.particles.v))
    assert advance._cache_size() == before  # one compiled chunk for every value
    assert not np.array_equal(out[0], out[1])  # and the values do act
