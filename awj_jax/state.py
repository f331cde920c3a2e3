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
class SolidState:
    """Per-particle fields of the strength model (present when the scene has solids).

    S         (N, 4) deviatoric stress (S_xx, S_yy, S_xy, S_zz) [Pa]; S_zz is the out-of-plane
              (plane strain) or hoop (axisymmetric) component; zero for fluids and failed particles
    eps_p     (N,)   equivalent plastic strain [-]
    eps_dot_p (N,)   plastic strain rate of the last step [1/s]
    T         (N,)   temperature [K] (room temperature plus adiabatic plastic heating)
    damage    (N,)   Johnson-Cook damage D [-]
    failed    (N,)   bool: D >= 1; the particle carries no deviatoric stress and no tension, but it still
              carries compression (it interacts with its pressure clipped at zero)
    """

    S: jax.Array
    eps_p: jax.Array
    eps_dot_p: jax.Array
    T: jax.Array
    damage: jax.Array
    failed: jax.Array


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
    offset (N, 2) or None: body-frame position of a rigid node relative to its body's centre of
                  mass [m] (0 for other particles); None in scenes without rigid bodies
    clamped (N,)  bool or None: clamped particles keep their position and velocity (a clamped
                  end of a solid) but evolve density, energy and stress
    solid  SolidState or None (scenes without solids)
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
    clamped: jax.Array | None = None
    solid: SolidState | None = None
    offset: jax.Array | None = None

    @property
    def n(self) -> int:
        return self.x.shape[-2]

    @property
    def rigid(self) -> jax.Array:
        """(N,) bool: nodes of a rigid body (moved with their body, not integrated one by one)."""
        return self.body >= 0

    @property
    def moving(self) -> jax.Array:
        """(N,) bool: particles whose density, energy (and stress) are integrated: active, not wall,
        not a rigid node."""
        m = self.active & ~self.wall
        return m if self.offset is None else m & ~self.rigid

    @property
    def boundary(self) -> jax.Array:
        """(N,) bool: wall particles and rigid nodes, whose pressure is extrapolated from the fluid."""
        return self.wall if self.offset is None else self.wall | self.rigid

    @property
    def kinematic(self) -> jax.Array:
        """(N,) bool: particles whose position and velocity are integrated (moving, not clamped)."""
        return self.moving if self.clamped is None else self.moving & ~self.clamped

    @property
    def interacting(self) -> jax.Array:
        """(N,) bool: particles that enter the SPH sums: the active ones (failed material included: it
        carries compression only, physics/fluid.py)."""
        return self.active

    def permute(self, order: jax.Array) -> Particles:
        """Reorder every field by ``order`` (N,) int."""
        return jax.tree_util.tree_map(lambda a: a[order], self)


@pytree_dataclass
class Rates:
    """Time derivatives at the current state: dv (N,2), drho (N,), de (N,).

    shift (N,2) [m] is the particle-shifting correction applied at the next
    drift, or None when the scene has no shifting.
    dS (N,4) [Pa/s] is the Jaumann rate of the deviatoric stress, or None
    without solids.
    force (N,2) [N/m] is the total force on each rigid node (SPH pairs with the
    fluid plus contact; zero on other particles), and contact (N,) [J/m] each
    row's half of its contact pair energies (sum: the contact energy), or None
    in scenes without rigid bodies. dv of a rigid node is its rigid-body
    acceleration.
    """

    dv: jax.Array
    drho: jax.Array
    de: jax.Array
    shift: jax.Array | None = None
    dS: jax.Array | None = None
    force: jax.Array | None = None
    contact: jax.Array | None = None

    @classmethod
    def zeros_like(cls, p: Particles) -> Rates:
        return cls(dv=jnp.zeros_like(p.v), drho=jnp.zeros_like(p.rho), de=jnp.zeros_like(p.e))


@pytree_dataclass
class RigidBodies:
    """G rigid bodies (abrasive grains) in 2D, with their accelerations at the current state.

    X         (G, 2) centre of mass [m], domain coordinates (relative to the domain's lower corner)
    V         (G, 2) velocity of the centre of mass [m/s]
    theta     (G,)   rotation of the body frame [rad], counter-clockwise
    omega     (G,)   angular velocity [rad/s]
    mass      (G,)   mass per unit depth [kg/m]
    inertia   (G,)   polar moment of inertia about the centre of mass, per unit depth [kg m]
    A         (G, 2) acceleration of the centre of mass at the current state [m/s^2]
    alpha     (G,)   angular acceleration at the current state [rad/s^2]
    contact   ()     contact potential energy at the current state [J/m] (source paper eq. 30)

    Node k of body b sits at x_k = X_b + R(theta_b) offset_k and moves with
    v_k = V_b + omega_b e_z x (x_k - X_b).
    """

    X: jax.Array
    V: jax.Array
    theta: jax.Array
    omega: jax.Array
    mass: jax.Array
    inertia: jax.Array
    A: jax.Array
    alpha: jax.Array
    contact: jax.Array

    @property
    def n(self) -> int:
        return self.X.shape[-2]


@pytree_dataclass
class InflowState:
    """What a jet inlet (awj_jax/inflow.py) carries from step to step; G rigid bodies.

    rows        () int32  jet rows fed through the inlet so far
    waiting     (G,) bool bodies of the grains stream still above the inlet (their nodes inactive)
    force       (2,) force the inlet band exerts on its particles at the current state [N/m]
    impulse     (2,) time integral of that force since t = 0 [N s/m] (trapezoidal, as the leap-frog kicks)
    work        ()   its work since t = 0 [J/m]
    mass        ()   mass fed through the inlet (particle masses: fluid and grain nodes) [kg/m]
    momentum    (2,) momentum fed (fluid and rigid grains) [kg/s per m]
    kinetic     ()   kinetic energy fed [J/m]
    internal    ()   internal energy fed [J/m]
    grains      ()   int32 grains fed
    grain_mass  ()   rigid-body mass of the grains fed [kg/m]
    recycled_mass, recycled_momentum (2,), recycled_kinetic, recycled_internal
                     what the particles that left the box carried out, summed when their slots were fed
                     again (the outflow books of slots in use again)
    missing     ()   int32 fluid particles that found no free slot (a reserve too small)
    missing_grains () int32 grain-steps a grain due waited for a free node slot (too few inflow.grain_slots)
    blocked_grains () int32 grains dropped at the inlet: when due, their circumscribed disc came within the
                     contact support of a grain already in the box (a grain slowed near the inlet); they are
                     never fed (not in ``grains`` or ``grain_mass``)
    node_pid0   ()   int32 particle id of the first node row of the stream's node slots
    """

    rows: jax.Array
    waiting: jax.Array
    force: jax.Array
    impulse: jax.Array
    work: jax.Array
    mass: jax.Array
    momentum: jax.Array
    kinetic: jax.Array
    internal: jax.Array
    grains: jax.Array
    grain_mass: jax.Array
    recycled_mass: jax.Array
    recycled_momentum: jax.Array
    recycled_kinetic: jax.Array
    recycled_internal: jax.Array
    missing: jax.Array
    missing_grains: jax.Array
    blocked_grains: jax.Array
    node_pid0: jax.Array


@pytree_dataclass
class SimState:
    """Everything the stepper carries from one step to the next.

    particles  Particles
    rates      Rates at (time), reused by the first half-kick of the next step
    time       () simulated time [s]
    dt         () time step for the next step [s]
    step       () int32 step counter
    bodies     RigidBodies or None (scenes without rigid grains)
    inflow     InflowState or None (scenes without an inlet)
    """

    particles: Particles
    rates: Rates
    time: jax.Array
    dt: jax.Array
    step: jax.Array
    bodies: RigidBodies | None = None
    inflow: InflowState | None = None

    def permute(self, order: jax.Array) -> SimState:
        rates = jax.tree_util.tree_map(lambda a: a[order], self.rates)
        return replace(self, particles=self.particles.permute(order), rates=rates)
