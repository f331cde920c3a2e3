"""The pair quantities that every pair term shares (physics/pair_state.py): the pairs that enter, the velocity
differences and approach (antisymmetric, symmetric), the interface weights (q_ij = 1 / q_ji) and the
pre-passes' areas and velocity gradient."""

import jax.numpy as jnp
import numpy as np
from helpers import box, pair_block, pair_matrix
from scenes import block, periodic_box_toml

from awj_jax.config import parse_scene
from awj_jax.physics import pair_state
from awj_jax.pytree import replace
from awj_jax.simulate import prepare

DX = 1e-4


def _stirred(prep, seed):
    p = prep.built.particles
    rng = np.random.default_rng(seed)
    return replace(p, x=p.x + jnp.asarray(0.2 * DX * rng.uniform(-1, 1, p.x.shape)),
                   v=jnp.asarray(30.0 * rng.standard_normal(p.v.shape)))


def test_velocity_differences_are_antisymmetric_and_the_approach_symmetric(x64):
    _, prep = box(n=12)
    p = _stirred(prep, 0)
    _, _, pairs, st = pair_block(prep, p)
    for a, sign in ((st.du, -1), (st.dw, -1), (st.gx, -1), (st.gy, -1), (st.vx, 1), (st.mj / pairs.gather(p.mass), 1)):
        aij = pair_matrix(pairs, np.asarray(a))
        np.testing.assert_allclose(aij, sign * aij.T, rtol=1e-12, atol=1e-12 * np.abs(aij).max())
    mask = np.asarray(st.mask)
    np.testing.assert_array_equal(np.asarray(st.mj)[~mask], 0.0)
    assert st.same is None and st.corr is None and st.half == 0.5 and st.ci == 1.0


def test_a_wall_row_is_only_a_partner(x64):
    _, prep = box(n=12)
    p = prep.built.particles
    wall = np.zeros(p.n, bool)
    wall[:12] = True  # the first row of the lattice
    p = replace(p, wall=jnp.asarray(wall))
    _, inp, pairs, st = pair_block(prep, p)
    mask = np.asarray(st.mask)
    assert not mask[wall].any() and mask[~wall].any()
    assert (mask & wall[np.asarray(pairs.j)]).any()  # walls are still partners


def test_the_interface_weights_are_reciprocal_across_a_density_jump(x64):
    water = block("water", (0.0, 6 * DX), (12 * DX, 12 * DX))
    prep = prepare(parse_scene(periodic_box_toml(n=12, dx=DX, material="ti6al4v", role="solid", height=0.5,
                                                 extra_blocks=water)))
    p = prep.built.particles
    model, _, pairs, st = pair_block(prep, _stirred(prep, 1), solid=prep.built.model.kinds.is_solid(p.mat))
    assert model.interfaces
    same, mask = np.asarray(st.same), np.asarray(st.mask)
    ci, cj = np.asarray(st.ci), np.asarray(st.cj)
    np.testing.assert_array_equal(ci[same], 1.0)
    np.testing.assert_allclose(ci * cj, 1.0, rtol=1e-15)
    across = ci[mask & ~same]
    np.testing.assert_allclose([across.min(), across.max()], [1.0 / 4.43, 4.43], rtol=1e-12)  # the rho ratio
    cij, cji = pair_matrix(pairs, ci), pair_matrix(pairs, cj).T
    np.testing.assert_allclose(cij, cji, rtol=1e-12)  # q_ij = 1 / q_ji


def test_the_pre_pass_areas_and_gradient_take_the_rows_own_material(x64):
    water = block("water", (0.0, 6 * DX), (12 * DX, 12 * DX))
    prep = prepare(parse_scene(periodic_box_toml(n=12, dx=DX, material="ti6al4v", role="solid", height=0.5,
                                                 extra_blocks=water)))
    p = _stirred(prep, 2)
    model, inp, pairs, st = pair_block(prep, p)
    vol = np.asarray(pair_state.own_material_areas(model, inp, pairs))
    same, mask = np.asarray(st.same), np.asarray(st.mask)
    np.testing.assert_array_equal(vol[~(same & mask)], 0.0)
    np.testing.assert_allclose(vol[same & mask], (np.asarray(p.mass) / np.asarray(p.rho))[np.asarray(pairs.j)][
        same & mask], rtol=1e-15)
    grad, vol2 = pair_state.velocity_gradient_sums(model, inp, pairs, (1, 1))
    np.testing.assert_array_equal(np.asarray(vol2), vol)
    # the partners of the other material do not enter: their velocities change nothing
    other = replace(inp, ux=jnp.where(inp.mat == inp.mat[0], inp.ux, 0.0))
    row = np.asarray(inp.mat) == int(inp.mat[0])
    again, _ = pair_state.velocity_gradient_sums(model, other, pairs, (1, 1))
    for a, b in zip(grad, again):
        np.testing.assert_array_equal(np.asarray(a)[row], np.asarray(b)[row])
