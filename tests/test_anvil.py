"""The one-sided anvil (domain.anvil_y, physics/stress_force.py): across the y = 0 plane a solid carries its stress
less the tensile principal part, so the plane pushes a block in compression exactly as the symmetry plane does and
does not pull a block in tension, on a copper block resting on the plane in uniaxial stress (p = 0 at rho0,
S = (0, s, 0, -s): sigma_yy = s, sigma_xx = 0) with Monaghan's artificial stress on."""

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
S_YY = 2.0e8  # |sigma_yy| [Pa]
GEOMETRIES = {"plane-strain": ((5 * DX, 0.0), (15 * DX, 8 * DX), ""),
              "axisymmetric": ((0.0, 0.0), (10 * DX, 8 * DX), 'geometry = "axisymmetric"\n')}


def _block(geometry, domain):
    lo, hi, geo = GEOMETRIES[geometry]
    return build(parse_scene(one_block_toml("copper-ofhc", lo, hi, name="anvil", lower=(0.0, 0.0),
                                            upper=(20 * DX, 12 * DX), dx=DX, precision="float64", t_end=1e-6,
                                            domain=geo + domain, numerics="artificial_stress = 0.3")))


def _dv(built, syy):
    """Accelerations (N, 2) of the block at rest in uniaxial stress sigma_yy = syy, and the net vertical force
    sum m dv_y (the real pairs cancel, so it is the plane's force on the block)."""
    p = built.particles
    S = np.zeros((p.n, 4))
    S[:, 1], S[:, 3] = syy, -syy
    p = replace(p, solid=replace(p.solid, S=jnp.asarray(S)))
    r, q = compute_rates(built.model, built.params, p, built.model.search.allocate(p.x).idx)
    np.testing.assert_allclose(np.asarray(q.p), 0.0, atol=1e-6 * S_YY)  # rho = rho0, e = 0: p = 0
    dv = np.asarray(r.dv)
    return dv, float((np.asarray(p.mass) * dv[:, 1]).sum())


@pytest.mark.parametrize("geometry", sorted(GEOMETRIES))
def test_the_anvil_does_not_pull_a_block_in_tension(x64, geometry):
    """Symmetry plane: the block in tension is pulled down (net force < 0, the order of sigma_yy times the
    contact area); anvil: the plane adds nothing, the accelerations are those of the block without any plane."""
    sym = _block(geometry, "mirror_y = true\n")
    anvil = _block(geometry, "mirror_y = true\nanvil_y = true\n")
    free = _block(geometry, "")
    assert anvil.model.anvil_y and not sym.model.anvil_y
    _, f_sym = _dv(sym, S_YY)
    dv_anvil, f_anvil = _dv(anvil, S_YY)
    dv_free, f_free = _dv(free, S_YY)
    area = 10 * DX if geometry == "plane-strain" else 0.5 * (10 * DX) ** 2  # per unit depth / per radian
    assert f_sym < -0.3 * S_YY * area
    assert abs(f_anvil) < 1e-9 * S_YY * area and abs(f_free) < 1e-9 * S_YY * area
    np.testing.assert_allclose(dv_anvil, dv_free, rtol=0, atol=1e-9 * np.abs(dv_free).max())


@pytest.mark.parametrize("geometry", sorted(GEOMETRIES))
def test_in_compression_the_anvil_is_the_symmetry_plane(x64, geometry):
    """Every principal stress <= 0: no tensile part, so the anvil pushes exactly as the symmetry plane."""
    dv_sym, f_sym = _dv(_block(geometry, "mirror_y = true\n"), -S_YY)
    dv_anvil, f_anvil = _dv(_block(geometry, "mirror_y = true\nanvil_y = true\n"), -S_YY)
    area = 10 * DX if geometry == "plane-strain" else 0.5 * (10 * DX) ** 2
    assert f_sym > 0.3 * S_YY * area
    np.testing.assert_allclose(dv_anvil, dv_sym, rtol=0, atol=1e-12 * np.abs(dv_sym).max())
    assert f_anvil == pytest.approx(f_sym, rel=1e-12)


def test_anvil_y_needs_the_mirror_plane():
    with pytest.raises(ConfigError, match="anvil_y"):
        _block("plane-strain", "anvil_y = true\n")
