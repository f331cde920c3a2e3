"""Simulation state as immutable pytrees.

Shapes: N particles (fluid, wall and padding together), 2 space dimensions.
Padding, eroded and outflow particles keep their slot with ``active=False``
so array shapes stay static under ``jit``/``vmap``/``scan``.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from awj_jax.pytree import pytree_dataclass, replace


@pytree_dataclass
class Particles:
    """Per-particle fields.

    x      (N, 2) position [m], relative to the domain's lower corner
    v      (N, 2) velocity [m/s]
    rho    (N,)   density [kg/m^3]
    e      (N,)   specific internal energy [J/kg]
    p      (N,)   pressure [Pa] (from the EOS; walls: extrapolated)
    c      (N,)   sound speed [m/s]
    mass   (N,)   mass per unit depth [kg/m]
    mat    (N,)   int32 material id (row of the scene's MaterialTable)
    active (N,)   bool: False for padding / eroded / outflow particles
    wall   (N,)   bool: fixed wall particles (not integrated)
    body   (N,)   int32 rigid body id, -1 for none
    pid    (N,)   int32 stable particle id (order may change by sorting)
    """

    x: jax.Array
    v: jax.Array
    rho: jax.Array
    e: jax.Array
    p: jax.Array
    c: jax.Array
    mass: jax.Array
    mat: jax.Array
    active: jax.Array
    wall: jax.Array
    body: jax.Array
    pid: jax.Array

    @property
    def n(self) -> int:
        return self.x.shape[-2]

    @property
    def moving(self) -> jax.Array:
        """(N,) bool: particles that are integrated (active and not wall)."""
        return self.active & ~self.wall

    def permute(self, order: jax.Array) -> Particles:
        """Reorder every field by ``order`` (N,) int."""
        return jax.tree_util.tree_map(lambda a: a[order], self)


@pytree_dataclass
class Rates:
    """Time derivatives at the current state: dv (N,2), drho (N,), de (N,).

    shift (N,2) [m] is the particle-shifting correction applied at the next
    drift, or None when the scene has no shifting.
    """

    dv: jax.Array
    drho: jax.Array
    de: jax.Array
    shift: jax.Array | None = None

    @classmethod
    def zeros_like(cls, p: Particles) -> Rates:
        return cls(dv=jnp.zeros_like(p.v), drho=jnp.zeros_like(p.rho), de=jnp.zeros_like(p.e))


@pytree_dataclass
class SimState:
    """Everything the stepper carries from one step to the next.

    particles  Particles
    rates      Rates at (time), reused by the first half-kick of the next step
    time       () simulated time [s]
    dt         () time step for the next step [s]
    step       () int32 step counter
    """

    particles: Particles
    rates: Rates
    time: jax.Array
    dt: jax.Array
    step: jax.Array

    def permute(self, order: jax.Array) -> SimState:
        rates = jax.tree_util.tree_map(lambda a: a[order], self.rates)
        return replace(self, particles=self.particles.permute(order), rates=rates)
