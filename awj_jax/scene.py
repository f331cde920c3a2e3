"""From a validated :class:`~awj_jax.config.Scene` to model, parameters and particles.

``build(scene)`` returns the static :class:`~awj_jax.model.Model`, the traced
:class:`~awj_jax.params.Params` (material table, numerical constants, initial
velocities) and the initial :class:`~awj_jax.state.Particles`;
:func:`initial_particles` remakes the particles from other Params (masses,
densities, temperatures and velocities follow the table and the velocities).

``build`` reads top-down: the blocks' particles on the lattice (:func:`block_rows`;
:mod:`awj_jax.lattice`, which warns for a block edge off it), the grains placed in
them and the fluid they displace, and the inlet's spare slots
(:mod:`awj_jax.scene_grains`), each appended to one :class:`~awj_jax.particle_rows.ParticleRows`
record; then the model, the parameters and the particles. Positions inside the state
are relative to the domain's lower corner.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np

from awj_jax import precision
from awj_jax.config import Scene
from awj_jax.kernels import SUPPORT
from awj_jax.lattice import block_points, block_spacing, check_lattice
from awj_jax.material_table import MaterialTable
from awj_jax.materials import resolve
from awj_jax.model import Inlet, MaterialKinds, Model
from awj_jax.neighbours import Domain
from awj_jax.params import InitialParams, NumericParams, Params
from awj_jax.particle_rows import ParticleRows
from awj_jax.physics.rigid import make_bodies
from awj_jax.pytree import replace
from awj_jax.scene_grains import build_inlet, fed_jet, insert_grains, jet_of
from awj_jax.schema import ConfigError
from awj_jax.state import Particles, RigidBodies, SolidState


@dataclasses.dataclass(frozen=True)
class Built:
    """What a scene builds into: static model, traced parameters, initial particles and bodies.

    area   (N,) numpy: each particle's area (plane strain, m^2 per unit depth) or r dA (axisymmetric,
           m^3 per radian); mass = rho0 area, so the masses follow the table (:func:`initial_particles`)
    block  (N,) numpy int: the ``[[blocks]]`` index a particle comes from, -1 for grain nodes
    group  (G,) numpy int: the ``[[grains]]`` group of each rigid body
    """

    model: Model
    params: Params
    particles: Particles
    origin: tuple[float, float]
    bodies: RigidBodies | None = None
    area: np.ndarray | None = None
    block: np.ndarray | None = None
    group: np.ndarray | None = None

    @property
    def materials(self) -> MaterialTable:
        return self.params.materials


def dtype_of(scene: Scene):
    """Array dtype of a scene. A float64 scene needs JAX's x64 mode on already (it is never switched here):
    a one-line ConfigError otherwise (:mod:`awj_jax.precision`)."""
    precision.require(scene.discretisation.precision)
    return jnp.float64 if scene.discretisation.precision == "float64" else jnp.float32


CPU_ROW_BLOCK = 4096  # rows per block: keeps a block's (B, K) pair arrays in cache


def resolve_row_block(requested: int) -> int:
    """-1 means: block rows on CPU (cache-bound), one block on accelerators."""
    if requested >= 0:
        return requested
    return CPU_ROW_BLOCK if jax.default_backend() == "cpu" else 0


def build_model(scene: Scene, has_walls: bool, n_particles: int = 0, kinds: MaterialKinds | None = None,
                has_clamps: bool = False, contact: bool = False, contact_moduli: tuple[int, ...] = (),
                contact_grain_modulus: float = 0.0, n_nodes: int = 0, inlet: Inlet | None = None,
                n_plastic: int = 0) -> Model:
    """The static half of ``scene``: which terms compile, and the discretisation."""
    kinds = MaterialKinds() if kinds is None else kinds
    n = scene.numerics
    h = scene.h
    size = scene.domain.size
    domain = Domain(box=(float(size[0]), float(size[1])),
                    periodic=(scene.domain.periodic_x, scene.domain.periodic_y))
    diffusion = n.density_diffusion > 0.0 and n.density != "summation"
    return Model(
        domain=domain,
        kernel=scene.discretisation.kernel,
        h=float(h),
        dx=float(scene.discretisation.dx),
        artificial_viscosity=n.av_alpha != 0.0 or n.av_beta != 0.0,
        av_balsara=n.av_switch == "balsara",
        av_reconstruction=n.av_switch == "reconstruction",
        viscosity=n.viscosity,
        walls=has_walls,
        has_gravity=any(g != 0.0 for g in n.gravity),
        fixed_dt=scene.time.dt is not None,
        skin=float(n.skin_factor * SUPPORT * h),
        capacity_multiplier=n.capacity_multiplier,
        shifting=n.shifting > 0.0,
        density_diffusion=diffusion,
        density_diffusion_renormalised=diffusion and n.density_diffusion_form == "antuono",
        density_diffusion_noise=diffusion and n.density_diffusion_form == "noise",
        summation_density=n.density == "summation",
        row_block=resolve_row_block(n.row_block),
        parking=int(n_particles),
        kinds=kinds,
        damage_softening=kinds.has_failure and n.damage_band > 0.0,
        artificial_stress=n.artificial_stress > 0.0,
        gradient_correction=n.gradient_correction,
        solid_force_correction=n.solid_force_correction,
        axisymmetric=scene.domain.geometry == "axisymmetric",
        mirror_x=scene.domain.mirror_planes[0],
        mirror_y=scene.domain.mirror_y,
        anvil_y=scene.domain.anvil_y,
        clamps=has_clamps,
        rigid=bool(scene.grains),
        contact=contact,
        contact_moduli=tuple(int(k) for k in contact_moduli),
        contact_grain_modulus=float(contact_grain_modulus),
        contact_reach=float(n.contact_reach),
        n_nodes=int(n_nodes),
        node_acceleration=bool(n.node_acceleration),
        inflow=inlet,
        plastic_rows=plastic_rows(n_plastic),
    )


PLASTIC_ROWS_MIN = 512  # below this many plastic particles the radial return runs over all rows
PLASTIC_ROWS_FRACTIONS = (8, 2)  # the compacted return's buffers: an eighth and a half of the plastic particles


def plastic_rows(n_plastic: int) -> tuple[int, ...]:
    """Buffer sizes of the compacted radial return for a scene with ``n_plastic`` Johnson-Cook particles: an
    eighth and a half of them (each rounded up to 64), or () (no compaction) for fewer than PLASTIC_ROWS_MIN.
    A cut has a few percent of its target at yield at a time before the impact spreads, and 20-35 % after it
    (the ``cutting`` scene: 0-830 of its 2430 target particles); a Taylor bar at impact has all of it and runs
    the full return then."""
    if n_plastic < PLASTIC_ROWS_MIN:
        return ()
    return tuple(64 * -(-n_plastic // (f * 64)) for f in PLASTIC_ROWS_FRACTIONS)


def build_params(scene: Scene, table: MaterialTable, contact_stiffness: float = 0.0) -> Params:
    """The traced half of ``scene``: its material table, numerical constants and initial velocities."""
    n, t = scene.numerics, scene.time
    dtype = table.rho0.dtype

    def f(v):
        return jax.device_put(np.asarray(v, dtype=np.dtype(dtype)))  # cast and copied: no one-operation program

    numerics = NumericParams(
        av_alpha=f(n.av_alpha), av_beta=f(n.av_beta), artificial_stress=f(n.artificial_stress),
        artificial_stress_exponent=f(n.artificial_stress_exponent), contact_stiffness=f(contact_stiffness),
        contact_exponent=f(n.contact_exponent), cfl=f(t.cfl), force_factor=f(t.force_factor),
        dt=f(t.dt if t.dt is not None else 0.0), gravity=f(np.asarray(n.gravity, float)), shifting=f(n.shifting),
        density_diffusion=f(n.density_diffusion), damage_band=f(n.damage_band))
    names = [b.name for b in scene.blocks]
    grain_block = []
    grain_velocity = []
    for g in scene.grains:
        follows = g.velocity is None and bool(g.jet)
        grain_block.append(names.index(g.jet) if follows else -1)
        grain_velocity.append(g.velocity if g.velocity is not None else
                              (jet_of(scene, g).velocity if g.jet else (0.0, 0.0)))
    initial = InitialParams(
        block_velocity=f(np.asarray([b.velocity for b in scene.blocks], float).reshape(-1, 2)),
        grain_velocity=f(np.asarray(grain_velocity, float).reshape(-1, 2)),
        block_names=tuple(names), grain_block=tuple(grain_block))
    return Params(materials=table, numerics=numerics, initial=initial)


def material_names(scene: Scene) -> list[str]:
    """The scene's material names in the order of ``Particles.mat`` (first use by a block)."""
    names = []
    for b in scene.blocks:
        if b.material not in names:
            names.append(b.material)
    if not names:  # grains only: their material is the table's one entry
        names.append(scene.grains[0].material)
    return names


def build(scene: Scene, layouts=None) -> Built:
    """Model, parameters and initial particles (and grains) of ``scene``.

    layouts: optional {grains group index: Layout} for random groups whose layout was drawn
    elsewhere (a batch draws its members' layouts in one vmapped call); default: each group
    draws its own from its seed.
    """
    check_lattice(scene)
    names = material_names(scene)
    mats = resolve(names, scene.materials)
    dx = scene.discretisation.dx
    rows = block_rows(scene, names, mats)
    _check_duplicates(rows.x, dx)
    kinds = MaterialKinds.of(mats)
    _check_scene_physics(scene, kinds)
    dtype = dtype_of(scene)  # the scene's own errors before the x64 mode's
    table = MaterialTable.build(mats, dtype)
    fed = fed_jet(scene)

    grains = None
    if scene.grains:
        is_fluid = ~rows.wall & ~np.asarray([m.is_solid for m in mats], bool)[rows.mat]
        grains = insert_grains(scene, rows.x, is_fluid, layouts, fed)
        fluid_mat = next((names.index(b.material) for b in scene.blocks if b.role == "fluid"), 0)
        nodes = ParticleRows.filled(grains.x, mat=fluid_mat, body=grains.body, offset=grains.offset,
                                    active=grains.active)  # grains above the inlet wait with inactive nodes
        rows = ParticleRows.concat([rows.take(grains.keep), nodes])
    inlet = spare = None
    if fed is not None:  # spare slots for the water fed
        inlet, spare = build_inlet(scene, fed, names, grains)
        slots = ParticleRows.filled(np.repeat([[inlet.x0, inlet.y_row]], spare, axis=0), mat=inlet.material,
                                    active=False)
        rows = ParticleRows.concat([rows, slots])
    n = rows.n
    x, mat, body = rows.x, rows.mat, rows.body
    contact, moduli, grain_modulus, stiffness = _contact_settings(scene, mats, rows.wall, mat, body)
    model = build_model(scene, has_walls=bool(rows.wall.any()), n_particles=n, kinds=kinds,
                        has_clamps=bool(rows.clamp.any()), contact=contact, contact_moduli=moduli,
                        contact_grain_modulus=grain_modulus, n_nodes=int((body >= 0).sum()), inlet=inlet,
                        n_plastic=int(np.asarray(kinds.plastic, bool)[mat].sum()))
    params = build_params(scene, table, stiffness)

    def f(a):
        return jax.device_put(np.asarray(a, dtype=np.dtype(dtype)))  # cast and copied: no one-operation program

    # Areas: per unit depth (plane strain) or per radian (axisymmetric: r dA); the masses are rho0 area.
    area = rows.area.copy()  # a block particle's s_x s_y (lattice.block_spacing)
    if model.axisymmetric:
        area = area * x[:, 0]
    if grains is not None:
        area[body >= 0] = grains.area  # a node's SPH mass: the fluid's rho0 times its share of the grain
    if inlet is not None:
        area[n - spare:] = 0.0  # spare slots are massless until fed
    zeros = f(np.zeros(n))
    solid = None
    if kinds.has_solids:
        solid = SolidState(S=f(np.zeros((n, 4))), eps_p=zeros, eps_dot_p=zeros, T=zeros, damage=zeros,
                           failed=jax.device_put(np.zeros(n, dtype=bool)))
    template = Particles(
        x=f(x), v=f(np.zeros((n, 2))), rho=zeros, e=zeros, p=zeros, c=zeros, mass=zeros,
        mat=jax.device_put(np.asarray(mat, np.int32)), active=jax.device_put(rows.active),
        wall=jax.device_put(rows.wall), body=jax.device_put(np.asarray(body, np.int32)),
        pid=jax.device_put(np.arange(n, dtype=np.int32)),
        clamped=jax.device_put(rows.clamp) if rows.clamp.any() else None, solid=solid,
        offset=f(rows.offset) if grains is not None else None)
    bodies = group = None
    if grains is not None:
        g = len(grains.centres)
        bodies = make_bodies(f(grains.centres), f(np.zeros((g, 2))), f(grains.theta), f(grains.omega),
                             f(grains.mass), f(grains.inertia))
        group = grains.group
    built = Built(model=model, params=params, particles=template,
                  origin=(float(scene.domain.lower[0]), float(scene.domain.lower[1])), bodies=bodies,
                  area=area, block=rows.block, group=group)
    parts, bodies = _initial_compiled(built, params)
    return dataclasses.replace(built, particles=parts, bodies=bodies)


def _initial_compiled(built: Built, params: Params):
    """:func:`initial_particles` as one compiled program (run eagerly, each of its operations compiled one)."""

    def start(particles, bodies, area, block, group, params):
        return initial_particles(dataclasses.replace(built, particles=particles, bodies=bodies, area=area,
                                                     block=block, group=group), params)

    return jax.jit(start)(built.particles, built.bodies, built.area, built.block, built.group, params)


def block_rows(scene: Scene, names, mats) -> ParticleRows:
    """The particles of every ``[[blocks]]`` entry on the lattice, in block order (state coordinates).

    names, mats: the table's material names (:func:`material_names`) and their resolved materials."""
    dx = scene.discretisation.dx
    lower = np.asarray(scene.domain.lower)
    parts = []
    for i, b in enumerate(scene.blocks):
        pts = block_points(scene, b)
        if len(pts) == 0:
            raise ConfigError(f"blocks[{i}] ({b.name or b.material}) holds no particle at dx = {dx} m")
        m = names.index(b.material)
        _check_role(i, b, mats[m])
        sx, sy = block_spacing(b, dx)
        parts.append(ParticleRows.filled(pts - lower, mat=m, wall=b.role == "wall", clamp=b.role == "clamp",
                                         block=i, area=sx * sy))
    return ParticleRows.concat(parts)


def initial_particles(built: Built, params: Params):
    """(Particles, RigidBodies or None) at t = 0 for ``params``: traceable and differentiable.

    From the table: rho = rho0, mass = rho0 area (``built.area``), T = t_room (solids). From the initial
    velocities: a block's particles move with ``params.initial.block_velocity`` of their block (walls and
    clamps have none), a grain body with its group's velocity (:meth:`InitialParams.group_velocity`);
    its nodes take their rigid-body velocity at the first rate evaluation. Positions, ids and the grain
    geometry (masses and inertia of the rigid grains) are the scene's.
    """
    tmpl, table = built.particles, params.materials
    mat = tmpl.mat
    rho0 = table.rho0[mat]
    block = jnp.asarray(built.block, jnp.int32)
    vb = params.initial.block_velocity
    still = tmpl.wall if tmpl.clamped is None else tmpl.wall | tmpl.clamped
    v = jnp.where(((block >= 0) & ~still)[:, None], vb[jnp.maximum(block, 0)] if vb.shape[0] else 0.0, 0.0)
    parts = replace(tmpl, rho=rho0, mass=rho0 * jnp.asarray(built.area, rho0.dtype), v=v.astype(rho0.dtype))
    if tmpl.solid is not None:
        parts = replace(parts, solid=replace(tmpl.solid, T=table.t_room[mat]))
    bodies = built.bodies
    if bodies is not None:
        bodies = replace(bodies, V=params.initial.group_velocity()[jnp.asarray(built.group, jnp.int32)])
    return parts, bodies


def _contact_settings(scene, mats, wall, mat, body):
    """(compile the contact force?, table rows bounding K, grains' smallest bulk modulus [Pa], K [Pa]).

    Contact is compiled when a grain can touch a solid, a wall or another grain. Without a scene value,
    K = 0.1 x the smallest bulk modulus rho0 c0^2 of the grains and the solids they can touch; the solids'
    moduli are then taken from the traced table at run time (physics/contact.py), so K follows them.
    """
    if not scene.grains:
        return False, (), 0.0, 0.0
    solid_ids = [k for k, m in enumerate(mats) if m.is_solid]
    others = bool(wall.any() or np.isin(mat[body < 0], solid_ids).any())
    n_grains = int(body.max()) + 1 if (body >= 0).any() else 0
    contact = others or n_grains > 1
    grain_modulus = min(m.rho0 * m.c0**2 for m in resolve([g.material for g in scene.grains], scene.materials))
    moduli = [mats[k].rho0 * mats[k].c0**2 for k in solid_ids]
    derived = 0.1 * min([grain_modulus] + moduli)
    if scene.numerics.contact_stiffness is not None:
        return contact, (), grain_modulus, float(scene.numerics.contact_stiffness)
    return contact, tuple(solid_ids), grain_modulus, derived


def _check_role(i, block, material):
    label = f"blocks[{i}] ({block.name or block.material})"
    if block.role == "fluid" and material.is_solid:
        raise ConfigError(f"{label}: role = 'fluid' but material {material.name!r} has strength = "
                          f"{material.strength!r}; use role = 'solid'")
    if block.role in ("solid", "clamp") and not material.is_solid:
        raise ConfigError(f"{label}: role = {block.role!r} needs a material with strength; "
                          f"{material.name!r} has strength = 'none'")


def _check_duplicates(x, dx):
    keys = np.round(x / dx * 2.0).astype(np.int64)
    uniq = np.unique(keys, axis=0)
    if len(uniq) != len(keys):
        raise ConfigError(f"blocks overlap: {len(keys) - len(uniq)} lattice sites are claimed by two blocks")


def _check_scene_physics(scene, kinds):
    n = scene.numerics
    axi = scene.domain.geometry == "axisymmetric"
    if axi and n.viscosity:
        raise ConfigError("numerics.viscosity = true is not available for geometry = 'axisymmetric'")
    if axi and n.density == "summation":
        raise ConfigError("numerics.density = 'summation' is not available for geometry = 'axisymmetric'")
    if any(scene.domain.mirror_planes) and n.density == "summation":
        raise ConfigError("numerics.density = 'summation' is not available with mirror planes")
    if kinds.has_solids and n.shifting > 0.0:
        raise ConfigError(f"numerics.shifting = {n.shifting} is for enclosed fluid flows; it must be 0 in "
                          "scenes with solids (it would move material points relative to their stress)")
    if scene.grains and n.contact_reach > 2.0 * scene.discretisation.h_factor + 1e-12:
        raise ConfigError(f"numerics.contact_reach = {n.contact_reach} must be <= 2 h / dx = "
                          f"{2.0 * scene.discretisation.h_factor} (the neighbour search reaches 2 h)")
    if kinds.has_solids and n.density == "summation":
        raise ConfigError("numerics.density = 'summation' is not available in scenes with solids")
