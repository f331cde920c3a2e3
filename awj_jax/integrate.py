"""Leap-frog time integration (source paper s2.6) and time-step control.

Kick-drift-kick form of the leap-frog scheme: with rates a^n known at t^n,

  v^{n+1/2}   = v^n   + dt/2 a^n          (also rho, e)
  x^{n+1}     = x^n   + dt   v^{n+1/2}
  v*          = v^{n+1/2} + dt/2 a^n      (also rho, e: the source paper's "advance half
                                          a step at the start" so that they match x^{n+1})
  a^{n+1}     = rates(x^{n+1}, v*, rho*, e*)
  v^{n+1}     = v^{n+1/2} + dt/2 a^{n+1}  (also rho, e)

One rate evaluation per step, second order in dt (the energy test checks
the order). The next step size comes from

  dt = min( cfl h / max_i (c_i + |v_i|),  force_factor sqrt(h / max_i |a_i|),
            0.125 h^2 min_i rho_i / mu_i  [if viscous] )

and is carried in the state. All functions are pure and work under
``jax.vmap`` (leading batch axis) and ``jax.grad``.
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp

from awj_jax import inflow as inflow_lib
from awj_jax import time_loop
from awj_jax.physics import fluid
from awj_jax.physics import rigid as rigid_lib
from awj_jax.physics import solid as solid_lib
from awj_jax.pytree import replace
from awj_jax.safe_math import safe_norm
from awj_jax.state import SimState


def compute_rates(model, params, parts, idx):
    """Sum of all physical terms the model compiles. Returns (Rates, Particles)."""
    return fluid.rates(model, params, parts, idx)


def _rates_and_bodies(model, params, parts, idx, bodies):
    """Rates, particles and (with rigid bodies) the bodies' accelerations at one state.

    With ``model.node_acceleration`` the rigid nodes' moving-boundary term (g - a_w) takes a_w from the
    bodies' previous accelerations (lagged, explicit: an impulsive grain-grain contact then feeds back
    through the water into an added-mass blow-up, measured on paper-random; off by default);
    the nodes' dv is set to their new rigid-body acceleration (for the time-step criteria).
    """
    if not model.rigid:
        r, parts = compute_rates(model, params, parts, idx)
        return r, parts, None
    accel = rigid_lib.node_acceleration(parts, bodies) if model.node_acceleration else None
    r, parts = fluid.rates(model, params, parts, idx, accel)
    bodies = rigid_lib.accelerations(model, params, parts, bodies, r.force, jnp.sum(r.contact))
    dv = jnp.where(parts.rigid[:, None], rigid_lib.node_acceleration(parts, bodies), r.dv)
    return replace(r, dv=dv), parts, bodies


def stable_dt(model, params, parts, rates):
    """Time step [s]: the fixed one (``model.fixed_dt``), else the CFL, force and viscous criteria.

    The adaptive step is a choice of the integrator, not part of the physics: it carries no gradient
    (``lax.stop_gradient``), so a differentiated rollout replays the steps its forward pass took.
    """
    num = params.numerics
    if model.fixed_dt:
        return jnp.asarray(num.dt, dtype=parts.rho.dtype)
    moving = parts.moving | parts.rigid & parts.active if model.rigid else parts.moving
    parts, rates = jax.lax.stop_gradient((parts, rates))
    h = model.h
    speed = parts.c + safe_norm(parts.v)
    vmax = jnp.max(jnp.where(moving, speed, 0.0))
    amax = jnp.max(jnp.where(moving, safe_norm(rates.dv), 0.0))
    big = jnp.asarray(jnp.finfo(parts.rho.dtype).max / 4, parts.rho.dtype)
    cfl, force_factor = jax.lax.stop_gradient((num.cfl, num.force_factor))
    dt = jnp.where(vmax > 0.0, cfl * h / jnp.where(vmax > 0, vmax, 1.0), big)
    dt = jnp.minimum(dt, jnp.where(amax > 0.0, force_factor * jnp.sqrt(h / jnp.where(amax > 0, amax, 1.0)), big))
    if model.viscosity:
        mu = jax.lax.stop_gradient(params.materials.viscosity)[parts.mat]
        nu = jnp.where(moving & (mu > 0.0), mu / parts.rho, 0.0)
        numax = jnp.max(nu)
        dt = jnp.minimum(dt, jnp.where(numax > 0.0, 0.125 * h * h / jnp.where(numax > 0, numax, 1.0), big))
    return dt


def kick(parts, rates, half_dt):
    """Particles advanced by ``half_dt`` [s] with ``rates``: v += half_dt dv on kinematic particles, rho, e
    (and the deviatoric stress S, with solids) += half_dt (drho, de, dS) on moving ones (the leap-frog half kick)."""
    m = parts.moving
    k = parts.kinematic
    parts = replace(
        parts,
        v=jnp.where(k[:, None], parts.v + half_dt * rates.dv, parts.v),
        rho=jnp.where(m, parts.rho + half_dt * rates.drho, parts.rho),
        e=jnp.where(m, parts.e + half_dt * rates.de, parts.e),
    )
    if rates.dS is not None:
        sol = parts.solid
        parts = replace(parts, solid=replace(sol, S=jnp.where(m[:, None], sol.S + half_dt * rates.dS, sol.S)))
    return parts


def init_state(model, params, parts, nbrs, bodies=None) -> SimState:
    """State at t = 0 with rates and the first dt evaluated (``bodies``: RigidBodies of the grains)."""
    if model.rigid:
        parts = rigid_lib.place_nodes(model, parts, bodies)
    r, parts, bodies = _rates_and_bodies(model, params, parts, nbrs.idx, bodies)
    dtype = parts.rho.dtype
    inflow = None
    if model.inflow is not None:
        waiting = inflow_lib.initial_waiting(model, parts, bodies)
        r, bodies, force = inflow_lib.hold(model, waiting, parts, r, bodies)
        inflow = inflow_lib.initial_state(model, parts, bodies, waiting, force)
    return SimState(
        particles=parts,
        rates=r,
        time=jnp.zeros((), dtype),
        dt=stable_dt(model, params, parts, r),
        step=jnp.zeros((), jnp.int32),
        bodies=bodies,
        inflow=inflow,
    )


def step(model, params, state: SimState, nbrs):
    """Advance one leap-frog step. Returns (SimState, NeighborList).

    The step is :func:`drift`, the neighbour update at the drifted positions, then :func:`finish`;
    a batch calls the two halves itself so that it can take the rebuild decision for all members
    at once (``awj_jax.batch``).
    """
    half, bodies = drift(model, state)
    nbrs = model.search.update(half.x, nbrs, half.active)
    return finish(model, params, state, half, bodies, nbrs), nbrs


def drift(model, state: SimState):
    """First half of a step: half kick and drift. Returns (particles at the new positions, bodies).

    The particles carry v^{n+1/2} and x^{n+1}, and the outflow's new inactive flags; the bodies
    (None without grains) are kicked half a step and drifted, their nodes placed rigidly.
    """
    dt = state.dt
    parts = kick(state.particles, state.rates, 0.5 * dt)
    k = parts.kinematic
    x = jnp.where(k[:, None], parts.x + dt * parts.v, parts.x)
    if model.shifting:
        x = x + state.rates.shift
    x = model.domain.wrap(x)
    parts = _reflect(model, parts, x, k)
    x = parts.x
    bodies = None
    if model.rigid:
        # the grains: half kick and drift of the bodies, nodes placed rigidly
        bodies = rigid_lib.drift(rigid_lib.kick(state.bodies, 0.5 * dt), dt)
        x = rigid_lib.place_nodes(model, replace(parts, x=x), bodies).x
        k = k | parts.rigid
    # Outflow: a particle leaving the box along a non-periodic axis stops
    # interacting; it keeps its mass, and its slot, for the bookkeeping.
    active = parts.active & ~(k & model.domain.outside(x))
    return replace(parts, x=x, active=active), bodies


def _reflect(model, parts, x, kinematic):
    """Particles at the drifted positions ``x`` (N, 2), with those that crossed a symmetry plane reflected.

    A particle j beyond the plane x = 0 (mirror_x) or y = 0 (mirror_y) is where its ghost image would be,
    and its ghost is inside: swapping them (x_a -> -x_a, v_a -> -v_a, S_xy -> -S_xy; density, energy
    and the other stress components are even) leaves the mirrored system as it was and keeps the
    kinetic and internal energy. Without it the particle would leave the box (outflow), as the face
    particles of a Taylor bar did through the anvil plane. The old rates that the predictor of
    :func:`finish` applies to it for half a step are not mirrored (an O(dt) error of that one
    evaluation point; the closing kick uses the new rates).
    """
    v = parts.v
    flip = jnp.zeros(x.shape[0], bool)
    for axis, on in ((0, model.mirror_x), (1, model.mirror_y)):
        if on:
            crossed = kinematic & (x[:, axis] < 0.0)
            x = x.at[:, axis].set(jnp.where(crossed, -x[:, axis], x[:, axis]))
            v = v.at[:, axis].set(jnp.where(crossed, -v[:, axis], v[:, axis]))
            flip = flip ^ crossed
    parts = replace(parts, x=x, v=v)
    if model.solids and (model.mirror_x or model.mirror_y):
        S = parts.solid.S
        parts = replace(parts, solid=replace(parts.solid, S=S.at[:, 2].set(jnp.where(flip, -S[:, 2], S[:, 2]))))
    return parts


def finish(model, params, state: SimState, half, bodies, nbrs) -> SimState:
    """Second half of a step, given :func:`drift`'s output and the neighbour list at its positions.

    Rates at x^{n+1}, then the closing half kick (source paper s2.6). Returns the SimState at t + dt.
    """
    dt = state.dt
    materials = params.materials
    predicted_bodies = None
    # Source paper s2.6: advance rho, v, e (and S) half a step with the old rates so that they
    # are consistent with the new positions when the new rates are evaluated.
    predicted = kick(half, state.rates, 0.5 * dt)
    if model.rigid:
        predicted_bodies = rigid_lib.kick(bodies, 0.5 * dt)
        predicted = rigid_lib.place_nodes(model, predicted, predicted_bodies)
    if model.plasticity:
        predicted = solid_lib.cap_to_yield(model.kinds, materials, predicted)
    rates, predicted, new_bodies = _rates_and_bodies(model, params, predicted, nbrs.idx, predicted_bodies)
    if model.inflow is not None:  # the inlet band moves at the jet's velocity: the inlet takes up its forces
        rates, new_bodies, inlet_force = inflow_lib.hold(model, state.inflow.waiting, predicted, rates, new_bodies)
    if model.rigid:
        bodies = rigid_lib.kick(replace(bodies, A=new_bodies.A, alpha=new_bodies.alpha,
                                        contact=new_bodies.contact), 0.5 * dt)
    wall = half.boundary
    parts = kick(replace(half, rho=jnp.where(wall, predicted.rho, half.rho)), rates, 0.5 * dt)
    if model.rigid:
        parts = rigid_lib.place_nodes(model, parts, bodies)
    if model.summation_density:
        # density (hence p, c) is a function of the new positions only
        parts = replace(parts, rho=predicted.rho, p=predicted.p, c=predicted.c)
    else:
        p, c = materials.pressure_and_sound_speed(model.kinds, parts.mat, parts.rho, parts.e)
        parts = replace(parts, p=jnp.where(wall, predicted.p, p), c=c)
    if model.solids:
        parts = solid_lib.end_of_step(model, materials, parts, dt)
    inflow = state.inflow
    if model.inflow is not None:  # the band's impulse and work; the rows and grains due enter
        inflow = inflow_lib.account(model, params, inflow, inlet_force, dt)
        parts, rates, bodies, inflow = inflow_lib.feed(model, params, inflow, parts, rates, bodies, state.time + dt)
    return SimState(
        particles=parts,
        rates=rates,
        time=state.time + dt,
        dt=stable_dt(model, params, parts, rates),
        step=state.step + 1,
        bodies=bodies,
        inflow=inflow,
    )


def diagnostics(state: SimState):
    """Scalar diagnostics of a state (dict of () arrays).

    A function of the state alone (the time loop records it after every step): it reads which parts the
    state has (solid state, bodies, inlet books), which are None exactly when the Model compiles none of
    them; the step itself decides by the Model's switches.

    kinetic  sum 1/2 m |v|^2 over moving particles [J/m]
    internal sum m e over moving particles [J/m]
    px, py   total momentum of moving particles [kg m/s per m]
    p_max    maximum pressure over active particles [Pa]
    n_active number of active particles
    n_failed number of failed (eroded) particles (scenes with solids)
    mass_eroded   mass of failed particles still in the box [kg/m] (scenes with solids)
    mass_outflow  mass of particles that left the box [kg/m]
    with rigid bodies, kinetic and px, py include the bodies', and
    contact  contact potential energy [J/m]
    angular  total angular momentum of particles and bodies about the domain origin [kg m/s]

    Energy and momentum books (:func:`energy_books`): outflow_kinetic, outflow_internal [J/m] and
    outflow_px, outflow_py [kg/s] carried out of the box by the particles that left it, and with clamps
    clamp_fx, clamp_fy [N/m], the force the clamps exert to hold their particles.
    """
    p = state.particles
    m = jnp.where(p.moving, p.mass, 0.0)
    kinetic = 0.5 * jnp.sum(m * jnp.sum(p.v * p.v, axis=-1))
    px, py = jnp.sum(m * p.v[:, 0]), jnp.sum(m * p.v[:, 1])
    extra = {}
    if p.solid is not None:
        extra["n_failed"] = jnp.sum(p.solid.failed.astype(jnp.int32))
        extra["eps_p_max"] = jnp.max(jnp.where(p.active, p.solid.eps_p, 0.0))
        extra["mass_eroded"] = jnp.sum(jnp.where(p.active & p.solid.failed, p.mass, 0.0))
    if state.bodies is not None:
        b = state.bodies if state.inflow is None else inflow_lib.present_bodies(state.bodies, state.inflow)
        kinetic = kinetic + rigid_lib.kinetic_energy(b)
        pb = rigid_lib.momentum(b)
        px, py = px + pb[0], py + pb[1]
        extra["contact"] = b.contact
        extra["angular"] = rigid_lib.angular_momentum(b) + jnp.sum(m * (p.x[:, 0] * p.v[:, 1] - p.x[:, 1] * p.v[:, 0]))
    out = extra | energy_books(state) | {
        "time": state.time,
        "dt": state.dt,
        "kinetic": kinetic,
        "internal": jnp.sum(m * p.e),
        "px": px,
        "py": py,
        "p_max": jnp.max(jnp.where(p.active, p.p, -jnp.inf)),
        "n_active": jnp.sum(p.active.astype(jnp.int32)),
        "mass_outflow": jnp.sum(jnp.where(p.active, 0.0, p.mass)),
    }
    if state.inflow is not None:  # what left through slots that were fed again is in the recycled books
        f = state.inflow
        out = out | inflow_lib.books(f) | {"mass_outflow": out["mass_outflow"] + f.recycled_mass}
    return out


def energy_books(state: SimState) -> dict:
    """What crosses the system's boundary (dict of () arrays), so that the energy closes:

    E_box + E_out = E_0 (+ the integrator's error), with E_box = kinetic + internal (+ contact) over the box.

    outflow_kinetic   sum 1/2 m |v|^2 over particles that left the box [J/m]: an outflow particle is frozen
                      as it left (inactive: no kick, no drift), so its velocity and energy are those it carried
    outflow_internal  sum m e over them [J/m]
    outflow_px, _py   their momentum [kg/s per m]
    clamp_fx, _fy     the force the clamps exert on their particles to hold them, -sum m dv over clamped
                      particles [N/m] (with clamps); the clamps' impulse is its integral over time. Clamps are at
                      rest (a clamp block's velocity must be 0), so they do no work; fixed walls neither.
    Rigid grain nodes are left out (a grain's energy and momentum are its body's, counted in the box).
    With an inlet (awj_jax/inflow.py) what was fed is in ``inflow_*`` and the band's impulse and work in
    ``inlet_*`` (:func:`awj_jax.inflow.books`): E_box + E_out = E_0 + E_fed + W_inlet; the outflow sums add what
    the particles whose slots were fed again had carried out.
    """
    p = state.particles
    gone = ~p.active & ~p.wall
    if p.offset is not None:
        gone = gone & ~p.rigid
    m = jnp.where(gone, p.mass, 0.0)
    out = {"outflow_kinetic": 0.5 * jnp.sum(m * jnp.sum(p.v * p.v, axis=-1)), "outflow_internal": jnp.sum(m * p.e),
           "outflow_px": jnp.sum(m * p.v[:, 0]), "outflow_py": jnp.sum(m * p.v[:, 1])}
    if p.clamped is not None:
        mc = jnp.where(p.clamped & p.active, p.mass, 0.0)
        out["clamp_fx"] = -jnp.sum(mc * state.rates.dv[:, 0])
        out["clamp_fy"] = -jnp.sum(mc * state.rates.dv[:, 1])
    if state.inflow is not None:
        f = state.inflow
        out["outflow_kinetic"] = out["outflow_kinetic"] + f.recycled_kinetic
        out["outflow_internal"] = out["outflow_internal"] + f.recycled_internal
        out["outflow_px"] = out["outflow_px"] + f.recycled_momentum[0]
        out["outflow_py"] = out["outflow_py"] + f.recycled_momentum[1]
    return out


def scan_steps(model, params, state, nbrs, n_steps: int, t_end=None, checkpoint: bool = False):
    """``n_steps`` leap-frog steps in one ``lax.scan`` (:func:`awj_jax.time_loop.scan_steps`).

    Returns (state, nbrs, diags) where diags maps names to arrays (n_steps,) (:func:`diagnostics`).
    t_end: None, or no step starts at or beyond it and the last one ends on it.
    With ``checkpoint=True`` each step is rematerialised in the backward pass
    (memory O(n_steps * state) instead of O(n_steps * intermediates)).
    """
    return time_loop.scan_steps(functools.partial(step, model, params), diagnostics, state, nbrs, n_steps,
                                t_end=t_end, checkpoint=checkpoint)
