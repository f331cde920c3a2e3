"""Total-Lagrangian SPH for elastic solids (awj_jax/total_lagrangian/)."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scenes import block, scene_toml

from awj_jax import total_lagrangian as tl
from awj_jax.config import parse_scene
from awj_jax.pytree import replace
from awj_jax.scene import build
from awj_jax.schema import ConfigError
from awj_jax.validation import run_case

RUBBER = """
[[materials]]
name = "rubber"
rho0 = 1000.0
eos = "linear"
c0 = 57.02659485122011
strength = "elastic"
shear_modulus = 715563.5062611807
"""


def block_toml(nx=12, ny=7, dx=1e-3, precision="float64", blocks=(), material="rubber"):
    """An nx x ny block of rubber in a box (no clamp): a free body; ``blocks`` (:func:`block` texts) replace it."""
    lx, ly = nx * dx, ny * dx
    blocks = blocks or (block(material, (0.0, 0.0), (lx, ly), role="solid", name="body"),)
    return scene_toml(*blocks, lower=(-lx, -ly), upper=(2 * lx, 2 * ly), dx=dx, name="tl-block", precision=precision,
                      t_end=1.0, time="cfl = 0.3", numerics='solid_formulation = "total-lagrangian"', extra=RUBBER)


def free_body(order=1, **kw):
    scene = parse_scene(block_toml(**kw))
    return scene, tl.from_scene(scene, order=order)


def stress_scale(ref):
    """Acceleration of a unit strain over one spacing, E / (rho0 dx) [m/s^2]: the round-off yardstick."""
    dx = float(jnp.sqrt(ref.V0[0]))
    return float(jnp.max(ref.young) / jnp.min(ref.rho0) / dx)


@pytest.mark.parametrize("order", [1, 2])
def test_affine_displacement_gives_exact_F_everywhere(x64, order):
    _, body = free_body(order)
    ref = body.ref
    A = np.array([[0.031, -0.27], [0.52, 0.11]])
    u = np.asarray(ref.X) @ A.T + np.array([3e-3, -1e-3])
    F = np.asarray(tl.deformation_gradient(ref, jnp.asarray(u)))
    # every particle, corners and free edges included (a 12 x 7 block is mostly surface)
    assert np.max(np.abs(F - (np.eye(2) + A))) < 1e-12
    # the weights reproduce the identity: sum_j X_ij (x) g_ij = I
    Xij = np.asarray(ref.X)[np.asarray(ref.nbr)] - np.asarray(ref.X)[:, None, :]
    M = np.einsum("nka,nkb->nab", Xij, np.asarray(ref.g))
    assert np.max(np.abs(M - np.eye(2))) < 1e-12


def test_quadratic_weights_are_exact_for_bending(x64):
    # pure bending with the plane-strain Poisson term: u = (-k x y, k (x^2 + nu' y^2) / 2), a quadratic field
    _, body = free_body(2)
    ref = body.ref
    X = np.asarray(ref.X) - np.asarray(ref.X).mean(0)
    k, nup = 20.0, 0.66
    u = np.stack([-k * X[:, 0] * X[:, 1], 0.5 * k * (X[:, 0] ** 2 + nup * X[:, 1] ** 2)], 1)
    F = np.asarray(tl.deformation_gradient(ref, jnp.asarray(u)))
    exact = np.stack([np.stack([1.0 - k * X[:, 1], -k * X[:, 0]], -1),
                      np.stack([k * X[:, 0], 1.0 + nup * k * X[:, 1]], -1)], -2)
    assert np.max(np.abs(F - exact)) < 1e-11
    # the order-1 weights miss part of the surface strain (one-sided neighbourhood): not exact there
    _, lin = free_body(1)
    F1 = np.asarray(tl.deformation_gradient(lin.ref, jnp.asarray(u)))
    assert np.max(np.abs(F1 - exact)) > 1e-3 * k * np.abs(X).max()


def test_order_1_momentum_is_the_B_corrected_pair_sum(x64):
    # dv_i/dt = 1/rho0_i sum_j V0_j (P_i B_i + P_j B_j) dW_ij (the textbook TLSPH form)
    _, body = free_body(1)
    ref = body.ref
    rng = np.random.default_rng(3)
    P = rng.standard_normal((ref.n, 2, 2)) * 1e4
    B, dW, nbr, Vn = (np.asarray(a) for a in (ref.B, ref.dW, ref.nbr, ref.Vn))
    PB = P @ B
    expect = np.einsum("nk,nkab,nkb->na", Vn, PB[:, None] + PB[nbr], dW) / np.asarray(ref.rho0)[:, None]
    got = np.asarray(tl.stress_acceleration(ref, jnp.asarray(P)))
    assert np.max(np.abs(got - expect)) < 1e-12 * np.max(np.abs(expect))


@pytest.mark.parametrize("order", [1, 2])
def test_rigid_rotation_is_stress_free(x64, order):
    _, body = free_body(order)
    ref = body.ref
    th = 2.0  # rad: a large rotation, plus a translation
    R = np.array([[math.cos(th), -math.sin(th)], [math.sin(th), math.cos(th)]])
    X = np.asarray(ref.X)
    u = jnp.asarray(X @ R.T + np.array([0.01, -0.02]) - X)
    F = np.asarray(tl.deformation_gradient(ref, u))
    assert np.max(np.abs(F - R)) < 1e-12
    sigma = np.asarray(tl.cauchy_stress(ref, u))
    assert np.max(np.abs(sigma)) < 1e-12 * float(jnp.max(ref.young))
    params = tl.make_params(hourglass=1.0, viscosity=0.1, dtype=jnp.float64)  # every term on
    a, elastic = tl.forces(ref, params, u, jnp.zeros_like(u))
    assert float(jnp.max(jnp.abs(a))) < 1e-12 * stress_scale(ref)
    assert abs(float(elastic)) < 1e-20


@pytest.mark.parametrize("order", [1, 2])
def test_forces_are_the_gradient_of_the_strain_energy(x64, order):
    _, body = free_body(order, nx=9, ny=6)
    ref = body.ref
    u = jnp.asarray(1e-5 * np.random.default_rng(1).standard_normal((ref.n, 2)))

    def energy(u):
        E = tl.green_lagrange(tl.deformation_gradient(ref, u))
        return jnp.sum(ref.V0 * tl.strain_energy_density(E, ref.lam, ref.mu))

    grad = jax.grad(energy)(u)
    a, _ = tl.forces(ref, tl.make_params(hourglass=0.0, dtype=jnp.float64), u, jnp.zeros_like(u))
    assert np.allclose(np.asarray(a), -np.asarray(grad) / np.asarray(ref.mass)[:, None], rtol=0.0,
                       atol=1e-12 * float(jnp.max(jnp.abs(a))))


def _stirred(scene, amplitude=0.5, seed=0):
    p = build(scene).particles
    v = amplitude * np.random.default_rng(seed).standard_normal(p.v.shape)
    return replace(p, v=jnp.asarray(v, p.v.dtype))


@pytest.mark.parametrize("order, hourglass", [(1, 0.0), (2, 0.0), (1, 1.0)])
def test_free_body_conserves_momentum_and_energy(x64, order, hourglass):
    # random velocities of 0.5 m/s rms (c_L = 65 m/s): strains of about 1 %, every mode excited
    scene = parse_scene(block_toml(nx=14, ny=8))
    body = tl.from_scene(scene, _stirred(scene), hourglass=hourglass, order=order)
    ref, params = body.ref, body.params
    m = np.asarray(ref.mass)[:, None]
    p0 = (m * np.asarray(body.state.v)).sum(0)
    scale = (m * np.abs(np.asarray(body.state.v))).sum()
    e0 = float(tl.energies(ref, params, body.state)["total"])

    def drift(dt, n):
        state, e = tl.run(ref, params, body.state, dt, n)
        p1 = (m * np.asarray(state.v)).sum(0)
        assert np.max(np.abs(p1 - p0)) / scale < 1e-12  # linear momentum: round-off
        total = np.asarray(e).sum(axis=1)
        return np.max(np.abs(total - e0)) / e0, (total[-1] - e0) / e0

    big, end = drift(body.dt_stable, 400)
    print(f"order {order}, hourglass {hourglass}: energy error max {big:.2e}, end {end:.2e} over 400 steps")
    if hourglass == 0.0:
        # Symplectic leap-frog on a conservative force: a bounded O(dt^2) error of the highest modes
        # (measured 7.2e-3 for order 1, 1.8e-2 for order 2 at cfl 0.3; the same maximum over 2000 steps),
        # a quarter of it at dt / 2 (measured ratio 0.25): no secular drift.
        assert big < (1e-2 if order == 1 else 2.5e-2)
        half, _ = drift(0.5 * body.dt_stable, 800)
        assert half < 0.3 * big
    else:
        # The hourglass force is not the gradient of a potential: energy moves into its (uncounted) springs
        # and is partly dissipated (measured: end -18 %, max 31 % at alpha = 1 for this random field).
        assert end < 0.0


def test_clamped_particles_stay_put(x64):
    blocks = (block("rubber", (0.0, 0.0), (0.003, 0.006), role="clamp", name="clamp"),
              block("rubber", (0.003, 0.0), (0.012, 0.006), role="solid", name="body"))
    scene = parse_scene(block_toml(blocks=blocks))
    body = tl.from_scene(scene, _stirred(scene), order=1)
    clamped = np.asarray(body.ref.clamped)
    assert clamped.sum() == 18 and np.all(np.asarray(body.state.v)[clamped] == 0.0)
    state, _ = tl.run(body.ref, body.params, body.state, body.dt_stable, 100)
    assert np.all(np.asarray(state.u)[clamped] == 0.0) and np.all(np.asarray(state.v)[clamped] == 0.0)
    assert np.max(np.abs(np.asarray(state.u)[~clamped])) > 0.0


# H / dx = 6, just over one (SPH) period. Measured period / theory: 1.055 with the quadratic gradient weights
# (the scene's choice), 1.157 with the linear correction; the updated-Lagrangian plate gives 1.21 at this
# resolution. Both converge (validation/oscillating_plate.py has the series).
@pytest.mark.parametrize("order, bound", [(2, 0.07), (1, 0.18)])
def test_coarse_plate_period(order, bound):
    r = run_case("oscillating-plate", ["discretisation.dx=0.0033333333333333335", "time.t_end=0.31",
                                       f"numerics.tl_gradient_order={order}"])
    print(r.summary())
    assert r.details["solid_formulation"] == "total-lagrangian"
    assert r.details["tl_gradient_order"] == order
    assert r.details["periods_covered"] >= 1.0
    assert r.details["clamp_max_speed_m_s"] == 0.0
    assert 1.0 < r.measured / r.reference < 1.0 + bound
    assert r.details["tl_energy_drift_rel_max"] < 1e-4  # hourglass control off: conservative


def test_config_rejects_an_unknown_formulation():
    with pytest.raises(ConfigError, match=r"numerics\.solid_formulation.*'updated-lagrangian', 'total-lagrangian'"):
        parse_scene(block_toml(), ["numerics.solid_formulation=total"])


def test_config_rejects_bad_total_lagrangian_coefficients():
    with pytest.raises(ConfigError, match=r"numerics\.tl_gradient_order = 3.*1, 2"):
        parse_scene(block_toml(), ["numerics.tl_gradient_order=3"])
    with pytest.raises(ConfigError, match=r"numerics\.tl_hourglass"):
        parse_scene(block_toml(), ["numerics.tl_hourglass=-1.0"])
    with pytest.raises(ConfigError, match=r"numerics\.tl_viscosity"):
        parse_scene(block_toml(), ["numerics.tl_viscosity=-0.5"])


def test_config_rejects_total_lagrangian_with_water():
    blocks = (block("water", (0.0, 0.0), (0.01, 0.005), role="fluid", name="pool"),)
    with pytest.raises(ConfigError, match=r"solid_formulation = 'total-lagrangian'.*blocks\[0\] \(pool\).*'fluid'"):
        parse_scene(block_toml(blocks=blocks))


def test_config_rejects_total_lagrangian_with_plasticity():
    with pytest.raises(ConfigError, match=r"solid_formulation = 'total-lagrangian'.*'ti6al4v'.*johnson-cook"):
        parse_scene(block_toml(material="ti6al4v"))


def test_config_rejects_total_lagrangian_with_periodic_axes():
    with pytest.raises(ConfigError, match=r"solid_formulation = 'total-lagrangian'.*periodic"):
        parse_scene(block_toml(), ["domain.periodic_x=true"])


def test_updated_lagrangian_stays_the_default():
    scene = parse_scene(block_toml(), ["numerics.solid_formulation=updated-lagrangian"])
    assert scene.numerics.solid_formulation == "updated-lagrangian"
    text = block_toml().replace('solid_formulation = "total-lagrangian"', "")
    assert parse_scene(text).numerics.solid_formulation == "updated-lagrangian"


def test_awj_run_refuses_a_total_lagrangian_scene():
    from awj_jax.simulate import run_scene

    text = block_toml(precision="float32")
    with pytest.raises(ConfigError, match=r"total-lagrangian.*updated-Lagrangian solver only"):
        run_scene(parse_scene(text), text, None, progress=False)
