"""Static model description: the trace-time facts of a scene.

A :class:`Model` is hashable and is closed over (not traced) by the compiled
step, so a scene without viscosity or without walls compiles without those
terms. Numbers that one may want to differentiate or batch over (material
constants) live in the traced :class:`~awj_jax.materials.MaterialTable`.
"""

from __future__ import annotations

import dataclasses

from awj_jax.kernels import SUPPORT, get_kernel
from awj_jax.neighbors import Domain, NeighborSearch


@dataclasses.dataclass(frozen=True)
class Model:
    """Which physics a scene compiles, and the numerical constants.

    domain         static box
    kernel         'cubic' or 'wendland'
    h              smoothing length [m] (uniform)
    av_alpha/beta  Monaghan artificial viscosity coefficients
    av_balsara     Balsara (1995) limiter of the artificial viscosity (physics/fluid.py)
    viscosity      Newtonian viscous stress (Morris et al. 1997) on/off
    walls          the scene has fixed wall particles (Adami et al. 2012)
    gravity        body acceleration [m/s^2]
    cfl            Courant number: dt <= cfl h / max(c + |v|)
    force_factor   dt <= force_factor sqrt(h / max|a|)
    fixed_dt       use this dt [s] instead of the adaptive one (None: adaptive)
    skin           neighbour-list skin [m]
    capacity_multiplier  neighbour-list head-room
    dx             initial particle spacing [m]
    shifting       particle-shifting coefficient D (0: off), physics/shifting.py
    density_diffusion  delta of Molteni & Colagrossi's density diffusion (0: off)
    summation_density  rho_i = sum_j m_j W_ij instead of the continuity equation
    row_block      rows per block of the pair passes (0: all rows at once)
    parking        neighbour-list parking slots for inactive particles (N; 0: none)
    solids         some material has a deviatoric stress (compiles the stress terms)
    plasticity     some material is Johnson-Cook elasto-plastic (compiles the radial return)
    failure        some material has Johnson-Cook failure (compiles damage and erosion)
    artificial_stress  Monaghan's artificial-stress coefficient epsilon (0: off)
    artificial_stress_exponent  exponent n of f_ij = W(r)/W(dx)
    gradient_correction  linearly corrected velocity gradient for the stress rate
    axisymmetric   r-z geometry (x = r, y = z; axis at x = 0)
    mirror_x, mirror_y  symmetry (mirror) planes at x = 0 / y = 0 of the state coordinates
    interfaces     more than one material: compile the interface forms of the pair terms
    clamps         the scene has clamped particles
    rigid          the scene has rigid bodies (abrasive grains): compiles the body dynamics and the
                   node-fluid coupling
    contact        compile the contact force between bodies (seed eq. 30, physics/contact.py)
    contact_stiffness  contact pressure scale K [Pa]
    contact_exponent   exponent n of (W(r)/W(dx))^n in the contact potential
    contact_reach  support of the contact kernel over dx (0: the SPH kernel's, 2 h / dx, as the seed)
    n_nodes        number of rigid-node particles (static: the node passes run over their rows only)
    node_acceleration  the grains' acceleration enters their nodes' extrapolated pressure
    """

    domain: Domain
    kernel: str = "cubic"
    h: float = 1.0
    av_alpha: float = 1.0
    av_beta: float = 1.0
    av_balsara: bool = False
    viscosity: bool = False
    walls: bool = False
    gravity: tuple[float, float] = (0.0, 0.0)
    cfl: float = 0.3
    force_factor: float = 0.25
    fixed_dt: float | None = None
    skin: float = 0.0
    capacity_multiplier: float = 1.5
    dx: float = 1.0
    shifting: float = 0.0
    density_diffusion: float = 0.0
    summation_density: bool = False
    row_block: int = 0
    parking: int = 0
    solids: bool = False
    plasticity: bool = False
    failure: bool = False
    artificial_stress: float = 0.0
    artificial_stress_exponent: float = 4.0
    gradient_correction: bool = False
    axisymmetric: bool = False
    mirror_x: bool = False
    mirror_y: bool = False
    interfaces: bool = False
    clamps: bool = False
    rigid: bool = False
    contact: bool = False
    contact_stiffness: float = 0.0
    contact_exponent: float = 4.0
    contact_reach: float = 0.0
    n_nodes: int = 0
    node_acceleration: bool = False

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
    def artificial_viscosity(self) -> bool:
        return self.av_alpha != 0.0 or self.av_beta != 0.0

    @property
    def has_gravity(self) -> bool:
        return any(g != 0.0 for g in self.gravity)

    @property
    def search(self) -> NeighborSearch:
        return NeighborSearch(self.domain, self.cutoff, self.skin, self.capacity_multiplier, self.parking)
