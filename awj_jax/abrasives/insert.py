"""Grains into a scene: SPH nodes, body properties, and the fluid they displace.

Given a grain shape, the centres (G, 2) and angles (G,) of G grains and the
scene lattice, :func:`grain_nodes` fills every grain with nodes
(:func:`~awj_jax.abrasives.nodes.fill_grain`) and returns, per node,

* the world position and the body-frame offset r_k = R(-theta_b)(x_k - X_b),
* the body id and the node's area V_k (its share of the polygon),

and per grain the mass M = rho A and moment of inertia I about the
centroid from the polygon's triangulation (geometry.py), not from the
nodes.

:func:`displaced` marks the particles a grain takes the place of: those
less than ``clearance`` dx outside any grain's polygon (inside counts as
negative distance), so the fluid starts at least that far from the surface
nodes.

These run at set-up time on numpy arrays; the per-grain filling is
``fill_grain`` vmapped over the grains.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np

from awj_jax.abrasives.geometry import GrainShape, edge_normals
from awj_jax.abrasives.nodes import grain_masses, grain_partition

CLEARANCE = 0.5  # fluid particles start at least this many dx outside a grain's surface
UNFUSED = "fusion"  # the XLA pass left out of the partition's program (grain_nodes)


@dataclasses.dataclass(frozen=True)
class GrainSet:
    """Nodes and bodies of G grains (numpy, set-up time).

    x        (n, 2) node positions [m] (the frame of ``centres``)
    offset   (n, 2) body-frame offsets r_k [m]
    body     (n,)   grain index 0..G-1 of each node
    area     (n,)   node area V_k [m^2] (the nodes of a grain sum to its area)
    surface  (n,)   bool: surface node
    mass     (G,)   grain mass per unit depth [kg/m]
    inertia  (G,)   moment of inertia about the centroid per unit depth [kg m]
    centres  (G, 2) centroids [m];  angles (G,) [rad]
    """

    x: np.ndarray
    offset: np.ndarray
    body: np.ndarray
    area: np.ndarray
    surface: np.ndarray
    mass: np.ndarray
    inertia: np.ndarray
    centres: np.ndarray
    angles: np.ndarray

    @property
    def n_grains(self) -> int:
        return int(self.mass.shape[0])


def grain_nodes(shape: GrainShape, centres, angles, dx: float, origin, rho: float) -> GrainSet:
    """Nodes of G grains of ``shape`` (density ``rho`` [kg/m^3]) on the lattice origin + (i, j) dx."""
    centres = np.asarray(centres, dtype=np.float64).reshape(-1, 2)
    angles = np.asarray(angles, dtype=np.float64).reshape(-1)
    if angles.shape[0] != centres.shape[0]:
        raise ValueError(f"{centres.shape[0]} centres but {angles.shape[0]} angles")
    # in float64 whatever the run's precision (x64 scoped to the fill): a float32 and a float64 build of a
    # scene hold the same nodes
    # :func:`fill_grain` in its two parts: the partition as one program compiled without fusion (fused, XLA
    # contracts its products and sums into FMAs and the positions move in the last bit; run eagerly, each
    # operation compiled a program of its own), the masses eagerly (compiled, unfused too, they differ)
    with jax.enable_x64(True):
        partition = jax.jit(jax.vmap(lambda c, t: grain_partition(shape, c, t, dx, origin=jnp.asarray(origin,
                                                                                                   jnp.float64))),
                            compiler_options={"xla_disable_hlo_passes": UNFUSED})
        part = partition(centres, angles)
        nodes = jax.vmap(lambda p: grain_masses(shape, p, rho=rho))(part)
    x_rel = np.asarray(nodes.x, np.float64)
    mass = np.asarray(nodes.mass, np.float64)
    keep = np.asarray(nodes.active)
    surface = np.asarray(nodes.surface)
    g, n = keep.shape
    c, s = np.cos(angles)[:, None], np.sin(angles)[:, None]
    offset = np.stack([c * x_rel[..., 0] + s * x_rel[..., 1], -s * x_rel[..., 0] + c * x_rel[..., 1]], axis=-1)
    body = np.broadcast_to(np.arange(g)[:, None], (g, n))
    m_body, i_body = shape.mass_properties(rho)
    return GrainSet(
        x=(x_rel + centres[:, None, :])[keep],
        offset=offset[keep],
        body=body[keep].astype(np.int32),
        area=(mass / rho)[keep],
        surface=surface[keep],
        mass=np.full(g, m_body),
        inertia=np.full(g, i_body),
        centres=centres,
        angles=angles,
    )


def signed_distance(shape: GrainShape, centres, angles, points) -> np.ndarray:
    """(P, G) max over edges of the signed height of each point above each grain's edges [m].

    Negative inside a grain; outside it is a lower bound of the distance to the polygon (exact
    opposite an edge, smaller near a vertex), so a threshold on it is conservative.
    """
    centres = np.asarray(centres, np.float64).reshape(-1, 2)
    angles = np.asarray(angles, np.float64).reshape(-1)
    v = shape.array
    nrm = edge_normals(v)  # (E, 2) reference frame
    offs = np.sum(v * nrm, axis=1)  # (E,)
    c, s = np.cos(angles), np.sin(angles)
    d = np.asarray(points, np.float64)[:, None, :] - centres[None, :, :]  # (P, G, 2)
    ref = np.stack([c * d[..., 0] + s * d[..., 1], -s * d[..., 0] + c * d[..., 1]], axis=-1)  # R(-theta) d
    return np.max(np.einsum("pgd,ed->pge", ref, nrm) - offs, axis=-1)


def displaced(shape: GrainShape, centres, angles, points, dx: float, clearance: float = CLEARANCE):
    """(P,) bool: points within ``clearance`` dx of (or inside) any of the grains; (P,) index of the nearest."""
    if len(points) == 0 or np.asarray(centres).size == 0:
        return np.zeros(len(points), bool), np.zeros(len(points), int)
    h = signed_distance(shape, centres, angles, points)
    return np.min(h, axis=1) < clearance * dx, np.argmin(h, axis=1)
