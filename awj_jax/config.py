"""Scene description: TOML schema, defaults and validation.

A scene file is TOML with SI units. Every key is checked: unknown keys are
rejected with a did-you-mean, numbers are range-checked, NaN/inf rejected;
the error names the dotted field, the value and the allowed range.

    [domain]          box and periodicity
    [discretisation]  particle spacing, smoothing length, kernel, precision
    [time]            end time, Courant number, snapshot count
    [numerics]        artificial viscosity, viscosity, gravity, neighbour list
    [[blocks]]        rectangles of particles (fluid or fixed wall)
    [[grains]]        rigid abrasive grains: shape, layout in a jet block or explicit
    [[materials]]     optional scene-local materials (see materials.py)
    [case]            free numbers used by validation cases

Built-in scenes live in ``awj_jax/scenes/*.toml``; ``load_scene`` accepts a
built-in name or a path, and ``--set key.sub=value`` overrides.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
import warnings
from importlib import resources
from pathlib import Path
from typing import Literal

from awj_jax.materials import Material
from awj_jax.output_policy import SAFE_NAME  # the one safe-name rule of every output
from awj_jax.scene_checks import TOTAL_LAGRANGIAN, check_inflow, check_total_lagrangian
from awj_jax.scene_keys import renamed_keys, renamed_override
from awj_jax.schema import ConfigError, apply_overrides, check_bom, dumps_toml, load, spec, to_dict


@dataclasses.dataclass(frozen=True)
class DomainSpec:
    """Simulation box. Particles leaving it along a non-periodic axis become
    inactive (outflow)."""

    lower: tuple[float, float] = spec(doc="lower-left corner", units="m")
    upper: tuple[float, float] = spec(doc="upper-right corner", units="m")
    periodic_x: bool = spec(False, doc="periodic along x")
    periodic_y: bool = spec(False, doc="periodic along y")
    geometry: Literal["plane-strain", "axisymmetric"] = spec(
        "plane-strain", doc="2D plane strain, or axisymmetric r-z (x = r, y = z, axis at x = lower[0] = 0)")
    mirror_x: bool | None = spec(None, doc="mirror (symmetry) plane at x = lower[0]; default: on for "
                                 "axisymmetric (the axis), off otherwise (was symmetry_x)")
    mirror_y: bool = spec(False, doc="mirror (symmetry) plane at y = lower[1], e.g. a frictionless rigid "
                          "anvil (was symmetry_y)")
    anvil_y: bool = spec(False, doc="the mirror_y plane is a one-sided anvil: across it a solid carries its "
                         "stress less the tensile principal part (it pushes, never pulls), and no artificial "
                         "stress; off: a true symmetry plane that holds tension")

    def validate(self):
        for axis in range(2):
            if not self.upper[axis] > self.lower[axis]:
                raise ConfigError(
                    f"upper[{axis}] = {self.upper[axis]} must be > lower[{axis}] = {self.lower[axis]}")
        if self.geometry == "axisymmetric":
            if self.lower[0] != 0.0:
                raise ConfigError(f"domain.lower[0] = {self.lower[0]} must be 0 for geometry = 'axisymmetric' "
                                  "(x is the radius; the axis is at x = 0)")
            if self.mirror_x is False:
                raise ConfigError("domain.mirror_x = false is not allowed for geometry = 'axisymmetric': "
                                  "the axis is a mirror plane")
            if self.periodic_x:
                raise ConfigError("domain.periodic_x = true is not allowed for geometry = 'axisymmetric'")
        if self.mirror_planes[0] and self.periodic_x:
            raise ConfigError("domain.mirror_x and domain.periodic_x exclude each other")
        if self.mirror_y and self.periodic_y:
            raise ConfigError("domain.mirror_y and domain.periodic_y exclude each other")
        if self.anvil_y and not self.mirror_y:
            raise ConfigError("domain.anvil_y = true needs domain.mirror_y = true (the anvil is that plane)")

    @property
    def mirror_planes(self) -> tuple[bool, bool]:
        """(plane x = lower[0] on, plane y = lower[1] on): mirror_x resolved (None: on for axisymmetric)."""
        return (self.geometry == "axisymmetric" if self.mirror_x is None else bool(self.mirror_x), self.mirror_y)

    @property
    def size(self) -> tuple[float, float]:
        return (self.upper[0] - self.lower[0], self.upper[1] - self.lower[1])


@dataclasses.dataclass(frozen=True)
class Discretisation:
    dx: float = spec(doc="initial particle spacing", units="m", min=0.0, min_exclusive=True)
    h_factor: float = spec(1.3, doc="smoothing length / particle spacing", min=0.8, max=3.0)
    kernel: Literal["cubic", "wendland"] = spec("cubic", doc="SPH kernel")
    precision: Literal["float32", "float64"] = spec(
        "float32", doc="floating-point precision (float64 needs JAX's x64 mode: awj switches it on, Python code "
        "uses awj_jax.precision.float64())")


@dataclasses.dataclass(frozen=True)
class TimeSpec:
    t_end: float = spec(doc="end time", units="s", min=0.0, min_exclusive=True)
    cfl: float = spec(0.3, doc="Courant number", min=0.0, max=1.0, min_exclusive=True)
    force_factor: float = spec(0.25, doc="force criterion factor", min=0.0, max=1.0, min_exclusive=True)
    dt: float | None = spec(None, doc="fixed time step (default: adaptive)", units="s",
                            min=0.0, min_exclusive=True)
    max_steps: int | None = spec(None, doc="stop after this many steps", min=1)
    chunk_steps: int = spec(200, doc="steps per compiled chunk (checks, progress)", min=1,
                            max=1_000_000)
    snapshots: int = spec(10, doc="number of snapshots written over the run", min=0,
                          max=100_000)
    checkpoint_chunks: int = spec(0, doc="checkpoint the full state every k chunks for `awj run --resume` "
                                  "(0: at every chunk that writes a snapshot)", min=0)


# The total-Lagrangian defaults, written once: the scene's numerics.tl_* and awj_jax.total_lagrangian's DEFAULT_*
TL_GRADIENT_ORDER = 2  # gradient weights (quadratic least squares)
TL_HOURGLASS = 0.0  # alpha of the hourglass control (off; measured effect: validation/oscillating_plate.py)
TL_VISCOSITY = 0.0  # artificial pair viscosity coefficient (off: the plate needs none to stay stable)


@dataclasses.dataclass(frozen=True)
class Numerics:
    av_alpha: float = spec(1.0, doc="artificial viscosity alpha", min=0.0, max=10.0)
    av_beta: float = spec(1.0, doc="artificial viscosity beta", min=0.0, max=10.0)
    av_switch: Literal["none", "balsara", "reconstruction"] = spec(
        "none", doc="limiter of the artificial viscosity: none; Balsara (1995), which scales it by "
        "|div v| / (|div v| + |curl v|) so that shearing (plastic) flow is not damped as if it were a shock; "
        "or reconstruction, which applies it to the velocities extrapolated to each pair's midpoint with "
        "their limited gradients, so that it vanishes in a linear (smooth) flow")
    viscosity: bool = spec(False, doc="physical (Newtonian) viscosity, Morris et al. 1997")
    gravity: tuple[float, float] = spec((0.0, 0.0), doc="body acceleration", units="m/s^2")
    skin_factor: float = spec(0.15, doc="neighbour skin / kernel support", min=0.0, max=2.0)
    capacity_multiplier: float = spec(1.25, doc="neighbour list head-room", min=1.0, max=10.0)
    shifting: float = spec(0.0, doc="particle shifting coefficient D (Lind 2012; 0: off; "
                           "enclosed/periodic flows only)", min=0.0, max=2.0)
    density_diffusion: float = spec(0.0, doc="delta-SPH density diffusion coefficient "
                                    "(Molteni & Colagrossi 2009; 0: off, 0.1 typical)", min=0.0, max=1.0)
    density_diffusion_form: Literal["molteni", "antuono", "noise"] = spec(
        "molteni", doc="the diffused difference: molteni, 2 (rho_j - rho_i) x_ji / r^2, which a linear density "
        "field leaves nonzero at a free surface (it smooths a bending plate's strain); or antuono (Antuono et "
        "al. 2010), less the renormalised density gradients of both particles, zero for any linear field (one "
        "more pass over the pairs); or noise, Molteni's difference of the residual of the density about its "
        "linear-exact kernel smoothing, which diffuses the particle-scale checkerboard and barely touches a "
        "smooth field such as a crater's elastic strain (one more pass over the pairs)")
    density: Literal["continuity", "summation"] = spec(
        "continuity", doc="density from the continuity equation, or by kernel summation "
        "(enclosed/periodic flows; summation is wrong at free surfaces)")
    row_block: int = spec(-1, doc="rows per block of the pair passes (-1: auto = 4096 on CPU, all rows on "
                          "GPU/TPU; 0: all rows)", min=-1)
    sort_every_chunks: int = spec(4, doc="reorder particles by cell every k chunks (0: never)",
                                  min=0)
    artificial_stress: float = spec(0.3, doc="Monaghan (2000) artificial-stress coefficient epsilon for solids "
                                    "(tensile instability; 0: off)", min=0.0, max=2.0)
    artificial_stress_exponent: float = spec(4.0, doc="exponent n of (W(r)/W(dx))^n in the artificial stress",
                                             min=1.0, max=12.0)
    damage_band: float = spec(0.0, doc="smooth damage relaxation: deviatoric stress and tension fall to the "
                              "failed state over D in [1 - band, 1] (continuum-damage softening, for fitting the "
                              "damage constants; 0: the plain switch at D = 1)", min=0.0, max=1.0)
    gradient_correction: bool = spec(False, doc="linearly corrected velocity gradient in the solid stress rate "
                                     "(Randles & Libersky 1996)")
    solid_force_correction: bool = spec(
        False, doc="corrected kernel gradient L_i grad_i W_ij (Bonet & Lok 1999) in the stress force between "
        "solid particles of one material, and in their velocity gradient (implies gradient_correction there)")
    contact_stiffness: float | None = spec(None, doc="contact pressure scale K of the contact potential between "
                                           "bodies (source paper eq. 30; default: 0.1 x the smallest bulk modulus "
                                           "rho0 c0^2 of the grains and the solids they can touch)", units="Pa",
                                           min=0.0, min_exclusive=True)
    contact_exponent: float = spec(4.0, doc="exponent n of (W(r)/W(dx))^n in the contact potential", min=1.0,
                                   max=12.0)
    node_acceleration: bool = spec(
        False, doc="include the grains' (previous-step) acceleration a_w in the pressure extrapolated to their "
        "nodes (Adami 2012 moving walls). Off: lagged a_w is unstable when grains collide in water")
    contact_reach: float = spec(1.5, doc="support of the contact kernel over dx (the source paper's is the SPH "
                                "kernel's, 2 h / dx; 1.5 keeps the contact local: see physics/contact.py; at 1.0 the "
                                "kernel is zero at one spacing, W(dx) = 0, and the contact force is undefined)",
                                min=1.0, min_exclusive=True, max=4.0)
    solid_formulation: Literal["updated-lagrangian", "total-lagrangian"] = spec(
        "updated-lagrangian", doc="SPH formulation of the solids: updated-Lagrangian (kernels at the current "
        "positions, Jaumann stress rate) or total-Lagrangian (kernels and neighbours in the reference "
        "configuration, hyperelastic; elastic solids only, see awj_jax/total_lagrangian/)")
    tl_gradient_order: Literal[1, 2] = spec(
        TL_GRADIENT_ORDER, doc="total-Lagrangian gradient weights: 1 = linear correction (exact for linear "
        "fields), 2 = quadratic least squares (exact for quadratic fields: bending at a free surface; needs "
        "h_factor >= 1.2)")
    tl_hourglass: float = spec(TL_HOURGLASS, doc="total-Lagrangian hourglass control coefficient alpha "
                               "(Ganzenmueller 2015; 0 = off; not conservative)", min=0.0)
    tl_viscosity: float = spec(TL_VISCOSITY, doc="total-Lagrangian artificial pair viscosity coefficient (0 = off)",
                               min=0.0)
    max_outflow_fraction: float = spec(0.95, doc="stop the run with a report when more than this fraction of the "
                                       "movable particles has left the box (1: never)", min=0.0, max=1.0,
                                       min_exclusive=True)
    max_energy_growth: float = spec(0.5, doc="stop the run with a report when the total energy (in the box plus "
                                    "carried out) exceeds its initial value by more than this fraction",
                                    min=0.0, min_exclusive=True)


@dataclasses.dataclass(frozen=True)
class Block:
    """A region filled with particles on the scene lattice (spacing dx,
    cell-centred on the domain's lower corner): a rectangle (lower, upper) or
    an annulus (center, inner_radius, outer_radius; inner 0 gives a disc).

    role: fluid (a material without strength), solid (a material with
    strength), wall (fixed Adami boundary), clamp (solid particles held in
    place: position and velocity fixed, stress evolving)."""

    material: str = spec(doc="material name")
    lower: tuple[float, float] | None = spec(None, doc="lower-left corner (rectangle)", units="m")
    upper: tuple[float, float] | None = spec(None, doc="upper-right corner (rectangle)", units="m")
    role: Literal["fluid", "solid", "wall", "clamp"] = spec("fluid", doc="fluid/solid: integrated; wall: fixed "
                                                            "boundary; clamp: fixed solid")
    shape: Literal["rectangle", "annulus"] = spec("rectangle", doc="block shape")
    center: tuple[float, float] | None = spec(None, doc="centre (annulus)", units="m")
    inner_radius: float = spec(0.0, doc="inner radius (annulus)", units="m", min=0.0)
    outer_radius: float | None = spec(None, doc="outer radius (annulus)", units="m", min=0.0, min_exclusive=True)
    velocity: tuple[float, float] = spec((0.0, 0.0), doc="initial velocity", units="m/s")
    name: str = spec("", doc="label")

    def validate(self):
        if self.shape == "rectangle":
            if self.lower is None or self.upper is None:
                raise ConfigError("a rectangle block needs lower and upper")
            for axis in range(2):
                if not self.upper[axis] > self.lower[axis]:
                    raise ConfigError(
                        f"upper[{axis}] = {self.upper[axis]} must be > lower[{axis}] = {self.lower[axis]}")
        else:
            if self.center is None or self.outer_radius is None:
                raise ConfigError("an annulus block needs center and outer_radius")
            if not self.outer_radius > self.inner_radius:
                raise ConfigError(f"outer_radius = {self.outer_radius} must be > inner_radius = "
                                  f"{self.inner_radius}")
            if self.lower is not None or self.upper is not None:
                raise ConfigError("an annulus block takes center and radii, not lower/upper")
        if self.role in ("wall", "clamp") and any(v != 0.0 for v in self.velocity):
            raise ConfigError(f"velocity = {list(self.velocity)} must be zero for role = {self.role!r}")

    @property
    def bounds(self) -> tuple[tuple[float, float], tuple[float, float]]:
        """Bounding box (lower, upper) [m]."""
        if self.shape == "rectangle":
            return self.lower, self.upper
        c, r = self.center, self.outer_radius
        return (c[0] - r, c[1] - r), (c[0] + r, c[1] + r)


@dataclasses.dataclass(frozen=True)
class Grains:
    """A group of rigid abrasive grains (source paper, sections 2.3 and 3).

    Shape: an equilateral triangle of height ``size``, a square of side ``size``, or a convex
    polygon of ``vertices`` (counter-clockwise; it is moved so its centroid is at the origin).
    Placement: a layout (random, single-row, double-row, uniform) inside the rectangle of the
    fluid block named ``jet`` (x across the jet, y along it from its lower edge), or ``explicit``
    ``centres`` (scene coordinates) and ``angles``. The grains take the place of the fluid
    particles they cover."""

    material: str = spec("garnet", doc="grain material (its density rho0 sets the mass)")
    shape: Literal["triangle", "square", "polygon"] = spec("triangle", doc="grain shape")
    size: float | None = spec(None, doc="triangle height h or square side a", units="m", min=0.0,
                              min_exclusive=True)
    vertices: tuple[tuple[float, float], ...] = spec((), doc="polygon vertices, counter-clockwise", units="m")
    layout: Literal["explicit", "random", "single-row", "double-row", "uniform"] = spec(
        "explicit", doc="how the grains are placed")
    jet: str = spec("", doc="name of the fluid block the layout fills (its velocity is the grains' default)")
    concentration: float | None = spec(None, doc="area concentration phi_m of grains in the jet", min=0.0,
                                       max=1.0, min_exclusive=True, max_exclusive=True)
    count: int | None = spec(None, doc="number of grains (instead of concentration)", min=1)
    layers: int | None = spec(None, doc="layers along the jet (random, uniform)", min=1)
    per_layer: int | None = spec(None, doc="grains per layer (random, uniform)", min=1)
    sampler: Literal["uniform-configuration", "sequential"] = spec(
        "uniform-configuration",
        doc="random layout: exact uniform configuration, or the source paper's sequential draws")
    orientation: Literal["symmetric", "full", "fixed"] | None = spec(
        None, doc="orientation: uniform over the grain's period, over 2 pi, or theta0 (default: symmetric "
        "for random, fixed otherwise)")
    theta0: float = spec(0.0, doc="angle of every grain for orientation = 'fixed'", units="rad")
    seed: int = spec(0, doc="PRNG seed of the layout", min=0, max=2 ** 32 - 1)  # 32-bit PRNG seeds
    centres: tuple[tuple[float, float], ...] = spec((), doc="explicit centroids (scene coordinates)", units="m")
    angles: tuple[float, ...] = spec((), doc="explicit rotations of the reference polygon", units="rad")
    velocity: tuple[float, float] | None = spec(None, doc="initial velocity (default: the jet block's, or 0)",
                                                units="m/s")
    omega: float = spec(0.0, doc="initial angular velocity", units="rad/s")
    name: str = spec("", doc="label")

    def validate(self):
        if self.shape == "polygon":
            if len(self.vertices) < 3:
                raise ConfigError(f"shape = 'polygon' needs at least 3 vertices, got {len(self.vertices)}")
            if self.size is not None:
                raise ConfigError("shape = 'polygon' takes vertices, not size")
        else:
            if self.size is None:
                raise ConfigError(f"shape = {self.shape!r} needs size (the triangle height h or the square side a)")
            if self.vertices:
                raise ConfigError(f"vertices apply to shape = 'polygon', not {self.shape!r}")
        if self.layout == "explicit":
            if not self.centres:
                raise ConfigError("layout = 'explicit' needs centres (and angles)")
            if len(self.angles) != len(self.centres):
                raise ConfigError(f"{len(self.centres)} centres but {len(self.angles)} angles: give one angle "
                                  "per grain")
            for k in ("concentration", "count", "layers", "per_layer"):
                if getattr(self, k) is not None:
                    raise ConfigError(f"{k} applies to the layouts, not to layout = 'explicit'")
        else:
            if not self.jet:
                raise ConfigError(f"layout = {self.layout!r} needs jet = the name of the fluid block to fill")
            if self.centres or self.angles:
                raise ConfigError(f"centres and angles apply to layout = 'explicit', not {self.layout!r}")

    @property
    def label(self) -> str:
        return self.name or f"{self.layout} {self.shape} grains"


@dataclasses.dataclass(frozen=True)
class InflowSpec:
    """A jet inlet at the domain's upper edge (awj_jax/inflow.py): the fluid block named ``jet`` is fed
    through it for the whole run, row after row of its lattice at its velocity (0, -v_j), and a grains group
    laid out in that jet (layout = 'random') keeps arriving at its concentration, layer after layer.

    The top ``band_rows`` lattice rows of the jet are the inlet band: their particles move at v_j exactly
    (their acceleration is taken up by the inlet, whose force, impulse and work are in the diagnostics), and
    are released into the box as they leave it. New particles come from ``reserve`` spare slots and from the
    slots of fluid particles that have left the box."""

    jet: str = spec(doc="name of the rectangular fluid block fed through the inlet (it must reach the domain's "
                    "upper edge and move along -y)")
    band_rows: int | None = spec(None, doc="lattice rows of the inlet band (default: the kernel support, "
                                 "ceil(2 h / dx))", min=1, max=1000)
    reserve: int | None = spec(None, doc="spare particle slots for the water fed (default: twice the jet's columns "
                               "times the box height in dx); a run that runs short stops with a report",
                               min=0, max=100_000_000)
    grain_slots: int | None = spec(None, doc="grains of the fed jet that may be in the box at once (each holds a "
                                   "slot of grain nodes; default: twice the layers along the box's height and width)",
                                   min=1, max=100_000)

    def rows(self, discretisation) -> int:
        """The band's row count (the default: the kernel support 2 h over dx, rounded up)."""
        if self.band_rows is not None:
            return int(self.band_rows)
        return int(math.ceil(2.0 * discretisation.h_factor - 1e-9))


@dataclasses.dataclass(frozen=True)
class Scene:
    name: str = spec(doc="scene name")
    domain: DomainSpec = spec(doc="simulation box")
    discretisation: Discretisation = spec(doc="spacing and kernel")
    time: TimeSpec = spec(doc="time control")
    blocks: tuple[Block, ...] = spec((), doc="particle blocks")
    grains: tuple[Grains, ...] = spec((), doc="rigid abrasive grains")
    inflow: InflowSpec | None = spec(None, doc="a jet inlet feeding water and grains for the whole run")
    numerics: Numerics = spec(default_factory=Numerics, doc="numerical options")
    materials: tuple[Material, ...] = spec((), doc="scene-local materials")
    case: dict[str, float] = spec(default_factory=dict, doc="parameters of a validation case")
    description: str = spec("", doc="one-line description")

    def validate(self):
        if not SAFE_NAME.fullmatch(self.name) or self.name in (".", ".."):
            raise ConfigError(f"name = {self.name!r} is not a safe file name: use 1 to 100 letters, digits, '-', "
                              "'_' or '.', starting with a letter or digit (it names the output runs/<name>.h5)")
        if not self.blocks and not self.grains:
            raise ConfigError("blocks: at least one block (or one group of grains) is required")
        names = [b.name for b in self.blocks]
        for i, g in enumerate(self.grains):
            if g.jet and g.jet not in names:
                raise ConfigError(f"grains[{i}].jet = {g.jet!r} names no block; block names: "
                                  f"{', '.join(repr(n) for n in names if n) or 'none'}")
            if g.jet:
                jet = self.blocks[names.index(g.jet)]
                if jet.shape != "rectangle" or jet.role != "fluid":
                    raise ConfigError(f"grains[{i}].jet = {g.jet!r} must name a rectangular fluid block")
        if self.grains and (self.domain.geometry == "axisymmetric" or any(self.domain.mirror_planes)):
            raise ConfigError("grains need geometry = 'plane-strain' without mirror planes (a grain's mirror "
                              "image would be a body of its own)")
        if self.numerics.solid_formulation == TOTAL_LAGRANGIAN:
            check_total_lagrangian(self)
        if self.grains and self.numerics.density == "summation":
            raise ConfigError("numerics.density = 'summation' is not available with grains")
        lo, hi = self.domain.lower, self.domain.upper
        for i, b in enumerate(self.blocks):
            blo, bhi = b.bounds
            for axis in range(2):
                if blo[axis] < lo[axis] - 1e-12 or bhi[axis] > hi[axis] + 1e-12:
                    raise ConfigError(
                        f"blocks[{i}] ({b.name or b.material}) extends outside the domain "
                        f"along axis {axis}: [{blo[axis]}, {bhi[axis]}] not within "
                        f"[{lo[axis]}, {hi[axis]}]")
        for i, a in enumerate(self.blocks):
            for k in range(i + 1, len(self.blocks)):
                b = self.blocks[k]
                if a.shape != "rectangle" or b.shape != "rectangle":
                    continue  # annuli: overlapping particles are caught when the scene is built
                if all(min(a.upper[d], b.upper[d]) - max(a.lower[d], b.lower[d]) > 1e-12
                       for d in range(2)):
                    raise ConfigError(f"blocks[{i}] and blocks[{k}] overlap")
        if self.inflow is not None:
            check_inflow(self)

    @property
    def h(self) -> float:
        return self.discretisation.h_factor * self.discretisation.dx


def builtin_scenes() -> dict[str, str]:
    """Map of built-in scene name -> one-line description."""
    out = {}
    for entry in sorted(resources.files("awj_jax.scenes").iterdir(), key=lambda p: p.name):
        if entry.name.endswith(".toml"):
            data = tomllib.loads(entry.read_text())
            out[entry.name[:-5]] = data.get("description", "")
    return out


def scene_text(name_or_path: str) -> str:
    """TOML text of a built-in scene name or a file path."""
    path = Path(name_or_path)
    if path.suffix == ".toml" or path.exists():
        if not path.exists():
            raise ConfigError(f"scene file {str(path)!r} does not exist")
        if not path.is_file():
            raise ConfigError(f"scene file {str(path)!r} is not a file (a folder?); give a TOML file or a built-in "
                              "scene name")
        try:
            return check_bom(path.read_bytes().decode("utf-8"), f"scene file {str(path)!r}")
        except UnicodeDecodeError as exc:
            raise ConfigError(f"scene file {str(path)!r} is not UTF-8 text ({exc.reason} at byte {exc.start}); "
                              "save it as UTF-8 TOML") from None
        except OSError as exc:
            raise ConfigError(f"scene file {str(path)!r} cannot be read: {exc.strerror or exc}") from None
    entry = resources.files("awj_jax.scenes") / f"{name_or_path}.toml"
    if not entry.is_file():
        import difflib

        names = list(builtin_scenes())
        close = difflib.get_close_matches(name_or_path, names, n=1)
        hint = f"; did you mean {close[0]!r}?" if close else ""
        raise ConfigError(f"unknown scene {name_or_path!r}{hint} built-in scenes: {', '.join(names)}")
    return entry.read_text()


def parse_scene(text: str, overrides: list[str] | tuple[str, ...] = ()) -> Scene:
    """Validate TOML text (plus ``key=value`` overrides) into a :class:`Scene`."""
    try:
        data = tomllib.loads(text)
    except ValueError as exc:  # TOMLDecodeError, or an integer of more than 4300 digits
        raise ConfigError(f"scene TOML does not parse: {exc}") from None
    data = apply_overrides(renamed_keys(data), [renamed_override(o) for o in overrides])
    return load(Scene, data)



def load_scene(name_or_path: str, overrides: list[str] | tuple[str, ...] = ()) -> tuple[Scene, str]:
    """Return (Scene, the TOML text as the user wrote it) for a name or a path."""
    text = scene_text(name_or_path)
    return parse_scene(text, overrides), text


def scene_for_seed(scene: Scene, seed: int) -> Scene:
    """``scene`` with every random ``[[grains]]`` layout drawn from ``seed`` (group i from seed + i)."""
    if not any(g.layout == "random" for g in scene.grains):
        raise ConfigError(f"scene {scene.name!r} has no [[grains]] group with layout = 'random': a seed changes "
                          "nothing")
    top = 2 ** 32 - 1 - len(scene.grains)
    if not 0 <= seed <= top:
        raise ConfigError(f"seed = {seed} is out of range: must be in [0, {top}] (PRNG seeds are 32-bit)")
    grains = tuple(dataclasses.replace(g, seed=int(seed) + i) if g.layout == "random" else g
                   for i, g in enumerate(scene.grains))
    return dataclasses.replace(scene, grains=grains)


def same_scene(text: str, scene: Scene) -> bool:
    """Whether ``text`` (a resolved scene TOML stored in a file) is ``scene``: the same text, or, for a file
    written under old key names (:data:`awj_jax.scene_keys.RENAMED_KEYS`), the same scene once read again;
    False for text that does not parse."""
    if text == resolved_toml(scene):
        return True
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", DeprecationWarning)
            return resolved_toml(parse_scene(text)) == resolved_toml(scene)
    except (ConfigError, TypeError):
        return False


def resolved_toml(scene: Scene) -> str:
    """The scene after defaults and overrides, as TOML."""
    return dumps_toml(to_dict(scene))
