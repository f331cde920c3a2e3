"""Reconstructed artificial viscosity (numerics.av_switch = "reconstruction", physics/av_reconstruction.py):
no viscosity in a linear flow, free surfaces and mirror planes included; Monaghan's whole term on the
particle-scale (odd-even) mode; momentum and energy conserved, and the term dissipates."""

import jax.numpy as jnp
import numpy as np
import pytest
from helpers import box, run_pre_pass
from scenes import one_block_toml

from awj_jax.config import parse_scene
from awj_jax.integrate import compute_rates
from awj_jax.physics import av_reconstruction
from awj_jax.physics.artificial_viscosity import RECONSTRUCTION_CAP
from awj_jax.pytree import replace
from awj_jax.simulate import prepare

DX, N, U = 1.0e-4, 16, 20.0
RATE = 1.0e5  # [1/s]: a 16 dx block compresses by ~2 m/s across its width


def _rates(prep, v):
    """(particles, rates) of the scene's first state with the velocities v (N, 2)."""
    model, params = prep.built.model, prep.built.params
    p = replace(prep.built.particles, v=jnp.asarray(v))
    nbrs = model.search.allocate(p.x)
    r, _ = compute_rates(model, params, p, nbrs.idx)
    return p, r


def _heating(prep, v):
    """Total artificial-viscosity heating sum_i m_i de_i [W/m] of the velocity field v at rest density."""
    p, r = _rates(prep, v)
    return float(np.sum(np.asarray(p.mass) * np.asarray(r.de)))


def _block(switch, mirrors=False):
    """A free N x N water block (with mirrors: against the planes x = 0 and y = 0), no pressure."""
    lo = (0.0, 0.0) if mirrors else (4 * DX, 4 * DX)
    hi = (lo[0] + N * DX, lo[1] + N * DX)
    domain = "mirror_x = true\nmirror_y = true" if mirrors else ""
    text = one_block_toml("water", lo, hi, role="fluid", lower=(0.0, 0.0), upper=(hi[0] + 4 * DX, hi[1] + 4 * DX),
                          dx=DX, precision="float64", domain=domain, numerics=f'av_switch = "{switch}"')
    return prepare(parse_scene(text))


@pytest.mark.parametrize("mirrors", [False, True], ids=["free-surfaces", "mirror-planes"])
def test_a_linear_compression_has_no_viscosity(x64, mirrors):
    """v = -a (x - c) (c = 0 against the mirrors, which keeps the field odd across them): every pair's
    reconstructed approach vanishes, free surfaces and ghost pairs included (the corrected gradient)."""
    plain, rec = _block("none", mirrors), _block("reconstruction", mirrors)
    x = np.asarray(plain.built.particles.x)
    centre = 0.0 if mirrors else x.mean(axis=0)
    v = -RATE * (x - centre) * np.array([1.0, 0.5])
    monaghan, reconstructed = _heating(plain, v), _heating(rec, v)
    print(f"AV heating of a linear compression: Monaghan {monaghan:.4e} W/m, reconstructed {reconstructed:.3e} W/m")
    assert monaghan > 0.0
    assert abs(reconstructed) < 1e-9 * monaghan


def test_the_odd_even_mode_keeps_the_whole_viscosity(x64):
    """v_x = U (-1)^(i + j) on a periodic lattice: neighbouring slopes disagree in sign, Phi = 0, so the
    reconstruction leaves Monaghan's term unchanged."""
    _, plain = box(n=N, dx=DX, overrides=['numerics.av_switch="none"'])
    _, rec = box(n=N, dx=DX, overrides=['numerics.av_switch="reconstruction"'])
    ij = np.rint(np.asarray(plain.built.particles.x) / DX - 0.5).astype(int)
    v = np.c_[U * (-1.0) ** ij.sum(axis=1), np.zeros(len(ij))]
    monaghan, reconstructed = _heating(plain, v), _heating(rec, v)
    print(f"AV heating of the odd-even mode: reconstructed / Monaghan = {reconstructed / monaghan:.6f}")
    assert monaghan > 0.0
    assert reconstructed == pytest.approx(monaghan, rel=1e-9)


def test_a_random_field_conserves_momentum_and_energy_and_dissipates(x64):
    """Random velocities in a periodic box: sum m dv = 0 and sum m (v . dv + de) = 0 to round-off (the term is
    a pair force and its work), the heating is positive and at most RECONSTRUCTION_CAP times Monaghan's."""
    _, plain = box(n=N, dx=DX, overrides=['numerics.av_switch="none"'])
    _, rec = box(n=N, dx=DX, overrides=['numerics.av_switch="reconstruction"'])
    rng = np.random.default_rng(3)
    v = U * rng.standard_normal((N * N, 2))
    p, r = _rates(rec, v)
    m = np.asarray(p.mass)
    dv, de = np.asarray(r.dv), np.asarray(r.de)
    momentum = np.abs((m[:, None] * dv).sum(axis=0)).max() / (m[:, None] * np.abs(dv)).sum()
    energy = abs(np.sum(m * (np.sum(v * dv, axis=1) + de))) / np.sum(m * np.abs(de))
    heating, monaghan = float(np.sum(m * de)), _heating(plain, v)
    print(f"random field: momentum {momentum:.1e}, energy {energy:.1e} (relative); heating reconstructed / "
          f"Monaghan {heating / monaghan:.3f}")
    assert momentum < 1e-12 and energy < 1e-12
    assert 0.0 < heating <= RECONSTRUCTION_CAP * monaghan


@pytest.mark.parametrize("jitter", [0.0, 0.3], ids=["lattice", "disordered"])
def test_the_pre_pass_gradient_is_exact_for_a_linear_field(x64, jitter):
    """The pre-pass's corrected gradient G of v = G0 x equals G0 at every particle of a free block, its
    surface and corner rows included (the corrected gradient's moment matrix), on the lattice and with the
    particles moved by up to +-0.15 dx."""
    prep = _block("reconstruction")
    p = prep.built.particles
    x = np.asarray(p.x) + jitter * DX * np.random.default_rng(0).uniform(-0.5, 0.5, p.x.shape)
    G0 = RATE * np.array([[-1.0, 0.3], [0.2, -0.5]])
    v = x @ G0.T
    moved = replace(p, x=jnp.asarray(x), v=jnp.asarray(v))
    G = np.asarray(run_pre_pass(prep, moved, av_reconstruction.velocity_gradient))
    err = np.abs(G - G0.reshape(1, 4)).max() / RATE
    print(f"pre-pass gradient of a linear field: worst relative error {err:.1e} over {len(G)} particles")
    assert err < 1e-10
