"""A rigid circular indenter at normal incidence on a half-space target: fixed data (:class:`IndenterModel`),
state (:class:`IndenterState`), :func:`build`, energies and momentum.

Geometry (``plane_strain``, static): the target is the half x >= 0 of a problem symmetric about the axis
x = 0. Plane strain: a cylinder of radius R, of which the half on the target's side, M = rho_i pi R^2 / 2
[kg/m] per unit depth, moves with the half target; or axisymmetric, a sphere per radian, M = rho_i (4/3)
pi R^3 / (2 pi) [kg/rad]. The
indenter's centre is on the axis at height c, its one degree of freedom; it starts just touching the
surface, c = R (tip at the origin), moving down at u = -V. The target (:class:`~awj_jax.fem.target.TargetMesh`)
starts unstressed, at rest, at room temperature; lumped nodal masses M_a = sum_e sum_g rho0 w_g0 N_a,
element masses m_e = rho0 V_e0 (w_g0 the element's weights, :mod:`awj_jax.fem.element`). The material update
is the Taylor bar's (:mod:`awj_jax.fem.material`: Jaumann + Johnson-Cook return, mean-dilatation
Mie-Grueneisen pressure, bulk viscosity); no damage.

Balances (per unit depth or per radian): kinetic energy K = sum_a M_a |v_a|^2 / 2 + M u^2 / 2 (half-step
velocities), internal energy U = sum_e m_e e_e (elastic and plastic), z momentum P = sum_a M_a v_a,z + M u.
K + U = M V^2 / 2 up to the kinematic contact's dissipation (:mod:`awj_jax.fem.contact`) and the time
integration's error; P = -M V (exactly: the internal forces sum to zero in z and the contact impulses are
equal and opposite) until the waves reach the fixed boundaries.
"""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np

from awj_jax.fem import element
from awj_jax.fem import material as fem_material
from awj_jax.fem.target import TargetMesh
from awj_jax.materials import Material
from awj_jax.physics import strength
from awj_jax.pytree import pytree_dataclass, static_field
from awj_jax.schema import ConfigError

STEEL_DENSITY = 7850.0  # the indenter's density [kg/m^3]


@pytree_dataclass
class IndenterState:
    """State of target and indenter. Target as :class:`~awj_jax.fem.bar.BarState`: x, v (Nn, 2), S (E, 4, 4),
    eps_p, T (E, 4), e, p (E,). Indenter: c () centre height [m], u () velocity [m/s] (half step). Records
    along the run: tip_min () the lowest
    tip height c - R [m] and t_deepest () its time [s]; t_contact_end () the end of the last step with a
    node in contact [s]; n_contact () the nodes in contact in the last step. t, dt [s], steps."""

    x: jnp.ndarray
    v: jnp.ndarray
    S: jnp.ndarray
    eps_p: jnp.ndarray
    T: jnp.ndarray
    e: jnp.ndarray
    p: jnp.ndarray
    c: jnp.ndarray
    u: jnp.ndarray
    tip_min: jnp.ndarray
    t_deepest: jnp.ndarray
    t_contact_end: jnp.ndarray
    n_contact: jnp.ndarray
    t: jnp.ndarray
    dt: jnp.ndarray
    steps: jnp.ndarray


@pytree_dataclass
class IndenterModel:
    """Fixed data of one impact: the target's connectivity, boundaries, masses and material; the indenter."""

    elements: jnp.ndarray  # (E, 4)
    axis: jnp.ndarray  # (Nn,) bool, nodes on x = 0 (v_x = 0)
    fixed: jnp.ndarray  # (Nn,) bool, nodes held at rest (bottom and far side)
    surface: jnp.ndarray  # (Ns,) contact candidates: the surface nodes, axis first, the fixed far corner left out
    nodal_mass: jnp.ndarray  # (Nn,) [kg/m or kg/rad]
    element_mass: jnp.ndarray  # (E,)
    jc: strength.JohnsonCookParams
    rho0: float
    c0: float
    gamma0: float
    s1: float
    shear_modulus: float
    radius: float  # R [m]
    indenter_mass: float  # M [kg/m or kg/rad]
    cfl: float = static_field(default=0.5)
    plastic: bool = static_field(default=True)
    plane_strain: bool = static_field(default=False)
    plastic_rows: tuple = static_field(default=())  # buffers of the compacted return (awj_jax.fem.material)
    members_axis: None = static_field(default=None)  # no batch (the compacted return's vmap axis)


def indenter_mass(density: float, radius: float, plane_strain: bool) -> float:
    """The indenter's share of the modelled half, per unit of the target's measure.

    The target is the half x >= 0 of a problem symmetric about the axis. Plane strain: the half of the
    cylinder on that side, M = rho pi R^2 / 2 [kg/m] per unit depth, against the half target's masses per
    unit depth. Axisymmetric: the sphere per radian, M = rho (4/3) pi R^3 / (2 pi) [kg/rad], against the
    target's masses per radian."""
    if plane_strain:
        return density * np.pi * radius**2 / 2.0
    return density * (4.0 / 3.0) * np.pi * radius**3 / (2.0 * np.pi)


PLASTIC_ROWS_FRACTIONS = (16, 4)  # the compacted return's buffers: a sixteenth and a quarter of the Gauss points


PLASTIC_ROWS_MIN = 8192  # fewer Gauss points: one buffer, a quarter (two copies of the return to compile, not three)


def plastic_rows(points: int) -> tuple:
    """Buffer sizes of the compacted return for ``points`` Gauss points: a sixteenth and a quarter of them,
    each rounded up to 64 (more candidates than the larger: the return over all points); the quarter only
    below PLASTIC_ROWS_MIN points."""
    if points < PLASTIC_ROWS_MIN:
        return (64 * -(-points // (64 * PLASTIC_ROWS_FRACTIONS[-1])),)
    return tuple(sorted({64 * -(-points // (64 * f)) for f in PLASTIC_ROWS_FRACTIONS}))


def build(material: Material, radius: float, velocity: float, mesh: TargetMesh, *, plane_strain: bool,
          density: float = STEEL_DENSITY, cfl: float = 0.5, plastic: bool = True):
    """(IndenterModel, IndenterState) of an indenter of ``radius`` [m] and ``density`` [kg/m^3] hitting the
    target ``mesh`` of ``material`` at ``velocity`` [m/s] (>= 0, downward) (module docstring)."""
    fem_material.check_solid(material, "the finite-element target")
    if not velocity >= 0.0:
        raise ConfigError(f"velocity = {velocity} m/s must be >= 0 (downward)")
    if not (radius > 0.0 and density > 0.0):
        raise ConfigError(f"indenter radius {radius} m and density {density} kg/m^3 must be > 0")
    if not 0.0 < cfl <= 1.0:
        raise ConfigError(f"cfl = {cfl} must be in (0, 1]")
    x = jnp.asarray(mesh.nodes)
    elements = jnp.asarray(mesh.elements)
    rho0 = material.rho0
    nodal_mass, element_mass = element.lumped_masses(elements, x, rho0, plane_strain)
    m = material
    model = IndenterModel(elements=elements, axis=jnp.asarray(mesh.axis), fixed=jnp.asarray(mesh.fixed),
                          surface=jnp.asarray(mesh.surface[:-1]), nodal_mass=nodal_mass,
                          element_mass=element_mass, jc=fem_material.johnson_cook_params(m, x.dtype),
                          rho0=rho0, c0=m.c0, gamma0=m.gamma0, s1=m.s1, shear_modulus=m.shear_modulus,
                          radius=float(radius), indenter_mass=float(indenter_mass(density, radius, plane_strain)),
                          cfl=cfl, plastic=plastic, plane_strain=bool(plane_strain),
                          plastic_rows=plastic_rows(4 * elements.shape[0]))
    E = elements.shape[0]
    zero = jnp.zeros((), x.dtype)
    state = IndenterState(x=x, v=jnp.zeros_like(x), **fem_material.unstressed(E, m.t_room, x.dtype),
                          c=zero + radius, u=zero - velocity,
                          tip_min=zero, t_deepest=zero, t_contact_end=zero,
                          n_contact=jnp.zeros((), jnp.int32), t=zero, dt=zero, steps=jnp.zeros((), jnp.int32))
    return model, state


def kinetic_energy(model: IndenterModel, state: IndenterState):
    """K = sum_a M_a |v_a|^2 / 2 + M u^2 / 2 [J/m or J/rad] of the half-step velocities."""
    return 0.5 * jnp.sum(model.nodal_mass * jnp.sum(state.v**2, axis=-1)) + 0.5 * model.indenter_mass * state.u**2


def internal_energy(model: IndenterModel, state: IndenterState):
    """U = sum_e m_e e_e [J/m or J/rad]."""
    return jnp.sum(model.element_mass * state.e)


def momentum(model: IndenterModel, state: IndenterState):
    """z momentum P = sum_a M_a v_a,z + M u [kg m/s per m or per rad]."""
    return jnp.sum(model.nodal_mass * state.v[:, 1]) + model.indenter_mass * state.u
