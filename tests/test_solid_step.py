"""Invariants of the SPH step with solids: momentum, energy, objectivity, interfaces, failure."""

import jax.numpy as jnp
import numpy as np
import pytest
from helpers import periodic_box_toml, stirred, totals
from scenes import block, scene_toml

from awj_jax.config import parse_scene
from awj_jax.integrate import compute_rates
from awj_jax.physics import strength
from awj_jax.pytree import replace
from awj_jax.scene import build
from awj_jax.simulate import prepare


def solid_box_toml(n=14, dx=1e-4, material="ti6al4v", precision="float64", extra_blocks="", numerics=""):
    """A doubly periodic box of solid particles (the lower half when ``extra_blocks`` fills the rest)."""
    return periodic_box_toml(n=n, dx=dx, precision=precision, t_end=1.0, extra=f"[numerics]\n{numerics}",
                             material=material, role="solid", height=0.5 if extra_blocks else 1.0,
                             extra_blocks=extra_blocks)


def test_solid_box_conserves_momentum_and_energy(x64):
    """Closed periodic TC4 box, stirred hard enough to yield: momentum to round-off; kinetic +
    internal energy (elastic and plastic work both sit in e) to the leap-frog's O(dt^2) error."""
    errors = []
    for dt in (2e-9, 1e-9):
        prep = prepare(parse_scene(solid_box_toml(), [f"time.dt={dt}"]))
        parts = stirred(prep, 40.0)
        state, nbrs = prep.start(parts)
        mom0, ke0, ie0 = totals(state)
        state, nbrs, _ = prep.runner.run_chunk(state, nbrs, 1.0, int(round(3e-7 / dt)))
        mom1, ke1, ie1 = totals(state)
        scale = float(np.sum(np.asarray(parts.mass) * np.linalg.norm(np.asarray(parts.v), axis=1)))
        drift = np.abs(mom1 - mom0).max() / scale
        errors.append(abs(ke1 + ie1 - ke0 - ie0) / ke0)
        eps_p = float(state.particles.solid.eps_p.max())
        print(f"dt {dt:.0e}: momentum drift {drift:.2e}, energy error {errors[-1]:.2e}, max eps_p {eps_p:.3g}")
        assert eps_p > 0.0  # the test exercises the plastic return
        assert drift < 1e-13
    print(f"energy error ratio {errors[0] / errors[1]:.2f}")
    assert errors[1] < 1e-3
    assert 2.8 < errors[0] / errors[1] < 5.5  # second order


@pytest.mark.parametrize("corrected", [False, True])
def test_rigid_rotation_keeps_stress_invariants(x64, corrected):
    """A pre-stressed patch in rigid rotation: the Jaumann rate turns S with the body, so its
    invariant S:S does not change (2 S:dS/dt = 0) and no spurious strain-rate stress appears.
    With the corrected gradient the spin (hence dS/dt) is exact; without, it carries the ~1 %
    kernel-sum error of the plain SPH gradient, but the invariant is still kept."""
    numerics = "artificial_stress = 0.0\ngradient_correction = " + ("true" if corrected else "false")
    scene = parse_scene(solid_box_toml(n=24, material="garnet", numerics=numerics)
                        .replace("periodic_x = true", "periodic_x = false")
                        .replace("periodic_y = true", "periodic_y = false"))
    built = build(scene)
    p = built.particles
    x = np.asarray(p.x)
    c = x.mean(0)
    omega = 1.0e4  # rad/s
    v = omega * np.stack([-(x[:, 1] - c[1]), x[:, 0] - c[0]], 1)
    S0 = np.array([2.0e8, -1.0e8, 5.0e7, -1.0e8])
    sol = replace(p.solid, S=jnp.asarray(np.broadcast_to(S0, (p.n, 4)).copy()))
    p = replace(p, v=jnp.asarray(v), solid=sol)
    nbrs = built.model.search.allocate(p.x)
    rates, _ = compute_rates(built.model, built.params, p, nbrs.idx)
    interior = np.all(np.abs(x - c) < 6 * built.model.h, axis=1)
    dS = np.asarray(rates.dS)[interior]
    # expected: dS/dt = S Omega^T + Omega S with Omega_xy = -omega
    w = -omega
    expected = np.array([2 * w * S0[2], -2 * w * S0[2], w * (S0[1] - S0[0]), 0.0])
    err = np.abs(dS - expected).max() / np.abs(expected).max()
    SdS = dS[:, 0] * S0[0] + dS[:, 1] * S0[1] + dS[:, 3] * S0[3] + 2 * dS[:, 2] * S0[2]
    inv = np.abs(SdS).max() / (np.sqrt(float(strength.double_contraction(jnp.asarray(S0)))) *
                               np.sqrt(np.asarray(strength.double_contraction(jnp.asarray(dS)))).max())
    print(f"corrected={corrected}: spin-rate error {err:.2e}; S:dS / (|S| |dS|) = {inv:.2e}")
    assert inv < 1e-9
    assert err < (1e-9 if corrected else 0.03)
    assert np.allclose(dS[:, 0] + dS[:, 1] + dS[:, 3], 0.0, atol=1e-9 * np.abs(expected).max())  # traceless


def test_uniform_stress_across_water_tc4_interface_is_in_equilibrium(x64):
    """Water above TC4 at one uniform pressure: no net force on the interface rows (the
    interface form (sigma_i + sigma_j)/(rho_i rho_j)); the plain form would push them apart."""
    water = block("water", (0.0, 7.0e-4), (1.4e-3, 1.4e-3))
    built = build(parse_scene(solid_box_toml(extra_blocks=water)))
    p = built.particles
    assert built.model.interfaces
    from awj_jax.materials import TI6AL4V, WATER
    from awj_jax.validation.water_hammer import reflected_shock_pressure  # noqa: F401  (the Hugoniot lives there)

    p_target = 1.0e8
    water = np.asarray(p.mat) == built.materials.names.index("water")
    # density at which each material's EOS gives p_target (linear estimate plus Newton via the table)
    rho = np.where(water, WATER.rho0 * (1 + p_target / (WATER.rho0 * WATER.c0**2)),
                   TI6AL4V.rho0 * (1 + p_target / (TI6AL4V.rho0 * TI6AL4V.c0**2)))
    from awj_jax import eos

    f = built.materials.pressure_fn(built.model.kinds, p.mat)
    rho = np.asarray(eos.density_from_pressure(f, jnp.full(p.n, p_target), p.e, built.materials.rho0[p.mat],
                                               built.materials.c0[p.mat], jnp.asarray(rho)))
    p = replace(p, rho=jnp.asarray(rho), mass=jnp.asarray(rho * 1e-8))
    nbrs = built.model.search.allocate(p.x)
    rates, q = compute_rates(built.model, built.params, p, nbrs.idx)
    assert np.allclose(np.asarray(q.p), p_target, rtol=1e-9)
    a = np.abs(np.asarray(rates.dv)).max()
    scale = p_target / (WATER.rho0 * 1e-4)
    print(f"max |dv/dt| at uniform pressure {a:.3e} m/s^2 (scale p/(rho dx) = {scale:.3e})")
    assert a < 1e-9 * scale


def _tc4_box_and_unit_stresses(seed: int):
    """(prepared 24 x 24 TC4 box, its flow stress at rest sy (N,), random traceless deviatoric stresses of unit
    von Mises stress (N, 4), the generator that drew them) for the compacted-return tests."""
    from awj_jax.physics import solid as solid_lib

    prep = prepare(parse_scene(solid_box_toml(n=24)))
    mats, p = prep.built.params.materials, prep.built.particles
    jc = solid_lib._gather(mats.jc(prep.built.model.kinds), p.mat)
    sy = np.asarray(strength.flow_stress(p.solid.eps_p, p.solid.eps_p * 0.0, p.solid.T, jc))
    rng = np.random.default_rng(seed)
    direction = rng.standard_normal((p.n, 4))
    direction[:, 3] = -direction[:, 0] - direction[:, 1]  # traceless
    return prep, sy, direction / np.asarray(strength.von_mises(jnp.asarray(direction)))[:, None], rng


@pytest.mark.parametrize("rows,path", [(None, "compact"), ((8, 64), "compact"), ((8, 32), "full")])
def test_compacted_radial_return_equals_the_return_over_all_rows(x64, rows, path):
    """end_of_step over the rows at or near yield only (Model.plastic_rows) gives what the return over every row
    gives: the same S, eps_p, eps_dot_p, T, damage, failed, to round-off, from the smallest buffer that holds the
    candidates (the scene's eighth; a second buffer when the first is too small); with more candidates than the
    largest buffer it takes the full return. A 24 x 24 TC4 box, 40 rows pushed 60 % past the yield surface, some
    just below it."""
    import dataclasses

    from awj_jax.physics import solid as solid_lib

    prep, sy, S, rng = _tc4_box_and_unit_stresses(seed=1)
    model, mats = prep.built.model, prep.built.params.materials
    assert model.plastic_rows == (128, 320)  # 576 plastic particles: an eighth and a half, rounded up to 64
    p = prep.built.particles
    level = np.full(p.n, 0.5)
    level[:40], level[40:60] = 1.6, 0.9995  # plastic; within the candidates' margin, elastic
    q = replace(p, solid=replace(p.solid, S=jnp.asarray(S * (level * sy)[:, None]),
                                 eps_p=jnp.asarray(rng.uniform(0.0, 0.3, p.n))))
    compact = model if rows is None else dataclasses.replace(model, plastic_rows=rows)
    cand = int(np.sum(level > 1.0 - solid_lib.YIELD_MARGIN))
    assert (cand <= max(compact.plastic_rows)) == (path == "compact")
    dt = 2e-9
    a = solid_lib.end_of_step(compact, mats, q, dt).solid
    b = solid_lib.end_of_step(dataclasses.replace(model, plastic_rows=()), mats, q, dt).solid
    assert float(jnp.max(a.eps_p - q.solid.eps_p)) > 0.0 and int(jnp.sum(a.eps_p > q.solid.eps_p)) == 40
    for name in ("S", "eps_p", "eps_dot_p", "T", "damage"):
        x, y = np.asarray(getattr(a, name)), np.asarray(getattr(b, name))
        np.testing.assert_allclose(x, y, rtol=1e-13, atol=1e-13 * np.abs(y).max(), err_msg=name)
    assert np.array_equal(np.asarray(a.failed), np.asarray(b.failed))
    # and its derivatives with respect to the material table (the implicit-function gradient of the return)
    import jax

    def loss(m):
        return lambda table: jnp.sum(solid_lib.end_of_step(m, table, q, dt).solid.eps_p)
    ga = jax.tree_util.tree_leaves(jax.grad(loss(compact))(mats))
    gb = jax.tree_util.tree_leaves(jax.grad(loss(dataclasses.replace(model, plastic_rows=())))(mats))
    assert any(float(jnp.abs(x).max()) > 0.0 for x in gb)
    for x, y in zip(ga, gb):
        np.testing.assert_allclose(np.asarray(x), np.asarray(y), rtol=1e-10, atol=1e-12 * float(jnp.abs(y).max()))


def test_failed_particles_carry_compression_only(x64):
    """Failed particles stay in the sums with S = 0 and p >= 0: in tension they push nothing, compressed
    they push back like the rest."""
    prep = prepare(parse_scene(solid_box_toml()))
    p = prep.built.particles
    failed = np.zeros(p.n, bool)
    failed[[3, 50]] = True
    sol = replace(p.solid, failed=jnp.asarray(failed), S=jnp.full_like(p.solid.S, 1e8))
    for scale, sign in ((0.99, -1.0), (1.01, 1.0)):  # uniformly stretched (tension), compressed
        q = replace(p, rho=p.rho * scale, solid=sol)
        nbrs = prep.runner.search.allocate(q.x)
        _, out = compute_rates(prep.built.model, prep.built.params, q, nbrs.idx)
        pr = np.asarray(out.p)
        assert np.all(pr[~failed] * sign > 0.0)  # intact: tension / compression as the EOS says
        if sign < 0:
            assert np.all(pr[failed] == 0.0)  # failed: no tension
        else:
            np.testing.assert_allclose(pr[failed], pr[~failed][0], rtol=1e-12)  # compression as any other


def test_failed_particle_fired_into_intact_block_does_not_pass_through(x64):
    """A failed TC4 particle at 300 m/s onto an intact TC4 block stops within one dx of the surface: failed
    material carries compression (it used to fly through intact material ballistically)."""
    dx = 1e-4
    text = scene_toml(block("ti6al4v", (0.0, 0.0), (2.0e-3, 3.0e-4), role="clamp"),
                      block("ti6al4v", (0.0, 3.0e-4), (2.0e-3, 1.0e-3), role="solid"),
                      block("ti6al4v", (9.5e-4, 1.1e-3), (1.05e-3, 1.2e-3), role="solid", name="shot",
                            velocity=(0.0, -300.0)),
                      name="failed-shot", lower=(0.0, 0.0), upper=(2.0e-3, 2.0e-3), dx=dx, precision="float64",
                      t_end=1.5e-6, numerics="artificial_stress = 0.0")
    prep = prepare(parse_scene(text))
    p = prep.built.particles
    shot = np.asarray(p.v)[:, 1] < 0.0
    assert shot.sum() == 1
    sol = replace(p.solid, failed=jnp.asarray(shot), damage=jnp.where(jnp.asarray(shot), 1.0, 0.0))
    state, nbrs = prep.start(replace(p, solid=sol))
    surface = float(np.asarray(p.x)[~shot, 1].max())
    lowest = np.inf
    for _ in range(8):
        state, nbrs, _ = prep.runner.run_chunk(state, nbrs, 1.5e-6, 40)
        lowest = min(lowest, float(np.asarray(state.particles.x)[shot, 1].min()))
    depth = (surface - lowest) / dx
    v_end = float(np.asarray(state.particles.v)[shot, 1][0])
    print(f"failed shot: deepest {depth:+.2f} dx below the surface row, final v_y {v_end:.1f} m/s")
    assert bool(np.asarray(state.particles.active)[shot][0])
    assert depth < 1.0
    assert v_end > -300.0 * 0.5  # stopped (or bounced), not still flying at its impact speed


@pytest.mark.parametrize("role, material, msg", [("fluid", "ti6al4v", "role = 'solid'"),
                                                 ("solid", "water", "needs a material with strength")])
def test_block_role_must_match_material(role, material, msg):
    from awj_jax.schema import ConfigError

    text = solid_box_toml(material=material).replace('role = "solid"', f'role = "{role}"')
    with pytest.raises(ConfigError, match=msg):
        build(parse_scene(text))


def test_batch_members_share_one_buffer_and_keep_the_switch(x64):
    """Model.members_axis: under ``vmap`` the compacted return's buffer is chosen once for all members (the
    largest member's count), so the jaxpr keeps a ``cond`` (without the axis, the batched index makes every
    buffer and the full return run: no ``cond`` left); each member's result equals its full return. Two
    members of a 24 x 24 TC4 box: one with 40 rows past yield (the first buffer holds them), one with 200 (it
    needs the second); both take the second."""
    import dataclasses

    import jax

    from awj_jax.physics import solid as solid_lib

    prep, sy, S, _ = _tc4_box_and_unit_stresses(seed=2)
    model, mats = prep.built.model, prep.built.params.materials
    p = prep.built.particles
    members = []
    for k in (40, 200):
        level = np.full(p.n, 0.5)
        level[:k] = 1.6
        members.append(replace(p, solid=replace(p.solid, S=jnp.asarray(S * (level * sy)[:, None]))))
    stacked = jax.tree_util.tree_map(lambda *a: jnp.stack(a), *members)
    dt = 2e-9
    batch = dataclasses.replace(model, members_axis="members")

    def eps(m):
        return jax.vmap(lambda q: solid_lib.end_of_step(m, mats, q, dt).solid.eps_p, axis_name="members")

    prims = {e.primitive.name for e in jax.make_jaxpr(eps(batch))(stacked).jaxpr.eqns}
    plain = {e.primitive.name for e in jax.make_jaxpr(eps(model))(stacked).jaxpr.eqns}
    assert "cond" in prims and "pmax" in prims and "cond" not in plain
    got = np.asarray(eps(batch)(stacked))
    for b, q in enumerate(members):
        full = np.asarray(solid_lib.end_of_step(dataclasses.replace(model, plastic_rows=()), mats, q, dt).solid.eps_p)
        assert int(np.sum(full > 0.0)) == (40, 200)[b]
        np.testing.assert_allclose(got[b], full, rtol=1e-13, atol=1e-13 * np.abs(full).max())
