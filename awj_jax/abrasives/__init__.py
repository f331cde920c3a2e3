"""Abrasive grains: geometry and mass properties, SPH node filling, layouts in the jet.

* :mod:`~awj_jax.abrasives.geometry` -- reference polygons (triangle, square,
  any convex polygon), rotation and placement, mass/centroid/inertia by
  triangulation, the source paper's impact vertex;
* :mod:`~awj_jax.abrasives.nodes` -- surface and interior SPH nodes of a grain;
* :mod:`~awj_jax.abrasives.layouts` -- random (source paper, section 3), single-row,
  double-row, uniform and explicit layouts;
* :mod:`~awj_jax.abrasives.insert` -- grains into a scene: nodes with their
  body-frame offsets, body mass and inertia, the fluid they displace.

The dynamics of the grains (segment-summed forces and torques, leap-frog)
is :mod:`awj_jax.physics.rigid`, their contact :mod:`awj_jax.physics.contact`.
"""

from awj_jax.abrasives.geometry import (
    GARNET_DENSITY,
    GrainShape,
    convex_polygon,
    edge_normals,
    impact_rotation,
    impact_vertex,
    place,
    polygon_area,
    polygon_mass_properties,
    regular_polygon,
    rotate,
    square,
    triangle,
)
from awj_jax.abrasives.layouts import (
    KINDS,
    ORIENTATIONS,
    SAMPLERS,
    Layout,
    LayoutParams,
    check_layout,
    explicit_layout,
    grain_vertices,
    layer_capacity,
    layers_capacity,
    layout_params,
    sample_layout,
)
from awj_jax.abrasives.nodes import GrainNodes, fill_grain, lattice_box_size, n_surface_nodes

__all__ = [
    "GARNET_DENSITY",
    "KINDS",
    "ORIENTATIONS",
    "SAMPLERS",
    "GrainNodes",
    "GrainShape",
    "Layout",
    "LayoutParams",
    "check_layout",
    "convex_polygon",
    "edge_normals",
    "explicit_layout",
    "fill_grain",
    "grain_vertices",
    "impact_vertex",
    "lattice_box_size",
    "layer_capacity",
    "layers_capacity",
    "layout_params",
    "n_surface_nodes",
    "place",
    "polygon_area",
    "polygon_mass_properties",
    "regular_polygon",
    "rotate",
    "sample_layout",
    "impact_rotation",
    "square",
    "triangle",
]
