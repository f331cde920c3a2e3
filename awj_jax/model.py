"""Static model description: the trace-time facts of a scene.

A :class:`Model` is hashable and is closed over (not traced) by the compiled
step, so a scene without viscosity or without walls compiles without those
terms. It holds switches and the discretisation (h, dx, the neighbour search);
every number one may want to differentiate or batch over (material constants,
artificial viscosity and stress, contact, time-step factors, gravity, initial
velocities) lives in the traced :class:`~awj_jax.params.Params`.
"""

from __future__ import annotations

import dataclasses

import jax.numpy as jnp

from awj_jax.kernels import SUPPORT, get_kernel
from awj_jax.materials import EOS_KINDS, Material
from awj_jax.neighbours import Domain, NeighbourSearch


@dataclasses.dataclass(frozen=True)
class MaterialKinds:
    """What a scene's M materials compile, per table row (``Particles.mat`` order): static and hashable.

    eos      (M,) equation-of-state kind of each material (one of materials.EOS_KINDS)
    solid    (M,) bool: the material has a deviatoric stress
    plastic  (M,) bool: Johnson-Cook plasticity
    failing  (M,) bool: Johnson-Cook failure
    """

    eos: tuple[str, ...] = ()
    solid: tuple[bool, ...] = ()
    plastic: tuple[bool, ...] = ()
    failing: tuple[bool, ...] = ()

    @classmethod
    def of(cls, materials: tuple[Material, ...]) -> MaterialKinds:
        """The kinds of ``materials`` (config records, in ``Particles.mat`` order)."""
        return cls(eos=tuple(m.eos for m in materials), solid=tuple(m.is_solid for m in materials),
                   plastic=tuple(m.strength == "johnson-cook" for m in materials),
                   failing=tuple(m.failure == "johnson-cook" for m in materials))

    @property
    def count(self) -> int:
        """M, the number of materials."""
        return len(self.eos)

    @property
    def eos_kinds(self) -> tuple[str, ...]:
        """The EOS kinds that occur, in EOS_KINDS order (each compiles its own branch)."""
        return tuple(k for k in EOS_KINDS if k in self.eos)

    @property
    def eos_id(self) -> tuple[int, ...]:
        """(M,) index of each material's EOS kind in EOS_KINDS."""
        return tuple(EOS_KINDS.index(k) for k in self.eos)

    @property
    def has_solids(self) -> bool:
        return any(self.solid)

    @property
    def has_plasticity(self) -> bool:
        return any(self.plastic)

    @property
    def has_failure(self) -> bool:
        return any(self.failing)

    def is_solid(self, mat):
        """(N,) bool: particle material ``mat`` (N,) has a deviatoric stress."""
        return jnp.asarray(self.solid)[mat]


@dataclasses.dataclass(frozen=True)
class Inlet:
    """Static description of a jet inlet at the box's upper edge (awj_jax/inflow.py); state coordinates.

    block          the fed jet's ``[[blocks]]`` index: its velocity (0, -v_j) is Params.initial.block_velocity[block]
    material       table row of the jet's fluid
    x0             centre of the jet's first lattice column [m]
    columns        lattice columns across the jet
    y_row          centre of the jet's top lattice row at t = 0 [m]; a new row enters there each time the jet
                   has moved on by dx: row r (r = 0, 1, ...) at y_row - (v_j t - (r + 1) dx) once v_j t >= (r + 1) dx
    band           lower edge of the inlet band [m]: fluid of the jet above it moves at v_j exactly
    rows_per_step  most rows one step may feed (static: v_j dt <= cfl h)
    bodies         (first, end) ids of the rigid bodies of the grains stream (an empty range: no grains)
    vertices       reference polygon of the stream's grains, counter-clockwise about their centroid [m]
    radius         circumradius r_c of that polygon about its centroid [m]
    entry          a waiting grain enters (its nodes become active) once its centre is below y = entry [m]
                   (its circumscribed disc then lies dx/2 below the band: the band never squeezes a grain)
    clearance      fluid is not fed within this distance of a grain's surface [m] (abrasives.insert.CLEARANCE dx)
    sets           node slots of the stream: each holds the nodes of one grain in the box (a template grain's
                   body-frame offsets, rotated with its body); a slot whose nodes all left the box is used again
    set_rows       nodes per slot (particle ids pid0 + s set_rows ... of slot s, pid0 the slots' first id)
    node_areas     (set_rows,) area of each template node [m^2]: a node's mass is the fluid's rho0 times it
    grains_per_step  most grains that enter in one step (a layer's k)
    pitch          (s_x, s_y) the jet's particle spacing across its columns and along its rows [m]
                   (:func:`awj_jax.lattice.block_spacing`; dx where the jet is a whole number of dx);
                   (0, 0): Model.dx
    """

    block: int
    material: int
    x0: float
    columns: int
    y_row: float
    band: float
    rows_per_step: int = 1
    bodies: tuple[int, int] = (0, 0)
    vertices: tuple[tuple[float, float], ...] = ()
    radius: float = 0.0
    entry: float = 0.0
    clearance: float = 0.0
    sets: int = 0
    set_rows: int = 0
    node_areas: tuple[float, ...] = ()
    grains_per_step: int = 1
    pitch: tuple[float, float] = (0.0, 0.0)


@dataclasses.dataclass(frozen=True)
class Model:
    """Which physics a scene compiles, and its discretisation.

    domain         static box
    kernel         'cubic' or 'wendland'
    h              smoothing length [m] (uniform; static: with the skin it sets the neighbour cutoff)
    dx             initial particle spacing [m]
    artificial_viscosity  compile Monaghan's artificial viscosity (Params.numerics.av_alpha, av_beta)
    av_balsara     Balsara (1995) limiter of the artificial viscosity (physics/balsara.py)
    av_reconstruction  the artificial viscosity on velocities reconstructed to the pair midpoint
                   (physics/av_reconstruction.py)
    viscosity      Newtonian viscous stress (Morris et al. 1997) on/off
    walls          the scene has fixed wall particles (Adami et al. 2012)
    has_gravity    compile the body force (Params.numerics.gravity)
    fixed_dt       take Params.numerics.dt as the time step instead of the adaptive one
    skin           neighbour-list skin [m]
    capacity_multiplier  neighbour-list head-room
    shifting       compile particle shifting (coefficient Params.numerics.shifting), physics/shifting.py
    density_diffusion  compile Molteni & Colagrossi's density diffusion (Params.numerics.density_diffusion)
    density_diffusion_renormalised  density_diffusion with Antuono's renormalised gradients (density_diffusion_form)
    density_diffusion_noise  density_diffusion of the particle-scale residual only (density_diffusion_form = noise)
    summation_density  rho_i = sum_j m_j W_ij instead of the continuity equation
    row_block      rows per block of the pair passes (0: all rows at once)
    parking        neighbour-list parking slots for inactive particles (N; 0: none)
    kinds          :class:`MaterialKinds`: what each material compiles (EOS kind, strength, plasticity,
                   failure); the scene-level switches solids, plasticity, failure and interfaces follow from it
    damage_softening  smooth damage relaxation over a band of D (Params.numerics.damage_band; else the switch)
    artificial_stress  compile Monaghan's artificial stress (Params.numerics.artificial_stress, _exponent)
    gradient_correction  linearly corrected velocity gradient for the stress rate
    solid_force_correction  Bonet & Lok (1999) corrected kernel gradient in the solid-solid stress force (and
                   the velocity gradient) of one material; its moments come from a pre-pass
    axisymmetric   r-z geometry (x = r, y = z; axis at x = 0)
    mirror_x, mirror_y  mirror (symmetry) planes at x = 0 / y = 0 of the state coordinates (scene keys
                   domain.mirror_x, domain.mirror_y)
    anvil_y        the mirror_y plane is a one-sided anvil: the solid stress across it is tension-free
                   (physics/stress_force.py; scene key domain.anvil_y)
    clamps         the scene has clamped particles
    rigid          the scene has rigid bodies (abrasive grains): compiles the body dynamics and the
                   node-fluid coupling
    contact        compile the contact force between bodies (the source paper's eq. 30, physics/contact.py)
    contact_moduli material rows whose bulk modulus rho0 c0^2 bounds the contact stiffness when the scene
                   does not set it (K = 0.1 min(contact_grain_modulus, rho0 c0^2 of these rows), evaluated
                   from the traced table); () when the scene sets K (Params.numerics.contact_stiffness)
    contact_grain_modulus  smallest bulk modulus of the grain materials [Pa] (grains are rigid: not traced)
    contact_reach  support of the contact kernel over dx (0: the SPH kernel's, 2 h / dx, as the source paper)
    n_nodes        number of rigid-node particles (static: the node passes run over their rows only)
    node_acceleration  the grains' acceleration enters their nodes' extrapolated pressure
    inflow         :class:`Inlet` of a jet fed through the box's upper edge, or None (nothing is compiled for it)
    plastic_rows   row counts (ascending) of the compacted radial return (physics/solid.end_of_step): the
                   return runs over the rows at or near yield only, gathered into the smallest of these
                   buffers that holds them, and over all rows when none does (): always over all rows)
    members_axis   name of the ``vmap`` axis of a batch's members (awj_jax.batch), or None: the compacted
                   return then picks one buffer for the whole batch (the largest member count, a ``pmax``
                   over that axis), so its ``lax.switch`` stays a switch under ``vmap`` instead of a select
                   that runs every buffer and the full return
    """

    domain: Domain
    kernel: str = "cubic"
    h: float = 1.0
    dx: float = 1.0
    artificial_viscosity: bool = True
    av_balsara: bool = False
    av_reconstruction: bool = False
    viscosity: bool = False
    walls: bool = False
    has_gravity: bool = False
    fixed_dt: bool = False
    skin: float = 0.0
    capacity_multiplier: float = 1.5
    shifting: bool = False
    density_diffusion: bool = False
    density_diffusion_renormalised: bool = False
    density_diffusion_noise: bool = False
    summation_density: bool = False
    row_block: int = 0
    parking: int = 0
    kinds: MaterialKinds = MaterialKinds()
    damage_softening: bool = False
    artificial_stress: bool = False
    gradient_correction: bool = False
    solid_force_correction: bool = False
    axisymmetric: bool = False
    mirror_x: bool = False
    mirror_y: bool = False
    anvil_y: bool = False
    clamps: bool = False
    rigid: bool = False
    contact: bool = False
    contact_moduli: tuple[int, ...] = ()
    contact_grain_modulus: float = 0.0
    contact_reach: float = 0.0
    n_nodes: int = 0
    node_acceleration: bool = False
    inflow: Inlet | None = None
    plastic_rows: tuple[int, ...] = ()
    members_axis: str | None = None

    @property
    def solids(self) -> bool:
        """Some material has a deviatoric stress: compiles the stress terms."""
        return self.kinds.has_solids

    @property
    def plasticity(self) -> bool:
        """Some material is Johnson-Cook elasto-plastic: compiles the radial return."""
        return self.kinds.has_plasticity

    @property
    def failure(self) -> bool:
        """Some material has Johnson-Cook failure: compiles damage and erosion."""
        return self.kinds.has_failure

    @property
    def interfaces(self) -> bool:
        """More than one material: compiles the interface forms of the pair terms."""
        return self.kinds.count > 1

    @property
    def contact_h(self) -> float:
        """Smoothing length of the contact kernel [m]: the SPH h, or contact_reach dx / 2 if set."""
        return self.h if self.contact_reach <= 0.0 else 0.5 * self.contact_reach * self.dx

    @property
    def reflections(self) -> tuple[tuple[int, int], ...]:
        """Mirror images that act on the real particles: (sx, sy) sign pairs, -1 = mirrored axis."""
        out = []
        if self.mirror_x:
            out.append((-1, 1))
        if self.mirror_y:
            out.append((1, -1))
        if self.mirror_x and self.mirror_y:
            out.append((-1, -1))
        return tuple(out)

    @property
    def kernel_fn(self):
        return get_kernel(self.kernel)

    @property
    def cutoff(self) -> float:
        return SUPPORT * self.h

    @property
    def search(self) -> NeighbourSearch:
        return NeighbourSearch(self.domain, self.cutoff, self.skin, self.capacity_multiplier, self.parking)
