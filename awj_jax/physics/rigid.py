"""Rigid-body dynamics of the abrasive grains (source paper, section 2.3; docs/physics.md, rigid grains).

A grain is a rigid body made of SPH nodes. Every interaction a node takes
part in (SPH pressure and viscous pairs with the water, contact with the
target, other grains and walls) gives a node force F_k [N/m]; per body b

    F_b = sum_{k in b} F_k,        T_b = sum_{k in b} (x_k - X_b) x F_k     (segment sums)
    M_b dV_b/dt = F_b + M_b g,     I_b d omega_b/dt = T_b

and the nodes follow the body rigidly:

    x_k = X_b + R(theta_b) r_k,    v_k = V_b + omega_b e_z x (x_k - X_b)

with r_k the node's body-frame offset (``Particles.offset``). The leap-frog
is the particles' kick-drift-kick (integrate.py): half kick of V and omega,
drift of X and theta, half kick. In 2D the rotation is the scalar angle, so
the nodes keep their shape exactly, and with central pair forces the scheme
conserves linear and angular momentum to round-off.

M and I come from the polygon (abrasives.geometry), not from the nodes'
SPH masses: a node's SPH mass is the fluid's rho0 times its area, so that it
enters the water's pair sums like a boundary particle.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from awj_jax.pytree import replace
from awj_jax.state import RigidBodies


def rotation(theta):
    """R(theta) as (..., 2, 2)."""
    c, s = jnp.cos(theta), jnp.sin(theta)
    return jnp.stack([jnp.stack([c, -s], -1), jnp.stack([s, c], -1)], -2)


def node_arm(parts, bodies: RigidBodies):
    """(N, 2) world-frame arm x_k - X_b = R(theta_b) r_k of rigid nodes (0 elsewhere)."""
    b = jnp.maximum(parts.body, 0)
    th = bodies.theta[b]
    c, s = jnp.cos(th), jnp.sin(th)
    r = parts.offset
    arm = jnp.stack([c * r[:, 0] - s * r[:, 1], s * r[:, 0] + c * r[:, 1]], axis=-1)
    return jnp.where(parts.rigid[:, None], arm, 0.0)


def _cross_z(omega, arm):
    """omega e_z x arm, (N, 2)."""
    return jnp.stack([-omega * arm[:, 1], omega * arm[:, 0]], axis=-1)


def place_nodes(model, parts, bodies: RigidBodies):
    """Particles with rigid nodes at x_k = X_b + R(theta_b) r_k and v_k = V_b + omega_b x (x_k - X_b)."""
    rigid = parts.rigid
    b = jnp.maximum(parts.body, 0)
    arm = node_arm(parts, bodies)
    x = model.domain.wrap(bodies.X[b] + arm)
    v = bodies.V[b] + _cross_z(bodies.omega[b], arm)
    return replace(parts, x=jnp.where(rigid[:, None], x, parts.x), v=jnp.where(rigid[:, None], v, parts.v))


def node_acceleration(parts, bodies: RigidBodies):
    """(N, 2) acceleration of rigid nodes, A_b + alpha_b x arm - omega_b^2 arm (0 elsewhere)."""
    b = jnp.maximum(parts.body, 0)
    arm = node_arm(parts, bodies)
    om = bodies.omega[b]
    a = bodies.A[b] + _cross_z(bodies.alpha[b], arm) - (om * om)[:, None] * arm
    return jnp.where(parts.rigid[:, None], a, 0.0)


def accelerations(model, params, parts, bodies: RigidBodies, node_force, contact_energy) -> RigidBodies:
    """Bodies with A = F/M + g and alpha = T/I from the node forces (N, 2) [N/m] (segment sums)."""
    g = bodies.n
    use = parts.rigid & parts.active
    f = jnp.where(use[:, None], node_force, 0.0)
    seg = jnp.where(use, parts.body, g)  # non-nodes go to a dropped segment
    arm = node_arm(parts, bodies)
    force = jax.ops.segment_sum(f, seg, num_segments=g + 1)[:g]
    torque = jax.ops.segment_sum(arm[:, 0] * f[:, 1] - arm[:, 1] * f[:, 0], seg, num_segments=g + 1)[:g]
    A = force / bodies.mass[:, None]
    if model.has_gravity:
        A = A + params.numerics.gravity.astype(A.dtype)
    return replace(bodies, A=A, alpha=torque / bodies.inertia, contact=contact_energy)


def kick(bodies: RigidBodies, half_dt) -> RigidBodies:
    """V += half_dt A, omega += half_dt alpha."""
    return replace(bodies, V=bodies.V + half_dt * bodies.A, omega=bodies.omega + half_dt * bodies.alpha)


def drift(bodies: RigidBodies, dt) -> RigidBodies:
    """X += dt V, theta += dt omega."""
    return replace(bodies, X=bodies.X + dt * bodies.V, theta=bodies.theta + dt * bodies.omega)


def kinetic_energy(bodies: RigidBodies):
    """sum_b 1/2 M_b |V_b|^2 + 1/2 I_b omega_b^2 [J/m]."""
    return 0.5 * jnp.sum(bodies.mass * jnp.sum(bodies.V**2, axis=-1) + bodies.inertia * bodies.omega**2)


def momentum(bodies: RigidBodies):
    """(2,) sum_b M_b V_b [kg/s per m]."""
    return jnp.sum(bodies.mass[:, None] * bodies.V, axis=0)


def angular_momentum(bodies: RigidBodies):
    """() sum_b I_b omega_b + M_b X_b x V_b about the domain origin [kg m/s]."""
    X, V = bodies.X, bodies.V
    return jnp.sum(bodies.inertia * bodies.omega + bodies.mass * (X[:, 0] * V[:, 1] - X[:, 1] * V[:, 0]))


def make_bodies(X, V, theta, omega, mass, inertia) -> RigidBodies:
    """RigidBodies at rest accelerations (A = alpha = 0, no contact energy) from (G,)-shaped inputs."""
    X = jnp.asarray(X)
    dtype = X.dtype
    g = X.shape[0]
    return RigidBodies(X=X, V=jnp.asarray(V, dtype), theta=jnp.asarray(theta, dtype),
                       omega=jnp.asarray(omega, dtype), mass=jnp.asarray(mass, dtype),
                       inertia=jnp.asarray(inertia, dtype), A=jax.device_put(np.zeros((g, 2), dtype)),
                       alpha=jax.device_put(np.zeros((g,), dtype)), contact=jax.device_put(np.zeros((), dtype)))
