"""Fixed wall particles hold a hydrostatic water column without leaking."""

import numpy as np
import pytest
from scenes import block, scene_toml

from awj_jax.config import parse_scene
from awj_jax.simulate import prepare

G = 1.0e6  # m/s^2: a strong artificial gravity so rho g H (2 MPa) stands well above the noise

# 2 mm of water on four rows of fixed wall particles, periodic in x
COLUMN = scene_toml(block("water", (0.0, -2.0e-4), (5.0e-4, 0.0), role="wall"),
                    block("water", (0.0, 0.0), (5.0e-4, 2.0e-3)),
                    name="column", lower=(0.0, -2.0e-4), upper=(5.0e-4, 2.2e-3), dx=5.0e-5, periodic_x=True,
                    precision="float64", t_end=2.0e-5, chunk_steps=200, snapshots=0, numerics=f"gravity = [0.0, {-G}]")


def _profile(scene, state):
    p = state.particles
    fluid = np.asarray(p.moving)
    y = np.asarray(p.x[:, 1]) + scene.domain.lower[1]
    pres = np.asarray(p.p)
    top = y[fluid].max()
    sel = fluid & (y < 0.75 * top) & (y > 2 * scene.h)
    slope = -np.polyfit(y[sel], pres[sel], 1)[0]
    near = fluid & (y < 2 * scene.discretisation.dx)
    return y[fluid].min(), slope, pres[near].mean(), top


def test_hydrostatic_column_on_wall(x64):
    """Starting from rest at uniform density the column rings at period 4H/c
    (5.4 us); averaged over the last two periods of 42 us the pressure is
    hydrostatic, and no fluid particle crosses the wall surface at any time."""
    scene = parse_scene(COLUMN)
    prep = prepare(scene)
    state, nbrs = prep.start()
    samples = []
    for _ in range(64):
        state, nbrs, _ = prep.runner.run_chunk(state, nbrs, 1.0, 50)
        ymin, slope, p_wall, top = _profile(scene, state)
        assert ymin > 0.0  # no leak
        samples.append((float(state.time), slope, p_wall, top))
    t = np.array([s[0] for s in samples])
    last = t > t[-1] - 2 * 4 * 2.0e-3 / 1480.0
    slope = np.mean([s[1] for s, k in zip(samples, last) if k])
    p_wall = np.mean([s[2] for s, k in zip(samples, last) if k])
    top = samples[-1][3]
    print(f"hydrostatic slope {slope:.4e} Pa/m vs rho g = {1000 * G:.4e} Pa/m; "
          f"pressure next to wall {p_wall:.4e} Pa vs rho g H = {1000 * G * top:.4e} Pa")
    assert abs(slope / (1000.0 * G) - 1.0) < 0.05
    assert abs(p_wall / (1000.0 * G * top) - 1.0) < 0.05
    assert int(state.particles.active.sum()) == state.particles.n


def test_wall_density_matches_water_compressed_to_gigapascals(x64):
    """Water held at rho = 1250 kg/m^3 (2.62 GPa, e = 0) over a wall: the wall rows that see the water
    invert its EOS at the extrapolated pressure to the water's own density and sound speed (to 1e-9).
    The inversion before (plain Newton from the tangent at rho0, four steps) gave these rows 1294 kg/m^3
    and 9.5 km/s."""
    import dataclasses

    import jax.numpy as jnp

    from awj_jax.physics import fluid
    from awj_jax.scene import build

    toml = scene_toml(block("water", (0.0, -2.0e-4), (5.0e-4, 0.0), role="wall"),
                      block("water", (0.0, 0.0), (5.0e-4, 5.0e-4)),
                      name="squeezed", lower=(0.0, -2.0e-4), upper=(5.0e-4, 7.0e-4), dx=5.0e-5, periodic_x=True,
                      precision="float64", t_end=1.0e-6, chunk_steps=10, snapshots=0)
    built = build(parse_scene(toml))
    p = built.particles
    p = dataclasses.replace(p, rho=jnp.where(p.wall, p.rho, 1250.0), e=jnp.zeros_like(p.e), v=jnp.zeros_like(p.v))
    nbrs = built.model.search.allocate(p.x)
    _, out = fluid.rates(built.model, built.params, p, nbrs.idx)
    water = np.asarray(~out.wall)
    y = np.asarray(out.x[:, 1])  # from the domain's lower edge: the wall's surface is at 2e-4
    wall = np.asarray(out.wall) & (y > 2.0e-4 - 1.5 * built.model.h)  # rows with water in reach
    p_water, c_water = float(np.asarray(out.p)[water][0]), float(np.asarray(out.c)[water][0])
    assert p_water == pytest.approx(2.62e9, rel=0.01)
    rho_w = np.asarray(out.rho)[wall]
    # the step evaluates every row's sound speed from its density (integrate.finish): the same here
    _, c = built.params.materials.pressure_and_sound_speed(built.model.kinds, out.mat, out.rho, out.e)
    c_w = np.asarray(c)[wall]
    print(f"water {p_water:.4g} Pa, c {c_water:.1f} m/s; wall rows: rho {rho_w.min():.6f}-{rho_w.max():.6f}, "
          f"c {c_w.min():.1f}-{c_w.max():.1f} m/s")
    np.testing.assert_allclose(rho_w, 1250.0, rtol=1e-9)
    np.testing.assert_allclose(c_w, c_water, rtol=1e-8)
