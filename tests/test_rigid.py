"""Rigid-body dynamics of the grains (physics/rigid.py) and the coupling to the water."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import periodic_box_toml

from awj_jax import integrate
from awj_jax.config import parse_scene
from awj_jax.physics import rigid
from awj_jax.pytree import replace
from awj_jax.rollout import advance
from awj_jax.simulate import prepare

GRAIN = """
[[grains]]
shape = "triangle"
size = {size}
centres = [[{cx}, {cy}]]
angles = [0.3]
velocity = [{vx}, {vy}]
omega = {omega}
"""


def grain_in_water(vx=0.0, vy=-50.0, omega=1e5, n=40, dx=2e-5, overrides=()):
    L = n * dx
    text = periodic_box_toml(n=n, dx=dx, t_end=1e-7) + GRAIN.format(size=8 * dx, cx=L / 2, cy=L / 2, vx=vx, vy=vy,
                                                                     omega=omega)
    return prepare(parse_scene(text, overrides))


def test_segment_sums_give_force_and_torque_of_the_nodes(x64):
    prep = grain_in_water()
    parts, bodies = prep.built.particles, prep.built.bodies
    parts = rigid.place_nodes(prep.built.model, parts, bodies)
    rng = np.random.default_rng(0)
    f = jnp.asarray(rng.standard_normal((parts.n, 2)))
    out = rigid.accelerations(prep.built.model, prep.built.params, parts, bodies, f, jnp.zeros(()))
    node = np.asarray(parts.rigid)
    fn = np.asarray(f)[node]
    arm = np.asarray(parts.x)[node] - np.asarray(bodies.X)[0]
    force = fn.sum(0)
    torque = np.sum(arm[:, 0] * fn[:, 1] - arm[:, 1] * fn[:, 0])
    np.testing.assert_allclose(np.asarray(out.A)[0] * float(bodies.mass[0]), force, rtol=1e-12)
    np.testing.assert_allclose(float(out.alpha[0]) * float(bodies.inertia[0]), torque, rtol=1e-10)


def test_body_mass_and_inertia_are_the_polygon_closed_forms(x64):
    prep = grain_in_water()
    b = prep.built.bodies
    h = 8 * 2e-5
    s = 2 * h / np.sqrt(3)
    m = 4100.0 * np.sqrt(3) * h * h / 3
    assert float(b.mass[0]) == pytest.approx(m, rel=1e-12)
    assert float(b.inertia[0]) == pytest.approx(m * s * s / 12, rel=1e-12)
    # node SPH masses: water's rho0 times the node areas, which add up to the triangle's area
    p = prep.built.particles
    node = np.asarray(p.rigid)
    assert float(np.asarray(p.mass)[node].sum()) == pytest.approx(1000.0 * np.sqrt(3) * h * h / 3, rel=1e-9)


def test_nodes_move_rigidly_with_the_body(x64):
    prep = grain_in_water()
    model, parts, b = prep.built.model, prep.built.particles, prep.built.bodies
    b2 = rigid.drift(replace(b, V=b.V, omega=b.omega), 1e-7)
    moved = rigid.place_nodes(model, parts, b2)
    node = np.asarray(parts.rigid)
    x0, x1 = np.asarray(parts.x)[node], np.asarray(moved.x)[node]
    d0 = np.linalg.norm(x0[:, None] - x0[None], axis=-1)
    d1 = np.linalg.norm(x1[:, None] - x1[None], axis=-1)
    assert np.abs(d1 - d0).max() < 1e-18
    # v = V + omega x (x - X)
    arm = x1 - np.asarray(b2.X)[0]
    v = np.asarray(b2.V)[0] + float(b2.omega[0]) * np.stack([-arm[:, 1], arm[:, 0]], 1)
    np.testing.assert_allclose(np.asarray(moved.v)[node], v, rtol=1e-12, atol=1e-12)


def test_grain_in_water_conserves_momentum_and_energy(x64):
    """Fluid pairs with the nodes are equal and opposite: total momentum (water + grain) to round-off."""
    prep = grain_in_water()
    st, nb = prep.start()
    res = prep.run(st, nb)
    d = res.diagnostics
    p_scale = float(prep.built.bodies.mass[0]) * 50.0
    drift_p = np.max(np.hypot(d["px"] - d["px"][0], d["py"] - d["py"][0])) / p_scale
    e = d["kinetic"] + d["internal"]
    drift_e = np.max(np.abs(e - e[0])) / e[0]
    print(f"momentum drift {drift_p:.2e}, energy drift {drift_e:.2e}, steps {res.steps}")
    assert drift_p < 1e-12
    assert drift_e < 2e-4
    # the water slows the grain
    assert -50.0 < float(res.state.bodies.V[0, 1]) < -30.0


def test_energy_error_of_the_coupled_step_is_second_order(x64):
    errs = []
    for dt in (2e-9, 1e-9):
        text = periodic_box_toml(n=40, dx=2e-5, t_end=4e-8, extra=f"[time]\nt_end = 4e-8\ndt = {dt}\n")
        text = text.replace("[time]\nt_end = 4e-08\nchunk_steps = 50\nsnapshots = 0\n", "")
        text = text + GRAIN.format(size=1.6e-4, cx=4e-4, cy=4e-4, vx=0.0, vy=-50.0, omega=1e5)
        prep = prepare(parse_scene(text))
        st, nb = prep.start()
        res = prep.run(st, nb)
        d = res.diagnostics
        e = d["kinetic"] + d["internal"]
        errs.append(abs(e[-1] - e[0]) / e[0])
    print(f"energy error dt 2 ns {errs[0]:.3e}, 1 ns {errs[1]:.3e}, ratio {errs[0] / errs[1]:.2f}")
    assert errs[0] / errs[1] > 3.0


@pytest.mark.slow  # ~1 min; test_batch covers vmap over grain layouts
def test_vmap_over_two_grain_states_equals_two_runs(x64):
    prep = grain_in_water()
    model, mats = prep.built.model, prep.built.params
    members = [replace(prep.built.bodies, V=prep.built.bodies.V * s) for s in (1.0, 0.5)]
    singles = []
    for b in members:
        st, nb = prep.start(bodies=b)
        st, nb, _ = advance(model, mats, st, nb, 20, jnp.asarray(1.0))
        singles.append(st)
    parts = prep.built.particles
    placed = [rigid.place_nodes(model, parts, b) for b in members]
    nbrs = prep.runner.search.allocate_batch([p.x for p in placed])
    states = [integrate.init_state(model, mats, parts, jax.tree_util.tree_map(lambda a, i=i: a[i], nbrs), b)
              for i, b in enumerate(members)]
    batch = jax.tree_util.tree_map(lambda *a: jnp.stack(a), *states)
    out, out_nb, _ = jax.vmap(lambda s, nb: advance(model, mats, s, nb, 20, jnp.asarray(1.0)))(batch, nbrs)
    assert not bool(jnp.any(out_nb.did_buffer_overflow))
    for i, single in enumerate(singles):
        np.testing.assert_allclose(np.asarray(out.bodies.X[i]), np.asarray(single.bodies.X), rtol=0, atol=1e-15)
        np.testing.assert_allclose(np.asarray(out.bodies.V[i]), np.asarray(single.bodies.V), rtol=1e-10)
    assert abs(float(out.bodies.V[0, 0, 1] - out.bodies.V[1, 0, 1])) > 10.0


def test_grad_of_grain_position_matches_finite_differences(x64):
    """d(grain y after 30 steps in water)/d(initial grain speed), fixed dt, against central differences."""
    prep = grain_in_water()
    model, mats = prep.built.model, prep.built.params
    parts, b0 = prep.built.particles, prep.built.bodies
    _, nb0 = prep.start()
    model, mats = fixed_dt(model, mats, 2e-9)

    def final_y(speed):
        b = replace(b0, V=b0.V * 0.0 + jnp.asarray([0.0, -1.0]) * speed)
        st = integrate.init_state(model, mats, parts, nb0, b)
        st, _, _ = integrate.scan_steps(model, mats, st, nb0, 30, checkpoint=True)
        return st.bodies.X[0, 1]

    g = jax.jit(jax.grad(final_y))(50.0)
    eps = 1e-3
    y = jax.jit(final_y)  # one compile for both sides of the difference
    fd = (y(50.0 + eps) - y(50.0 - eps)) / (2 * eps)
    print(f"dy/dV autodiff {float(g):.10e}, central FD {float(fd):.10e}")
    assert np.isfinite(float(g)) and float(g) < 0.0
    assert abs(float(g) / float(fd) - 1.0) < 1e-6


def fixed_dt(model, params, dt):
    """(model, params) stepping at the fixed time step dt [s]."""
    import dataclasses

    return (dataclasses.replace(model, fixed_dt=True),
            replace(params, numerics=replace(params.numerics, dt=jnp.asarray(dt, params.numerics.dt.dtype))))


def test_run_file_has_the_body_ids(tmp_path, x64):
    import h5py

    from awj_jax.simulate import run_scene

    prep = grain_in_water(overrides=("time.snapshots=2",))
    scene = prep.scene
    out = tmp_path / "grain.h5"
    run_scene(scene, "", out, progress=False)
    with h5py.File(out, "r") as f:
        snaps = sorted(f["snapshots"].keys())
        body = f["snapshots"][snaps[-1]]["body"][...]
    assert (body >= 0).sum() == int(np.asarray(prep.built.particles.rigid).sum())
    assert (body == -1).sum() > 0
