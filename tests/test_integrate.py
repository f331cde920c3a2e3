"""Leap-frog integration and time-step control (awj_jax/integrate.py)."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import box, stirred
from scenes import one_block_toml

from awj_jax import integrate
from awj_jax.config import parse_scene
from awj_jax.pytree import replace
from awj_jax.simulate import prepare

G = (0.0, -2.0e4)  # m/s^2
V0 = (3.0, 5.0)  # m/s
DT = 1.0e-6  # s


def _free_particle():
    """One water particle alone in a large box under gravity, at a fixed step: nothing but g acts on it."""
    dx = 1.0e-4
    text = one_block_toml("water", (5.0e-3, 5.0e-3), (5.0e-3 + dx, 5.0e-3 + dx), role=None, velocity=V0,
                          lower=(0.0, 0.0), upper=(1.0e-2, 1.0e-2), dx=dx, precision="float64", t_end=1e-4,
                          time=f"dt = {DT!r}", numerics=f"gravity = [{G[0]!r}, {G[1]!r}]")
    return prepare(parse_scene(text))


def test_leap_frog_is_exact_for_constant_acceleration(x64):
    """x(t) = x0 + v0 t + g t^2 / 2 and v(t) = v0 + g t after n kick-drift-kick steps, to round-off."""
    prep = _free_particle()
    model, params = prep.built.model, prep.built.params
    state, nbrs = prep.start()
    assert state.particles.n == 1 and float(state.dt) == DT
    x0 = np.asarray(state.particles.x[0])
    np.testing.assert_array_equal(np.asarray(state.rates.dv[0]), G)
    n = 40
    state, nbrs, diags = jax.jit(lambda s, nb: integrate.scan_steps(model, params, s, nb, n))(state, nbrs)
    t = n * DT
    assert float(state.time) == pytest.approx(t, rel=1e-14) and int(state.step) == n
    g, v0 = np.asarray(G), np.asarray(V0)
    np.testing.assert_allclose(np.asarray(state.particles.v[0]), v0 + g * t, rtol=1e-13)
    np.testing.assert_allclose(np.asarray(state.particles.x[0]), x0 + v0 * t + 0.5 * g * t * t, rtol=1e-13)
    # the diagnostics of every step: the kinetic energy follows the trajectory
    m = float(state.particles.mass[0])
    ts = DT * np.arange(1, n + 1)
    speed2 = ((v0[None] + g[None] * ts[:, None]) ** 2).sum(1)
    np.testing.assert_allclose(np.asarray(diags["kinetic"]), 0.5 * m * speed2, rtol=1e-12)
    np.testing.assert_allclose(np.asarray(diags["time"]), ts, rtol=1e-13)


def test_stable_dt_is_the_smaller_of_the_cfl_and_force_limits(x64):
    scene, prep = box(n=12)
    model, params = prep.built.model, prep.built.params
    state, _ = prep.start(stirred(prep, amplitude=50.0))
    p, r = state.particles, state.rates
    h = model.h
    cfl = float(params.numerics.cfl) * h / float(jnp.max(p.c + jnp.linalg.norm(p.v, axis=1)))
    force = float(params.numerics.force_factor) * np.sqrt(h / float(jnp.max(jnp.linalg.norm(r.dv, axis=1))))
    assert float(integrate.stable_dt(model, params, p, r)) == pytest.approx(min(cfl, force), rel=1e-12)
    # a huge acceleration makes the force criterion the one that binds
    big = replace(r, dv=r.dv.at[3].set(jnp.asarray([1e15, 0.0])))
    expect = float(params.numerics.force_factor) * np.sqrt(h / 1e15)
    assert expect < cfl
    assert float(integrate.stable_dt(model, params, p, big)) == pytest.approx(expect, rel=1e-12)


def test_stable_dt_at_rest_with_no_sound_speed_is_finite_and_has_finite_gradients(x64):
    """v = 0, c = 0, dv = 0: no criterion applies, dt is a large finite number, not inf or NaN (0/0)."""
    scene, prep = box(n=12)
    model, params = prep.built.model, prep.built.params
    state, _ = prep.start()
    p = replace(state.particles, v=jnp.zeros_like(state.particles.v), c=jnp.zeros_like(state.particles.c))
    r = replace(state.rates, dv=jnp.zeros_like(state.rates.dv))
    dt = float(integrate.stable_dt(model, params, p, r))
    assert np.isfinite(dt) and dt > 1e100
    grad = jax.grad(lambda v: integrate.stable_dt(model, params, replace(p, v=v), r))(p.v)
    assert np.all(np.isfinite(np.asarray(grad)))


def test_fixed_dt_is_taken_as_given(x64):
    prep = _free_particle()
    state, _ = prep.start()
    assert prep.built.model.fixed_dt
    assert float(integrate.stable_dt(prep.built.model, prep.built.params, state.particles, state.rates)) == DT


def test_diagnostics_are_the_sums_they_name(x64):
    scene, prep = box(n=12)
    state, _ = prep.start(stirred(prep, amplitude=20.0))
    p = state.particles
    gone = np.zeros(p.n, bool)
    gone[[2, 9]] = True  # two particles that left the box
    state = replace(state, particles=replace(p, active=jnp.asarray(~gone)))
    d = {k: float(v) for k, v in integrate.diagnostics(state).items()}
    assert set(d) == {"time", "dt", "kinetic", "internal", "px", "py", "p_max", "n_active", "mass_outflow",
                      "outflow_kinetic", "outflow_internal", "outflow_px", "outflow_py"}
    m, v, e = np.asarray(p.mass), np.asarray(p.v), np.asarray(p.e)
    ke = 0.5 * m * (v * v).sum(1)
    assert d["kinetic"] == pytest.approx(ke[~gone].sum(), rel=1e-12)
    assert d["outflow_kinetic"] == pytest.approx(ke[gone].sum(), rel=1e-12)
    assert d["internal"] == pytest.approx((m * e)[~gone].sum(), rel=1e-12, abs=1e-300)
    assert d["px"] == pytest.approx((m * v[:, 0])[~gone].sum(), rel=1e-9, abs=1e-12 * np.abs(m * v[:, 0]).sum())
    assert d["outflow_py"] == pytest.approx((m * v[:, 1])[gone].sum(), rel=1e-12)
    assert d["mass_outflow"] == pytest.approx(m[gone].sum(), rel=1e-12)
    assert d["n_active"] == p.n - 2
    assert d["p_max"] == pytest.approx(float(np.asarray(p.p)[~gone].max()), rel=1e-12)


def test_scan_steps_is_the_steps_one_by_one(x64):
    scene, prep = box(n=12)
    model, params = prep.built.model, prep.built.params
    state, nbrs = prep.start(stirred(prep, amplitude=30.0))
    one = jax.jit(lambda s, nb: integrate.step(model, params, s, nb))
    s1, nb1 = state, nbrs
    for _ in range(3):
        s1, nb1 = one(s1, nb1)
    s3, _, diags = jax.jit(lambda s, nb: integrate.scan_steps(model, params, s, nb, 3))(state, nbrs)
    assert diags["kinetic"].shape == (3,)
    np.testing.assert_allclose(np.asarray(s3.particles.x), np.asarray(s1.particles.x), rtol=1e-14, atol=0)
    np.testing.assert_allclose(np.asarray(s3.particles.v), np.asarray(s1.particles.v), rtol=1e-12, atol=1e-12)
    assert float(s3.time) == pytest.approx(float(s1.time), rel=1e-14)
