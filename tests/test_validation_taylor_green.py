"""The Taylor-Green case's set-up (awj_jax/validation/taylor_green.py); the run itself is in test_validation.py."""

import math

import numpy as np
import pytest

from awj_jax.config import load_scene
from awj_jax.scene import build
from awj_jax.schema import ConfigError
from awj_jax.validation import taylor_green


@pytest.fixture(scope="module")
def case(x64_module):
    scene, _ = load_scene("taylor-green", ["discretisation.dx=0.05", "discretisation.precision=float64"])
    return scene, build(scene).particles


def test_initial_field_is_the_vortex_with_its_pressure_in_the_density(case):
    scene, parts = case
    U = scene.case.get("U", 1.0)
    p = taylor_green.initial_particles(scene, parts, U)
    x, v = np.asarray(p.x, float), np.asarray(p.v, float)
    k = 2 * math.pi / scene.domain.size[0]
    np.testing.assert_allclose(v[:, 0], -U * np.cos(k * x[:, 0]) * np.sin(k * x[:, 1]), rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(v[:, 1], U * np.sin(k * x[:, 0]) * np.cos(k * x[:, 1]), rtol=1e-12, atol=1e-15)
    assert np.abs(v).max() <= U and np.abs(v).max() > 0.9 * U
    # divergence-free: the velocity's mean and its net momentum over the periodic lattice vanish
    np.testing.assert_allclose(v.sum(0), 0.0, atol=1e-12 * len(v))
    (fluid,) = taylor_green.resolve([scene.blocks[0].material], scene.materials)
    rho = np.asarray(p.rho, float)
    pres = -0.25 * fluid.rho0 * U**2 * (np.cos(2 * k * x[:, 0]) + np.cos(2 * k * x[:, 1]))
    np.testing.assert_allclose(rho, fluid.rho0 + pres / fluid.c0**2, rtol=1e-14)
    dx = scene.discretisation.dx
    np.testing.assert_allclose(np.asarray(p.mass), rho * dx * dx, rtol=1e-14)


def test_reynolds_number_and_an_inviscid_fluid(case):
    scene, _ = case
    (fluid,) = taylor_green.resolve([scene.blocks[0].material], scene.materials)
    assert taylor_green.reynolds(scene) == pytest.approx(
        fluid.rho0 * scene.case.get("U", 1.0) * scene.domain.size[0] / fluid.viscosity, rel=1e-15)
    assert taylor_green.reynolds(scene) == pytest.approx(100.0)  # the scene's documented default
    inviscid, _ = load_scene("taylor-green", ["materials[0].viscosity=0.0"])
    with pytest.raises(ConfigError, match="viscosity must be > 0"):
        taylor_green.reynolds(inviscid)
