"""The stress force of the pair pass (physics/stress_force.py), term by term, at one state of a doubly periodic
box: each pair force is equal and opposite (momentum), its energy term is its work, a uniform stress on the
lattice is force-free, and the artificial stress and the one-sided anvil do what their docstrings say."""

import dataclasses

import jax.numpy as jnp
import numpy as np
from helpers import box, pair_block, pair_matrix
from scenes import block, periodic_box_toml

from awj_jax.config import parse_scene
from awj_jax.physics import stress_force
from awj_jax.pytree import replace
from awj_jax.simulate import prepare

DX = 1e-4


def _jiggled(p, seed, amplitude=0.2):
    rng = np.random.default_rng(seed)
    x = p.x + jnp.asarray(amplitude * DX * rng.uniform(-1, 1, p.x.shape))
    v = jnp.asarray(30.0 * rng.standard_normal(p.v.shape))
    return replace(p, x=x % (12 * DX), v=v, rho=p.rho * jnp.asarray(1.0 + 0.01 * rng.uniform(-1, 1, p.n)))


def _solid_box(extra_blocks="", numerics=""):
    """A periodic box of TC4 (its lower half under ``extra_blocks``), and its model without the artificial stress
    (the tests that want it switch it on)."""
    toml = periodic_box_toml(n=12, dx=DX, extra=f"[numerics]\n{numerics}", material="ti6al4v", role="solid",
                             height=0.5 if extra_blocks else 1.0, extra_blocks=extra_blocks)
    prep = prepare(parse_scene(toml))
    return prep, dataclasses.replace(prep.built.model, artificial_stress=False)


def _stress_inputs(p, seed, uniform=False):
    """PairInputs fields of a random (or uniform) deviatoric stress and pressure: As, As_c (N, 3), Ap (N,)."""
    rng = np.random.default_rng(seed)
    S = np.broadcast_to([2e8, -1e8, 5e7], (p.n, 3)) if uniform else 2e8 * rng.standard_normal((p.n, 3))
    rho2 = np.asarray(p.rho)[:, None] ** 2
    pressure = np.full(p.n, 3e8) if uniform else 3e8 * rng.standard_normal(p.n)
    return dict(As=jnp.asarray(S / rho2), As_c=jnp.asarray(0.5 * S / rho2), Ap=jnp.asarray(pressure) / p.rho**2)


def _power(p, rates):
    """sum_i m_i (v_i . dv_i + de_i) and its scale sum_i |m_i v_i . dv_i|."""
    m, v = np.asarray(p.mass), np.asarray(p.v)
    vdv = v[:, 0] * np.asarray(rates.dvx) + v[:, 1] * np.asarray(rates.dvy)
    return float((m * (vdv + np.asarray(rates.de))).sum()), float(np.abs(m * vdv).sum())


def _momentum(p, rates):
    m = np.asarray(p.mass)
    fx, fy = m * np.asarray(rates.dvx), m * np.asarray(rates.dvy)
    return np.array([fx.sum(), fy.sum()]), np.abs(fx).sum() + np.abs(fy).sum()


def test_the_pressure_and_viscosity_force_is_equal_and_opposite_and_does_its_work(x64):
    _, prep = box(n=12)
    p = _jiggled(prep.built.particles, seed=1)
    fields = _stress_inputs(p, seed=2)
    model, inp, pairs, st = pair_block(prep, p, Ap=fields["Ap"], av_alpha=jnp.asarray(1.0), av_beta=jnp.asarray(1.0),
                                       c=jnp.full(p.n, 1500.0))
    assert model.artificial_viscosity
    out = stress_force.pressure_force(model, inp, pairs, (1, 1), st)
    total, scale = _momentum(p, out)
    assert scale > 0.0 and np.abs(total).max() < 1e-12 * scale
    power, scale = _power(p, out)
    assert abs(power) < 1e-12 * scale
    # pair by pair: m_i times the force on i from j is minus m_j times the force on j from i
    a = -np.asarray(inp.mass)[:, None] * np.asarray(st.mj * stress_force.pressure_coefficient(inp, pairs, st)
                                                    * pairs.f * pairs.dx)
    fij = pair_matrix(pairs, a)
    np.testing.assert_allclose(fij, -fij.T, rtol=0, atol=1e-12 * np.abs(fij).max())


def test_a_uniform_pressure_on_the_lattice_is_force_free_and_does_no_work_in_a_rigid_motion(x64):
    _, prep = box(n=12)
    p = prep.built.particles
    p = replace(p, v=jnp.broadcast_to(jnp.asarray([40.0, -15.0]), p.v.shape))  # a translation
    model, inp, pairs, st = pair_block(prep, p, Ap=jnp.full(p.n, 3e8) / p.rho**2, av_alpha=jnp.asarray(1.0),
                                       av_beta=jnp.asarray(1.0))
    out = stress_force.pressure_force(model, inp, pairs, (1, 1), st)
    scale = 3e8 / (1000.0 * DX)  # the force of one unbalanced neighbour
    assert np.abs(np.asarray(out.dvx)).max() < 1e-10 * scale and np.abs(np.asarray(out.dvy)).max() < 1e-10 * scale
    assert float(np.abs(np.asarray(out.de)).max()) == 0.0  # v_ij = 0: no work, no viscosity


def test_the_deviatoric_force_is_equal_and_opposite_pair_by_pair_and_does_its_work(x64):
    prep, model = _solid_box()
    p = _jiggled(prep.built.particles, seed=3)
    fields = _stress_inputs(p, seed=4)
    model, inp, pairs, st = pair_block(prep, p, model=model, **fields)
    assert model.solids and not model.interfaces
    fx, fy = stress_force.deviatoric_pair_force(model, inp, pairs, (1, 1), st)
    m = np.asarray(inp.mass)[:, None]
    for f in (fx, fy):
        fij = pair_matrix(pairs, m * np.asarray(f))
        assert np.abs(fij).max() > 0.0
        np.testing.assert_allclose(fij, -fij.T, rtol=0, atol=1e-12 * np.abs(fij).max())
    out = stress_force.solid_stress(model, inp, pairs, (1, 1), st)
    power, scale = _power(p, out)
    assert abs(power) < 1e-12 * scale


def test_a_uniform_deviatoric_stress_on_the_lattice_is_force_free(x64):
    prep, model = _solid_box()
    p = prep.built.particles
    model, inp, pairs, st = pair_block(prep, p, model=model, **_stress_inputs(p, 0, uniform=True))
    out = stress_force.solid_stress(model, inp, pairs, (1, 1), st)
    scale = 2e8 / (4430.0 * DX)
    assert np.abs(np.asarray(out.dvx)).max() < 1e-10 * scale and np.abs(np.asarray(out.dvy)).max() < 1e-10 * scale


def test_the_corrected_force_stays_equal_and_opposite(x64):
    """Bonet & Lok's B_i grad_i W_ij on the solid pairs: antisymmetric for any B (here random), with the pressure
    moved out of the pair coefficient into the corrected force."""
    prep, model = _solid_box(numerics="solid_force_correction = true")
    p = _jiggled(prep.built.particles, seed=5)
    rng = np.random.default_rng(6)
    Bc = jnp.asarray(np.eye(2).reshape(1, 4) + 0.2 * rng.standard_normal((p.n, 4)))
    model, inp, pairs, st = pair_block(prep, p, model=model, Bc=Bc, **_stress_inputs(p, seed=7))
    assert model.solid_force_correction and np.asarray(st.corr).sum() == np.asarray(st.mask).sum()
    coef = np.asarray(stress_force.pressure_coefficient(inp, pairs, st))
    assert float(np.abs(coef[np.asarray(st.mask)]).max()) == 0.0
    fx, fy = stress_force.deviatoric_pair_force(model, inp, pairs, (1, 1), st)
    m = np.asarray(inp.mass)[:, None]
    for f in (fx, fy):
        fij = pair_matrix(pairs, m * np.asarray(f))
        np.testing.assert_allclose(fij, -fij.T, rtol=0, atol=1e-12 * np.abs(fij).max())


def test_the_artificial_stress_is_symmetric_and_zero_without_tension(x64):
    prep, model = _solid_box()
    p = _jiggled(prep.built.particles, seed=8)
    model = dataclasses.replace(model, artificial_stress=True)
    rng = np.random.default_rng(9)
    R = jnp.asarray(rng.standard_normal((p.n, 3)))
    _, inp, pairs, _ = pair_block(prep, p, R=R, as_exponent=jnp.asarray(4.0))
    for r in stress_force.artificial_stress(model, inp, pairs, (1, 1)):
        rij = pair_matrix(pairs, np.asarray(r))
        assert np.abs(rij).max() > 0.0
        np.testing.assert_allclose(rij, rij.T, rtol=1e-12, atol=1e-14 * np.abs(rij).max())
    beyond = np.asarray(pairs.r2) >= model.cutoff**2
    zero = replace(inp, R=jnp.zeros_like(R))
    for r in (*stress_force.artificial_stress(model, zero, pairs, (1, 1)),
              *[np.where(beyond, a, 0.0) for a in stress_force.artificial_stress(model, inp, pairs, (1, 1))]):
        assert float(np.abs(np.asarray(r)).max()) == 0.0


def test_across_the_anvil_both_partners_enter_tension_free_and_the_artificial_stress_is_dropped(x64):
    prep, model = _solid_box()
    p = prep.built.particles
    model = dataclasses.replace(model, anvil_y=True, artificial_stress=True)
    fields = _stress_inputs(p, seed=10)
    _, inp, pairs, st = pair_block(prep, p, R=jnp.ones((p.n, 3)), as_exponent=jnp.asarray(4.0), **fields)
    ai, aj = stress_force.deviatoric_coefficients(model, inp, pairs, (1, -1), st)
    np.testing.assert_array_equal(np.asarray(ai)[:, 0], np.asarray(inp.As_c))
    np.testing.assert_array_equal(np.asarray(aj), np.asarray(inp.As_c)[np.asarray(pairs.j)])
    ai, _ = stress_force.deviatoric_coefficients(model, inp, pairs, (-1, 1), st)  # the axis mirror: a symmetry
    np.testing.assert_array_equal(np.asarray(ai)[:, 0], np.asarray(inp.As))
    plain = dataclasses.replace(model, artificial_stress=False)
    for refl in ((1, -1), (-1, -1)):
        a = stress_force.deviatoric_pair_force(model, inp, pairs, refl, st)
        b = stress_force.deviatoric_pair_force(plain, inp, pairs, refl, st)
        for u, w in zip(a, b):
            np.testing.assert_array_equal(np.asarray(u), np.asarray(w))


def test_across_an_interface_the_solid_enters_tension_free_and_a_uniform_pressure_is_force_free(x64):
    prep, model = _solid_box(extra_blocks=block("water", (0.0, 6 * DX), (12 * DX, 12 * DX)))
    p = prep.built.particles
    assert model.interfaces
    fields = _stress_inputs(p, 11, uniform=True)
    model, inp, pairs, st = pair_block(prep, p, model=model, solid=model.kinds.is_solid(p.mat), **fields)
    ai, aj = stress_force.deviatoric_coefficients(model, inp, pairs, (1, 1), st)
    same = np.asarray(st.same)
    As, As_c, j = np.asarray(inp.As), np.asarray(inp.As_c), np.asarray(pairs.j)
    np.testing.assert_array_equal(np.asarray(aj)[~same], As_c[j][~same])
    np.testing.assert_array_equal(np.asarray(aj)[same], As[j][same])
    out = stress_force.pressure_force(dataclasses.replace(model, artificial_viscosity=False), inp, pairs, (1, 1), st)
    scale = 3e8 / (1000.0 * DX)
    assert np.abs(np.asarray(out.dvy)).max() < 1e-9 * scale  # the interface weights q_ij: no push at the density jump
