"""The grains of a scene and its jet inlet: where each ``[[grains]]`` group is placed, and what ``[inflow]`` feeds.

:func:`fed_jet` takes the geometry of the jet fed through the inlet once per build (its lattice columns, top
row and band, and the grains group laid out in it: :class:`FedJet`); everything below reads it from there.

* :func:`grain_layout_params` -- a group's shape, the static half of its layout draw and its velocity. A
  group in the fed jet is laid out along the whole stream due by t_end (:meth:`FedJet.reach`).
* :func:`grain_placement` -- the group's centres and angles, drawn from its seed (or given, as a batch draws).
* :func:`insert_grains` -- every group's nodes and bodies (:class:`PlacedGrains`) and the fluid they displace;
  the grains of the fed jet are node slots of one template grain (:func:`stream_nodes`).
* :func:`build_inlet` -- the static :class:`~awj_jax.model.Inlet` of ``[inflow]`` and its spare slot count.

A grains group whose grains are larger than the jet they are laid out in is an error naming the group, the
grain size and the jet width. Coordinates: scene coordinates [m] unless a name says "state" (relative to
domain.lower, as the particles are).
"""

from __future__ import annotations

import dataclasses
import math
import types

import jax
import numpy as np

from awj_jax.abrasives.geometry import GrainShape, convex_polygon, square, triangle
from awj_jax.abrasives.insert import CLEARANCE, displaced, grain_nodes, signed_distance
from awj_jax.abrasives.layouts import layout_params, sample_layouts
from awj_jax.abrasives.stream import stream_params
from awj_jax.config import Scene
from awj_jax.lattice import block_cells, block_points, block_spacing
from awj_jax.materials import resolve
from awj_jax.model import Inlet
from awj_jax.scene_checks import inflow_grains
from awj_jax.schema import ConfigError


@dataclasses.dataclass(frozen=True)
class FedJet:
    """The lattice of the jet that ``[inflow]`` feeds, taken once (:func:`fed_jet`).

    block    index of the jet in ``scene.blocks``
    x0       centre of its first lattice column, state coordinates [m]
    columns  its lattice columns
    y_row    centre of its top lattice row, state coordinates [m]
    band     lower edge of the inlet band, state coordinates [m] (``band_rows`` rows below the top face)
    top      its top face, scene coordinates [m] (the top row's centre + dx/2)
    band_rows  rows of the inlet band (:meth:`~awj_jax.config.InflowSpec.rows`)
    dx       the jet's row spacing s_y [m] (:func:`awj_jax.lattice.block_spacing`: dx where the jet is a whole
             number of dx)
    stream   index of the grains group laid out in the jet, or None
    pitch    (s_x, s_y) its column and row spacing [m]
    """

    block: int
    x0: float
    columns: int
    y_row: float
    band: float
    top: float
    band_rows: int
    dx: float
    stream: int | None
    pitch: tuple[float, float] = (0.0, 0.0)

    def entry(self, shape: GrainShape) -> float:
        """Height [m] below which the centre of a grain of the fed jet enters the box: r_c + dx/2 below the
        inlet band's lower edge (its circumscribed disc below the band: a grain is never squeezed by the band's
        water, which moves at v_j whatever it meets)."""
        return self.top - self.band_rows * self.dx - shape.circumradius - 0.5 * self.dx

    def reach(self, shape: GrainShape, y0: float, velocity, t_end: float) -> float:
        """How far above the fed jet's lower edge y0 [m] (at t = 0) the last grain that enters by t_end lies [m]
        (:meth:`entry`; by t_end the jet has moved on by v_j t_end)."""
        return self.entry(shape) + abs(float(velocity[1])) * t_end - y0


def fed_jet(scene: Scene) -> FedJet | None:
    """The :class:`FedJet` of ``scene.inflow``, or None without an inlet."""
    if scene.inflow is None:
        return None
    i_jet = [b.name for b in scene.blocks].index(scene.inflow.jet)
    jet = scene.blocks[i_jet]
    sx, sy = block_spacing(jet, scene.discretisation.dx)
    points = block_points(scene, jet)
    state = points - np.asarray(scene.domain.lower)
    columns = block_cells(jet.bounds[0][0], jet.bounds[1][0], scene.discretisation.dx)
    y_row = float(state[:, 1].max())
    rows = scene.inflow.rows(scene.discretisation)
    stream = inflow_grains(scene)
    return FedJet(block=i_jet, x0=float(state[:, 0].min()), columns=columns, y_row=y_row,
                  band=y_row + 0.5 * sy - rows * sy, top=float(points[:, 1].max()) + 0.5 * sy, band_rows=rows,
                  dx=sy, stream=stream[0] if stream else None, pitch=(sx, sy))


def grain_shape(spec) -> GrainShape:
    """The reference polygon of a ``[[grains]]`` group."""
    if spec.shape == "triangle":
        return triangle(spec.size)
    if spec.shape == "square":
        return square(spec.size)
    return convex_polygon(spec.vertices)


def jet_of(scene: Scene, g):
    """The ``[[blocks]]`` entry that grains group ``g`` is laid out in."""
    return next(b for b in scene.blocks if b.name == g.jet)


def grain_layout_params(scene: Scene, i: int, fed: FedJet | None = None):
    """(shape, LayoutParams or None, velocity (2,)) of ``scene.grains[i]``; None for an explicit layout.

    The params are the static half of a layout draw: ``sample_layout(params, key)`` is the traced
    half, which a batch vmaps over its members' keys (``awj_jax.batch.draw_layouts``).
    fed: the scene's :func:`fed_jet`, if taken already (default: taken here when the scene has an inlet).
    """
    g = scene.grains[i]
    label = f"grains[{i}] ({g.label})"
    try:
        shape = grain_shape(g)
    except ValueError as exc:
        raise ConfigError(f"{label}: {exc}") from exc
    velocity = (0.0, 0.0)
    if g.jet:
        velocity = jet_of(scene, g).velocity
    if g.velocity is not None:
        velocity = g.velocity
    if g.layout == "explicit":
        return shape, None, velocity
    (x0, y0), (x1, y1) = jet_of(scene, g).bounds
    fed = fed_jet(scene) if fed is None else fed
    if fed is not None and fed.stream == i:  # a fed jet: the layout continued along it for every grain due by t_end
        _check_grain_fits_jet(label, g, shape, x1 - x0, math.inf)
        try:
            params = stream_params(shape, x1 - x0, g.concentration, fed.reach(shape, y0, velocity, scene.time.t_end),
                                   per_layer=g.per_layer, sampler=g.sampler, orientation=g.orientation,
                                   theta0=g.theta0)
        except ValueError as exc:
            raise ConfigError(f"{label}: {exc}") from exc
        return shape, params, velocity
    _check_grain_fits_jet(label, g, shape, x1 - x0, y1 - y0)
    try:
        params = layout_params(g.layout, shape, x1 - x0, y1 - y0, phi=g.concentration, n_grains=g.count,
                               layers=g.layers, per_layer=g.per_layer, sampler=g.sampler,
                               orientation=g.orientation, theta0=g.theta0)
    except ValueError as exc:
        raise ConfigError(f"{label}: {exc}") from exc
    return shape, params, velocity


def _check_grain_fits_jet(label: str, g, shape: GrainShape, width: float, length: float) -> None:
    """ConfigError unless a grain turning about its centroid (a disc of the circumscribed diameter D) fits
    inside its jet: D <= d_w across and D <= l_w along it."""
    d = shape.diameter
    size = f"size = {g.size:.6g} m" if g.size is not None else f"{len(g.vertices)} vertices"
    for what, extent in (("width d_w", width), ("length l_w", length)):
        if d > extent * (1.0 + 1e-9):
            raise ConfigError(f"{label}: the {g.shape} grain ({size}, circumscribed diameter D = {d:.6g} m) is "
                              f"larger than its jet {g.jet!r}: jet {what} = {extent:.6g} m < D; make the grain "
                              f"smaller or the jet larger")


@dataclasses.dataclass(frozen=True)
class Placement:
    """Where the grains of one group go (:func:`place_group`): centres (G, 2) in scene coordinates [m], angles
    (G,) [rad], velocity (2,) [m/s]; params is the group's LayoutParams (None for an explicit layout)."""

    shape: GrainShape
    params: object
    centres: np.ndarray
    angles: np.ndarray
    velocity: tuple[float, float]


def place_group(scene: Scene, i: int, layout=None, fed: FedJet | None = None) -> Placement:
    """The :class:`Placement` of ``scene.grains[i]`` (:func:`grain_placement`)."""
    g = scene.grains[i]
    label = f"grains[{i}] ({g.label})"
    shape, params, velocity = grain_layout_params(scene, i, fed)
    if params is None:
        return Placement(shape, None, np.asarray(g.centres, float), np.asarray(g.angles, float), velocity)
    if layout is None:  # a batch of one: bitwise the layout a batch member of this seed gets
        keys = np.asarray(jax.random.PRNGKey(g.seed))[None]  # indexed on the host: no one-operation programs
        lay = jax.tree_util.tree_map(lambda a: np.asarray(a)[0], sample_layouts(params, keys))
    else:
        lay = layout
    if np.shape(lay.centres) != (params.n_grains, 2):
        raise ConfigError(f"{label}: the layout given holds {np.shape(lay.centres)} centres, not "
                          f"({params.n_grains}, 2)")
    if not bool(lay.ok):
        placed = int(np.asarray(lay.placed).sum())
        raise ConfigError(f"{label}: the sequential sampler placed {placed} of {params.n_grains} grains "
                          f"(the layers jam); lower the concentration or use sampler = 'uniform-configuration'")
    (x0, y0), (x1, _) = jet_of(scene, g).bounds
    centres = np.asarray(lay.centres, float) + np.array([0.5 * (x0 + x1), y0])
    return Placement(shape, params, centres, np.asarray(lay.angles, float), velocity)


def grain_placement(scene: Scene, i: int, layout=None):
    """(shape, centres (G, 2) in scene coordinates, angles (G,), velocity (2,)) of ``scene.grains[i]``.

    layout: a :class:`~awj_jax.abrasives.layouts.Layout` already drawn for this group (centres
    relative to the jet's bottom centre, as ``sample_layout`` returns them); default: drawn here
    from ``jax.random.PRNGKey(g.seed)`` by ``sample_layouts`` as a batch of one. Ignored for an
    explicit layout.
    """
    p = place_group(scene, i, layout)
    return p.shape, p.centres, p.angles, p.velocity


@dataclasses.dataclass(frozen=True)
class StreamSlots:
    """The node slots of the fed jet's grains (:func:`stream_nodes`): ``sets`` slots of ``set_rows`` nodes of one
    template grain, whose nodes have areas ``node_areas`` [m^2]; ``per_layer`` grains enter a layer at a time."""

    sets: int
    set_rows: int
    node_areas: tuple[float, ...]
    per_layer: int


@dataclasses.dataclass(frozen=True)
class PlacedGrains:
    """Every ``[[grains]]`` group's nodes and bodies (:func:`insert_grains`), state coordinates.

    keep     (N,) bool: the block particles kept (those a grain displaces are dropped)
    x        (n, 2) node positions [m];  offset (n, 2) body-frame offsets [m]
    body     (n,) body of each node;  area (n,) node areas [m^2] (0 for an empty stream slot)
    active   (n,) bool: False for a stream slot no grain holds yet
    centres  (G, 2) body centres [m];  group (G,) the group of each body;  theta, omega (G,) [rad, rad/s]
    mass, inertia (G,) per unit depth [kg/m, kg m]
    stream   the fed jet's node slots, or None
    """

    keep: np.ndarray
    x: np.ndarray
    offset: np.ndarray
    body: np.ndarray
    area: np.ndarray
    active: np.ndarray
    centres: np.ndarray
    group: np.ndarray
    theta: np.ndarray
    omega: np.ndarray
    mass: np.ndarray
    inertia: np.ndarray
    stream: StreamSlots | None


def insert_grains(scene: Scene, x, is_fluid, layouts=None, fed: FedJet | None = None) -> PlacedGrains:
    """Grain nodes and bodies of every ``[[grains]]`` group, and the mask of the particles kept.

    x: (N, 2) block particles in state coordinates; is_fluid (N,) bool; layouts: {group index: Layout} drawn
    elsewhere (:func:`grain_placement`); fed: the scene's :func:`fed_jet`. Fluid particles within CLEARANCE dx
    of a grain are removed; a grain within that distance of a wall or solid particle is an error.
    """
    dx = scene.discretisation.dx
    lower = np.asarray(scene.domain.lower)
    size = np.asarray(scene.domain.size)
    keep = np.ones(len(x), bool)
    parts = {k: [] for k in ("x", "offset", "body", "area", "centres", "group", "theta", "omega", "mass",
                             "inertia", "active")}
    stream_slots = None
    n_bodies = 0
    all_centres = []
    for i, g in enumerate(scene.grains):
        label = f"grains[{i}] ({g.label})"
        place = place_group(scene, i, (layouts or {}).get(i), fed)
        shape, angles = place.shape, place.angles
        centres = place.centres - lower
        hit, which = displaced(shape, centres, angles, x, dx)
        bad = hit & ~is_fluid
        if bad.any():
            k = int(np.flatnonzero(bad)[0])
            raise ConfigError(f"{label}: grain {int(which[k])} at {(centres[which[k]] + lower).tolist()} m lies "
                              f"within {CLEARANCE} dx of a wall or solid particle at {(x[k] + lower).tolist()} m")
        keep &= ~hit
        rho = resolve([g.material], scene.materials)[0].rho0
        if fed is not None and fed.stream == i:  # every grain due is a body, the nodes a few slots of one template
            gs, stream_slots = stream_nodes(scene, label, fed, place, centres, rho)
        else:
            gs = grain_nodes(shape, centres, angles, dx, origin=(0.5 * dx, 0.5 * dx), rho=rho)
            gs = dict(x=gs.x, offset=gs.offset, body=gs.body, area=gs.area, active=np.ones(len(gs.x), bool),
                      mass=gs.mass, inertia=gs.inertia)
        live = gs["active"]
        outside = ((gs["x"] < 0.0).any(axis=1) | (gs["x"] > size).any(axis=1)) & live
        if outside.any():
            b = int(gs["body"][np.flatnonzero(outside)[0]])
            raise ConfigError(f"{label}: grain {b} at {(centres[b] + lower).tolist()} m pokes out of the domain")
        for key in ("x", "offset", "area", "mass", "inertia", "active"):
            parts[key].append(gs[key])
        parts["body"].append(gs["body"] + n_bodies)
        parts["centres"].append(centres)
        parts["group"].append(np.full(len(centres), i))
        parts["theta"].append(angles)
        parts["omega"].append(np.full(len(angles), g.omega))
        all_centres.append((shape, centres, angles, types.SimpleNamespace(x=gs["x"][live], body=gs["body"][live])))
        n_bodies += len(centres)
    _check_grains_apart(all_centres, dx)
    return PlacedGrains(keep=keep, stream=stream_slots, **{k: np.concatenate(v) for k, v in parts.items()})


def grain_slots(scene: Scene, n_grains: int, per_layer: int, spacing: float) -> int:
    """Node slots of a fed jet's grains stream: ``inflow.grain_slots``, or by default room for the grains of
    twice the layers that fit along the box's height and width (at most the stream's grain count)."""
    if scene.inflow.grain_slots is not None:
        return int(scene.inflow.grain_slots)
    w, h = scene.domain.size
    return int(min(n_grains, 2 * per_layer * math.ceil((w + h) / spacing)))


def stream_nodes(scene: Scene, label: str, fed: FedJet, place: Placement, centres, rho: float):
    """Nodes of the grains stream of a fed jet: S slots of the nodes of one template grain (the shape filled at
    angle 0: body-frame offsets r_k and areas a_k), each the nodes of one grain in the box. The grains in the
    box at t = 0 (centre below :meth:`FedJet.entry`) take the first slots; the other slots are inactive and
    massless until grains enter (awj_jax/inflow.py). centres (G, 2): the group's, state coordinates.
    Returns (node dict, :class:`StreamSlots`)."""
    dx = scene.discretisation.dx
    shape, params, angles = place.shape, place.params, place.angles
    inside = np.flatnonzero(centres[:, 1] <= fed.entry(shape) - scene.domain.lower[1])
    spacing = params.length / params.n_layers
    sets = grain_slots(scene, len(centres), params.per_layer, spacing)
    if len(inside) > sets:
        raise ConfigError(f"{label}: {len(inside)} grains of the fed jet are in the box at t = 0, more than "
                          f"inflow.grain_slots = {sets}; raise it")
    tmpl = grain_nodes(shape, np.zeros((1, 2)), np.zeros(1), dx, origin=(0.5 * dx, 0.5 * dx), rho=rho)
    n_t = len(tmpl.x)
    used = np.arange(sets) < len(inside)
    owner = np.zeros(sets, int)
    owner[:len(inside)] = inside
    body = np.repeat(owner, n_t)
    offset = np.tile(tmpl.offset, (sets, 1))
    c, s = np.cos(angles[body]), np.sin(angles[body])
    x = centres[body] + np.stack([c * offset[:, 0] - s * offset[:, 1], s * offset[:, 0] + c * offset[:, 1]], axis=1)
    active = np.repeat(used, n_t)
    m, inertia = shape.mass_properties(rho)
    nodes = dict(x=x, offset=offset, body=body, area=np.tile(tmpl.area, sets) * active, active=active,
                 mass=np.full(len(centres), m), inertia=np.full(len(centres), inertia))
    slots = StreamSlots(sets=int(sets), set_rows=int(n_t), node_areas=tuple(float(a) for a in tmpl.area),
                        per_layer=int(params.per_layer))
    return nodes, slots


def _check_grains_apart(groups, dx):
    """No node of one grain inside another grain (the polygons must not overlap; they may touch, as the
    layouts allow: grain centres a circumscribed diameter apart)."""
    for a, (_, _, _, gs_a) in enumerate(groups):
        for b, (shape_b, c_b, t_b, _) in enumerate(groups):
            h = signed_distance(shape_b, c_b, t_b, gs_a.x)  # (n_a, G_b)
            own = gs_a.body[:, None] == np.arange(len(c_b))[None, :] if a == b else np.zeros(h.shape, bool)
            close = (h < -1e-6 * dx) & ~own
            if close.any():
                k, j = np.argwhere(close)[0]
                raise ConfigError(f"grains[{a}] grain {int(gs_a.body[k])} and grains[{b}] grain {int(j)} overlap")


def build_inlet(scene: Scene, fed: FedJet, names, grains: PlacedGrains | None) -> tuple[Inlet, int]:
    """(the Inlet of ``scene.inflow``, spare slot count) in state coordinates (relative to domain.lower).

    names: the table's material names (:func:`awj_jax.scene.material_names`); grains: the scene's placed grains.
    """
    spec_ = scene.inflow
    dx = scene.discretisation.dx
    jet = scene.blocks[fed.block]
    speed = -float(jet.velocity[1])
    t = scene.time
    # a step moves the jet by v_j dt <= cfl h (the CFL limit on its own particles), or the fixed dt's
    per_step = t.cfl * scene.h if t.dt is None else speed * t.dt
    rows_per_step = max(1, int(math.ceil(per_step / fed.dx - 1e-9)))
    box = float(scene.domain.size[1])
    grain = {}
    if fed.stream is not None and grains is not None:
        ids = np.flatnonzero(grains.group == fed.stream)
        shape = grain_shape(scene.grains[fed.stream])
        slots = grains.stream
        grain = dict(bodies=(int(ids[0]), int(ids[-1]) + 1),
                     vertices=tuple((float(a), float(b)) for a, b in shape.array),
                     radius=float(shape.circumradius), entry=fed.entry(shape) - scene.domain.lower[1],
                     sets=slots.sets, set_rows=slots.set_rows, node_areas=slots.node_areas,
                     grains_per_step=slots.per_layer)
    spare = spec_.reserve if spec_.reserve is not None else 2 * fed.columns * int(math.ceil(box / fed.dx))
    inlet = Inlet(block=fed.block, material=names.index(jet.material), x0=fed.x0, columns=fed.columns,
                  y_row=fed.y_row, band=fed.band, rows_per_step=rows_per_step, clearance=CLEARANCE * dx,
                  pitch=fed.pitch, **grain)
    return inlet, int(spare)
