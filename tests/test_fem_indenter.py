"""The finite-element rigid-indenter impact (awj_jax/fem/target, contact, indenter, impact) and the crater
metrics (awj_jax/crater_metrics): the plane-strain element, the graded target, the contact's momentum, the
momentum and energy balances of an impact, a zero-speed and symmetry sanity check, Hertz's elastic impact of
a sphere, and the metrics and the mesh-study formulas on synthetic data with known answers. Coarse meshes:
the crater references themselves are benchmarks/crater_fem.py."""

import dataclasses
import math

import jax.numpy as jnp
import numpy as np
import pytest

from awj_jax.crater_metrics import crater_metrics, grid_convergence, rebound_depth, surface_crossing
from awj_jax.fem import contact, element, impact, indenter
from awj_jax.fem.target import TargetMesh, around_indenter, graded
from awj_jax.materials import COPPER_OFHC, TI6AL4V
from awj_jax.pytree import replace
from awj_jax.schema import ConfigError

R = 50.0e-6
PER_RADIUS = 4  # the impact tests' mesh (R/h = 4 over [0, 2R] x [-1.5R, 0], to 25 R): one compilation per geometry


def _mesh():
    return around_indenter(R, PER_RADIUS, extent=25.0)


@pytest.fixture(autouse=True)
def _float64(x64):
    yield


def _elastic(material):
    """The material with a yield stress no impact here reaches (an elastic target through the same update)."""
    return dataclasses.replace(material, jc_a=1.0e13, jc_b=0.0)


# ---------------------------------------------------------------- the plane-strain element and the target


def test_plane_strain_element_pressure_and_rates():
    """Plane strain on the target mesh: the element volumes are areas adding up to W H; a uniform pressure
    loads only the boundary nodes, the surface with p W per unit depth; v = (a x, b y) gives L = diag(a, b)
    and no hoop rate at every Gauss point."""
    mesh = TargetMesh.of(10e-6, 30e-6, 20e-6, 100e-6, 80e-6, 1.2)
    x = jnp.asarray(mesh.nodes)
    el = jnp.asarray(mesh.elements)
    area = float(element.volume(el, x, plane_strain=True).sum())
    assert area == pytest.approx(mesh.width * mesh.depth, rel=1e-12)
    p = 1.0e8
    E = el.shape[0]
    f = np.asarray(element.forces(el, x, jnp.zeros((E, 4, 4)), jnp.full(E, p), plane_strain=True))
    xs, ys = mesh.nodes[:, 0], mesh.nodes[:, 1]
    interior = (xs > 0.0) & (xs < mesh.width) & (ys > -mesh.depth) & (ys < 0.0)
    assert np.abs(f[interior]).max() < 1e-9 * p * mesh.width
    assert f[mesh.surface, 1].sum() == pytest.approx(p * mesh.width, rel=1e-12)  # pushes the surface up
    a, b = 300.0, -700.0
    v = jnp.stack([a * x[:, 0], b * x[:, 1]], axis=-1)
    L, hoop, w = element.velocity_gradient(el, x, v, plane_strain=True)
    np.testing.assert_allclose(L, np.broadcast_to(np.diag([a, b]), L.shape), atol=1e-9 * abs(b))
    assert float(jnp.abs(hoop).max()) == 0.0
    # the axisymmetric weights of the same mesh are r det J: a volume per radian W^2 H / 2
    assert float(element.volume(el, x).sum()) == pytest.approx(0.5 * mesh.width**2 * mesh.depth, rel=1e-12)


def test_graded_target_mesh():
    """Uniform h over the fine zone, then sizes growing by g to the extent; boundaries as documented."""
    s = graded(1.0, 3.0, 10.0, 1.5)
    np.testing.assert_allclose(s, [0, 1, 2, 3, 4.5, 6.75, 10.125])
    mesh = around_indenter(R, 8)
    h = R / 8
    dx = np.diff(np.unique(mesh.nodes[:, 0]))
    assert np.allclose(dx[:16], h) and np.allclose(dx[17:] / dx[16:-1], 1.08)
    assert mesh.width >= 40 * R and mesh.depth >= 40 * R
    assert np.all(mesh.nodes[mesh.surface, 1] == 0.0) and np.all(np.diff(mesh.nodes[mesh.surface, 0]) > 0)
    assert mesh.axis.sum() == mesh.ny + 1 and mesh.fixed.sum() == mesh.nx + mesh.ny + 1
    with pytest.raises(ConfigError, match="growth"):
        TargetMesh.of(h, R, R, 10 * R, 10 * R, 3.0)
    with pytest.raises(ConfigError, match="element size"):
        TargetMesh.of(0.0, R, R, 10 * R, 10 * R)


# ---------------------------------------------------------------- contact


def test_contact_impulses_conserve_momentum_and_close_the_gaps():
    """Three nodes against a circle: two inside get impulses along their normals that close their gaps to
    first order, the one outside none; the nodes' z momentum change is the indenter's, opposite."""
    rc, c, M, dt = 1.0, 0.9, 5.0, 1.0e-3
    x = jnp.asarray([[0.0, -0.05], [0.3, -0.02], [1.5, 0.0]])
    mass = jnp.asarray([0.2, 0.3, 0.4])
    dv, du, active = contact.impulses(x, mass, jnp.asarray(c), M, rc, dt)
    assert np.asarray(active).tolist() == [True, True, False]
    assert float(jnp.sum(mass * dv[:, 1]) + M * du) == pytest.approx(0.0, abs=1e-14)
    assert float(jnp.abs(dv[2]).max()) == 0.0
    # the linearised gaps after the impulses: g + dt (n . dv - n_z du) = 0
    d = x - jnp.asarray([0.0, c])
    n = d / jnp.linalg.norm(d, axis=1)[:, None]
    gap = jnp.linalg.norm(d, axis=1) - rc
    closed = gap + dt * (jnp.sum(n * dv, axis=1) - n[:, 1] * du)
    np.testing.assert_allclose(np.asarray(closed[:2]), 0.0, atol=1e-14)
    assert float(dv[0, 0]) == 0.0  # the axis node is pushed along the axis


# ---------------------------------------------------------------- impacts


def _impact(plane_strain, velocity=150.0):
    mesh = _mesh()
    model, state = indenter.build(TI6AL4V, R, velocity, mesh, plane_strain=plane_strain)
    return mesh, model, state


@pytest.mark.parametrize("plane_strain", [True, False])
def test_impact_momentum_and_energy(plane_strain):
    """A coarse plastic impact at 150 m/s (R/h = 4) to past the rebound. With the fixed boundaries released
    (the target is then free), the z momentum of target + indenter stays -M V to round-off for the whole
    impact; with them, until the waves approach them. Kinetic + internal energy (plasticity included) stays
    within 3 % of M V^2 / 2 (the kinematic contact dissipates O(h); the benchmark's runs, R/h 8 to 32, keep it
    under 1 %)."""
    mesh, model, state = _impact(plane_strain)
    free = replace(model, fixed=jnp.zeros_like(model.fixed))
    k0 = float(indenter.kinetic_energy(model, state))
    p0 = float(indenter.momentum(model, state))
    s_free, s_fixed = state, state
    drift_free, drift_fixed, energy = 0.0, 0.0, 0.0
    t_quiet = 0.1 * mesh.depth / impact.longitudinal_speed(TI6AL4V)  # the waves are far from the boundaries
    for t in np.concatenate([[10e-9, 20e-9, 30e-9], np.linspace(50e-9, 250e-9, 9)]):
        s_free = impact.advance(free, s_free, t)
        drift_free = max(drift_free, abs(float(indenter.momentum(free, s_free)) / p0 - 1.0))
        total = float(indenter.kinetic_energy(free, s_free) + indenter.internal_energy(free, s_free))
        energy = max(energy, abs(total / k0 - 1.0))
        if t < t_quiet:
            s_fixed = impact.advance(model, s_fixed, t)
            drift_fixed = max(drift_fixed, abs(float(indenter.momentum(model, s_fixed)) / p0 - 1.0))
    plastic = float(indenter.internal_energy(free, s_free)) / k0
    assert float(s_free.u) > 0.0 and int(s_free.n_contact) == 0, f"not rebounded: u = {float(s_free.u):.1f} m/s"
    assert drift_free < 1e-12, f"momentum drift {drift_free:.2e} (free target)"
    assert drift_fixed < 1e-12, f"momentum drift {drift_fixed:.2e} before {t_quiet * 1e9:.0f} ns (fixed boundaries)"
    assert energy < 0.03, f"|K + U - K0| / K0 = {energy:.4f} (internal {plastic:.3f} K0 at the end)"
    assert plastic > 0.5, f"internal energy {plastic:.3f} K0: the impact should be mostly plastic"


def test_zero_speed_and_symmetry():
    """At zero speed nothing moves, no node touches the indenter and no stress appears. In an impact (150 m/s,
    plane strain, to past the rebound) the axis nodes stay on the axis, the crater is deepest at the axis, the
    crater after the rebound is shallower than at the deepest and the indenter has stopped above it."""
    mesh, model, state = _impact(True, velocity=0.0)
    still = impact.advance(model, state, 50e-9)
    assert int(still.steps) > 50
    assert float(jnp.abs(still.x - state.x).max()) == 0.0 and float(jnp.abs(still.S).max()) == 0.0
    assert float(still.u) == 0.0 and float(still.c) == R and int(still.n_contact) == 0
    _, model, state = _impact(True)
    end = impact.advance(model, state, 250e-9)
    x = np.asarray(end.x)
    assert np.all(x[mesh.axis, 0] == 0.0)
    surf = x[mesh.surface]
    deepest = surf[np.argmin(surf[:, 1]), 0]
    assert deepest == 0.0, f"deepest surface node at x = {deepest:.3g} m"
    m = crater_metrics(surf[:, 0], surf[:, 1], [0.0, float(end.tip_min)], [-150.0, float(end.u)])
    assert int(end.n_contact) == 0 and m.v_out > 0.0 and 0.0 < m.depth_final < m.depth_max, f"{m}"
    assert float(end.c - R) > -m.depth_final, "the indenter's tip is below the crater's bottom"


def test_hertz_elastic_sphere():
    """An elastic sphere impact (axisymmetric, a yield stress never reached, 20 m/s): the maximum approach and
    the contact time against Hertz's impact, delta_max = (15 m v^2 / (16 E* sqrt(R)))^(2/5), t_c = 2.94
    delta_max / v (m the whole sphere, 1/E* = (1 - nu^2) / E of the target's E = 9KG / (3K + G), K = rho0 c0^2).
    h = 2 um: the contact radius at the deepest, sqrt(R delta), is about 4 elements; the reflected wave
    returns after t_c. Measured: delta_max -2.3 %, t_c -0.18 %, e = 0.956 (the waves the impact radiates),
    energy error 0.10 % (at h = 1 um, fine zone 24 um, to 1 mm with growth 1.15: -2.5 %, -0.28 %)."""
    m = _elastic(TI6AL4V)
    K, G = m.rho0 * m.c0**2, m.shear_modulus
    E, nu = 9.0 * K * G / (3.0 * K + G), (3.0 * K - 2.0 * G) / (2.0 * (3.0 * K + G))
    v = 20.0
    mass = 7850.0 * 4.0 / 3.0 * math.pi * R**3
    d_max = (15.0 * mass * v**2 / (16.0 * E / (1.0 - nu**2) * math.sqrt(R))) ** 0.4
    t_c = 2.94 * d_max / v
    mesh = TargetMesh.of(2.0e-6, 16e-6, 16e-6, 0.6e-3, 0.6e-3, 1.2)
    res = impact.run(m, R, v, mesh, plane_strain=False, sample_dt=t_c / 100, settle=0.1)
    msg = (f"delta_max {res.depth_max_exact * 1e6:.4f} um vs Hertz {d_max * 1e6:.4f} um "
           f"({res.depth_max_exact / d_max - 1:+.2%}); contact {res.t_contact * 1e9:.1f} ns vs {t_c * 1e9:.1f} ns "
           f"({res.t_contact / t_c - 1:+.2%}); e = {res.metrics.restitution:.3f}; energy {res.energy_error:.2e}; "
           f"reflected wave back at {res.t_return * 1e9:.0f} ns")
    assert res.max_plastic_strain == 0.0
    assert res.t_return > res.t_contact, msg
    assert res.depth_max_exact == pytest.approx(d_max, rel=0.05), msg
    assert res.t_contact == pytest.approx(t_c, rel=0.05), msg
    assert res.metrics.restitution > 0.9, msg


def test_bad_input_names_the_field():
    mesh = around_indenter(R, 2)
    with pytest.raises(ConfigError, match="velocity"):
        indenter.build(TI6AL4V, R, -1.0, mesh, plane_strain=True)
    with pytest.raises(ConfigError, match="radius"):
        indenter.build(TI6AL4V, 0.0, 100.0, mesh, plane_strain=True)
    with pytest.raises(ConfigError, match="Johnson-Cook"):
        indenter.build(dataclasses.replace(COPPER_OFHC, strength="elastic"), R, 100.0, mesh, plane_strain=True)


@pytest.mark.parametrize("plane_strain", [True, False])
def test_half_model_has_the_full_problems_mass_ratio(plane_strain):
    """The mesh is the half x >= 0 of a problem symmetric about the axis, so the indenter's mass against the
    target's must be that of the whole problem: a cylinder rho_i pi R^2 on a block 2 W x H (plane strain, per
    unit depth), or a sphere rho_i 4/3 pi R^3 on a disc pi W^2 H (axisymmetric). Both sides are computed
    here from the full geometry, not from the half model's formulas."""
    mesh = _mesh()
    model, _ = indenter.build(TI6AL4V, R, 150.0, mesh, plane_strain=plane_strain)
    W, H = mesh.width, mesh.depth
    if plane_strain:
        full = 7850.0 * math.pi * R**2 / (TI6AL4V.rho0 * 2.0 * W * H)
    else:
        full = 7850.0 * 4.0 / 3.0 * math.pi * R**3 / (TI6AL4V.rho0 * math.pi * W**2 * H)
    half = model.indenter_mass / float(jnp.sum(model.nodal_mass))
    assert half == pytest.approx(full, rel=1e-12)


# ---------------------------------------------------------------- metrics


def test_crater_metrics_on_a_synthetic_surface():
    """A piecewise-linear crater: bottom -D at the axis, back to 0 at x = a, a lip of height P at b, level
    beyond; an indenter history from -V in to +V_out with its deepest tip at -D_max."""
    D, a, b, c, P = 3.0e-6, 20.0e-6, 26.0e-6, 40.0e-6, 0.8e-6
    xs = np.linspace(0.0, 60e-6, 601)
    ys = np.interp(xs, [0.0, a, b, c, 60e-6], [-D, 0.0, P, 0.0, 0.0])
    t = np.linspace(0.0, 1.0, 101)
    z_tip = -4.0e-6 * np.sin(np.pi * t)
    v = np.linspace(-150.0, 45.0, 101)
    rng = np.random.default_rng(1)
    order = rng.permutation(len(xs))  # any order
    m = crater_metrics(xs[order], ys[order], z_tip, v)
    assert m.depth_max == pytest.approx(4.0e-6, rel=1e-12)
    assert m.depth_final == pytest.approx(D, rel=1e-12)
    assert m.diameter == pytest.approx(2.0 * a, rel=1e-9), f"diameter {m.diameter}"
    assert m.pile_up == pytest.approx(P, rel=1e-12)
    assert (m.v_in, m.v_out) == (150.0, 45.0) and m.restitution == pytest.approx(0.3)
    assert math.isnan(surface_crossing(xs, -1.0 - ys))  # never back to y = 0
    assert set(m.as_dict()) == {"depth_max", "depth_final", "diameter", "pile_up", "v_in", "v_out", "restitution"}


def test_rebound_depth_averages_a_ringing_floor_over_its_window():
    """A floor that rings about D with amplitude a after t0: the window's mean is D (whole periods), its
    spread 2 a; the samples before the window (the deepest point, 2 D) do not enter; an empty window is NaN."""
    D, a, t0 = 4.0e-6, 0.6e-6, 0.3e-6
    t = np.linspace(0.0, 0.6e-6, 601)
    period = 0.1e-6
    depth = np.where(t < t0, 2.0 * D, D + a * np.sin(2.0 * np.pi * (t - t0) / period))
    mean, spread = rebound_depth(t[:-1], depth[:-1], t0)  # t0 to t0 + 3 periods, end point left out
    assert mean == pytest.approx(D, rel=1e-9)
    assert spread == pytest.approx(2.0 * a, rel=1e-3)
    assert all(map(math.isnan, rebound_depth(t, depth, 1.0)))


def test_grid_convergence_recovers_a_known_order():
    """f(h) = f0 + C h^p on h = 4, 2, 1 (r = 2): the observed order is p, the extrapolation f0, and the GCI
    Fs |e21| / (r^p - 1); an oscillating sequence is flagged; no change leaves the order undefined."""
    f0, C, p = 10.0, 0.3, 1.7
    f = [f0 + C * h**p for h in (4.0, 2.0, 1.0)]
    out = grid_convergence(*f, ratio=2.0)
    assert out["order"] == pytest.approx(p, rel=1e-12)
    assert out["extrapolated"] == pytest.approx(f0, rel=1e-12)
    assert out["gci"] == pytest.approx(1.25 * abs((f[1] - f[2]) / f[2]) / (2.0**p - 1.0), rel=1e-12)
    assert out["oscillatory"] is False
    osc = grid_convergence(10.4, 9.8, 10.05, 2.0)
    assert osc["oscillatory"] is True and osc["order"] == pytest.approx(math.log(0.6 / 0.25) / math.log(2.0))
    assert grid_convergence(1.0, 2.0, 2.0, 2.0)["order"] is None
    diverging = grid_convergence(1.0, 1.1, 1.5, 2.0)  # the differences grow: no extrapolation
    assert diverging["order"] < 0.0 and diverging["gci"] is None
