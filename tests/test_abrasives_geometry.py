"""Grain geometry, mass properties, the source paper's impact vertex and SPH node filling."""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from awj_jax.abrasives import (
    GARNET_DENSITY,
    GrainShape,
    convex_polygon,
    fill_grain,
    impact_rotation,
    impact_vertex,
    lattice_box_size,
    n_surface_nodes,
    place,
    polygon_area,
    polygon_mass_properties,
    regular_polygon,
    rotate,
    square,
    triangle,
)

H = 1.0e-4  # triangle height [m]
RHO = GARNET_DENSITY
QUAD = [[0.0, 0.0], [2.0e-4, 0.0], [1.5e-4, 0.6e-4], [0.2e-4, 0.9e-4]]  # an irregular convex quadrilateral


def sides(v):
    return np.linalg.norm(np.roll(v, -1, axis=-2) - v, axis=-1)


def shoelace_inertia(v, rho):
    """Polar second moment about the centroid from the closed polygon formula (independent of the fan)."""
    x, y = v[:, 0], v[:, 1]
    xn, yn = np.roll(x, -1), np.roll(y, -1)
    cr = x * yn - xn * y
    area = 0.5 * np.sum(cr)
    cx = np.sum((x + xn) * cr) / (6 * area)
    cy = np.sum((y + yn) * cr) / (6 * area)
    i_origin = rho / 12.0 * np.sum(cr * (x**2 + x * xn + xn**2 + y**2 + y * yn + yn**2))
    return i_origin - rho * area * (cx**2 + cy**2)


# ---------------------------------------------------------------- polygons and mass properties


def test_triangle_closed_forms():
    t = triangle(H)
    s = 2 * H / math.sqrt(3)
    v = t.array
    np.testing.assert_allclose(sides(v), s, rtol=1e-14)
    np.testing.assert_allclose(v.mean(axis=0), 0.0, atol=1e-18)
    assert t.area == pytest.approx(math.sqrt(3) * H**2 / 3, rel=1e-14)
    assert t.circumradius == pytest.approx(2 * H / 3, rel=1e-14)
    assert t.diameter == pytest.approx(4 * H / 3, rel=1e-14)
    assert t.n_sym == 3 and t.period == pytest.approx(2 * math.pi / 3)
    m, inertia = t.mass_properties(RHO)
    assert m == pytest.approx(RHO * math.sqrt(3) * H**2 / 3, rel=1e-14)
    assert inertia == pytest.approx(m * s**2 / 12, rel=1e-13)


def test_square_closed_forms():
    a = 1.5e-4
    q = square(a)
    np.testing.assert_allclose(sides(q.array), a, rtol=1e-14)
    assert q.area == pytest.approx(a * a, rel=1e-14)
    assert q.circumradius == pytest.approx(a / math.sqrt(2), rel=1e-14)
    assert q.n_sym == 4
    m, inertia = q.mass_properties(RHO)
    assert m == pytest.approx(RHO * a * a, rel=1e-14)
    assert inertia == pytest.approx(m * a**2 / 6, rel=1e-13)


@pytest.mark.parametrize(
    "vertices",
    [
        QUAD,
        [[1.0, 1.0], [4.0, 1.0], [4.0, 3.0], [1.0, 3.0]],  # rectangle 3 x 2 off the origin
        [[0.3, -0.2], [1.1, 0.1], [1.4, 0.9], [0.9, 1.6], [0.1, 1.2], [-0.2, 0.4]],  # irregular hexagon
    ],
)
def test_mass_properties_match_independent_formulae(vertices):
    v = np.asarray(vertices, dtype=float)
    m, x_c, inertia = polygon_mass_properties(v, RHO)
    area = polygon_area(v)
    assert m == pytest.approx(RHO * area, rel=1e-13)
    cr = v[:, 0] * np.roll(v[:, 1], -1) - np.roll(v[:, 0], -1) * v[:, 1]
    np.testing.assert_allclose(x_c, np.sum((v + np.roll(v, -1, axis=0)) * cr[:, None], axis=0) / (6 * area),
                               rtol=1e-13)
    assert inertia == pytest.approx(shoelace_inertia(v, RHO), rel=1e-12)
    shape = convex_polygon(v)
    np.testing.assert_allclose(polygon_mass_properties(shape.array, RHO)[1], 0.0, atol=1e-12 * np.abs(v).max())
    assert shape.mass_properties(RHO)[1] == pytest.approx(inertia, rel=1e-12)


def test_rectangle_and_hexagon_inertia():
    a, b = 3.0, 2.0
    rect = convex_polygon([[1.0, 1.0], [1 + a, 1.0], [1 + a, 1 + b], [1.0, 1 + b]])
    m, i = rect.mass_properties(1.0)
    assert i == pytest.approx(m * (a * a + b * b) / 12, rel=1e-13)
    assert rect.n_sym == 2
    hexagon = regular_polygon(6, 1.0)
    m, i = hexagon.mass_properties(1.0)
    assert i == pytest.approx(5.0 / 12.0 * m, rel=1e-13)  # side = circumradius = 1
    assert convex_polygon(QUAD).n_sym == 1


def test_convex_polygon_recentres_and_detects_symmetry():
    pent = regular_polygon(5, 1.0).array + [3.0, -2.0]
    shape = convex_polygon(np.roll(pent, 2, axis=0), name="pentagon")
    np.testing.assert_allclose(shape.array.mean(axis=0), 0.0, atol=1e-14)
    assert shape.n_sym == 5 and shape.name == "pentagon"
    assert isinstance(hash(shape), int)  # usable as a static argument


@pytest.mark.parametrize(
    ("vertices", "words"),
    [
        ([[0, 0], [0, 1], [1, 1], [1, 0]], "clockwise"),
        ([[0, 0], [2, 0], [1, 0.5], [2, 2], [0, 2]], "not convex"),
        ([[0, 0], [1, 0], [2, 0], [1, 1]], "collinear"),
        ([[0, 0], [1, 0], [1, 0], [0, 1]], "zero-length edge"),
        ([[0, 0], [1, 0]], "at least 3"),
        ([[0, 0], [1, np.nan], [0, 1]], "finite"),
        ([[0, 0, 0], [1, 0, 0], [0, 1, 0]], r"shape \(n, 2\)"),
    ],
)
def test_convex_polygon_rejects_bad_input(vertices, words):
    with pytest.raises(ValueError, match=words):
        convex_polygon(vertices)


def test_convex_polygon_rejects_star():
    phi = 4 * np.pi * np.arange(5) / 5  # pentagram: every turn is a left turn, but it winds twice
    with pytest.raises(ValueError, match="winds 2 times"):
        convex_polygon(np.stack([np.cos(phi), np.sin(phi)], axis=1))


def test_shape_constructors_reject_bad_sizes():
    for make in (triangle, square):
        with pytest.raises(ValueError, match="> 0"):
            make(0.0)
    with pytest.raises(ValueError, match="n >= 3"):
        regular_polygon(2, 1.0)


def test_rotate_and_place():
    t = triangle(H)
    v = t.array
    np.testing.assert_allclose(rotate(v, 2 * np.pi / 3), np.roll(v, -1, axis=0), rtol=0, atol=1e-6 * H)
    centres = np.array([[1e-3, 2e-3], [-5e-4, 1e-4]])
    thetas = np.array([0.3, 2.0])
    world = np.asarray(place(t, jnp.asarray(centres, jnp.float32), jnp.asarray(thetas, jnp.float32)))
    assert world.shape == (2, 3, 2)
    np.testing.assert_allclose(world.mean(axis=1), centres, atol=1e-6 * H)
    np.testing.assert_allclose(sides(world), 2 * H / math.sqrt(3), rtol=1e-5)
    assert np.all(polygon_area(world) > 0)  # rotation keeps counter-clockwise order
    np.testing.assert_allclose(np.asarray(place(v, jnp.zeros(2, jnp.float32), 0.0)), v, rtol=1e-6)


# ---------------------------------------------------------------- the source paper's impact vertex


@pytest.mark.parametrize("left", [True, False])
def test_impact_vertex_matches_the_source_paper_and_grain_is_equilateral(x64, left):
    x0, y0 = (-2.0e-4 if left else 2.0e-4), 7.0e-4
    theta = np.linspace(0.0, np.pi / 2, 7)
    sign = 1.0 if left else -1.0
    paper = np.stack([x0 + sign * 2 / 3 * H * np.cos(theta), y0 - 2 / 3 * H * np.sin(theta)], axis=1)
    centre = np.broadcast_to([x0, y0], (len(theta), 2))
    np.testing.assert_allclose(impact_vertex(centre, theta, H, left), paper, rtol=0, atol=1e-15)
    # The rotated reference triangle has the impact vertex as vertex 0, and is the intended triangle.
    verts = np.asarray(place(triangle(H), jnp.asarray(centre), impact_rotation(theta, left)))
    np.testing.assert_allclose(verts[:, 0, :], paper, rtol=0, atol=1e-15)
    np.testing.assert_allclose(sides(verts), 2 * H / math.sqrt(3), rtol=1e-13)
    np.testing.assert_allclose(verts.mean(axis=1), centre, rtol=0, atol=1e-16)
    np.testing.assert_allclose(polygon_area(verts), math.sqrt(3) * H**2 / 3, rtol=1e-13)
    # At incidence angles in (30, 90) degrees the impact vertex is the lowest one (it meets the target first).
    steep = (theta > np.pi / 6 + 1e-9) & (theta < np.pi / 2 - 1e-9)
    assert np.all(np.argmin(verts[steep, :, 1], axis=1) == 0)


# ---------------------------------------------------------------- SPH nodes

DX = 1.0e-5
SHAPES = {
    "triangle": triangle(10 * DX),
    "square": square(8 * DX),
    "quad": convex_polygon(QUAD),
}


def _fill_many(shape: GrainShape, n=24, seed=0, dtype=np.float64):
    rng = np.random.default_rng(seed)
    centres = rng.uniform(-1e-3, 1e-3, (n, 2)).astype(dtype)
    thetas = rng.uniform(0, 2 * np.pi, n).astype(dtype)
    centres[0], thetas[0] = 0.0, 0.0  # lattice-aligned, the worst case for the truncated lattice
    origin = np.array([0.3 * DX, -0.2 * DX], dtype)
    fill = jax.jit(jax.vmap(lambda c, t: fill_grain(shape, c, t, DX, origin=origin)))
    return centres, thetas, origin, fill(jnp.asarray(centres), jnp.asarray(thetas))


@pytest.fixture(scope="module")
def filled():
    """Nodes of 24 placements of each shape, float64 (one compilation per shape)."""
    from awj_jax import precision

    with precision.float64():
        out = {}
        for name, shape in SHAPES.items():
            centres, thetas, origin, g = _fill_many(shape)
            out[name] = (centres, thetas, origin, jax.tree_util.tree_map(np.asarray, g))
        return out


@pytest.mark.parametrize("name", sorted(SHAPES))
def test_fill_mass_and_centre_of_mass(filled, name):
    shape = SHAPES[name]
    _, _, _, g = filled[name]
    mass, x, active = g.mass, g.x, g.active
    assert g.x.shape == (24, n_surface_nodes(shape, DX) + lattice_box_size(shape, DX) ** 2, 2)
    assert g.x.dtype == np.float64
    np.testing.assert_allclose(mass.sum(axis=1), RHO * shape.area, rtol=1e-12)
    com = np.sum(mass[..., None] * x, axis=1) / mass.sum(axis=1)[:, None]
    assert np.max(np.abs(com)) < 1e-9 * DX  # spec: dx/10
    assert np.all(mass[active] > 0.0) and np.all(mass[~active] == 0.0)
    interior = active & ~g.surface
    m_int = mass[interior] / (RHO * DX * DX)
    assert 0.9 < m_int.min() and m_int.max() < 1.15  # interior nodes carry ~rho dx^2
    m_surf = mass[g.surface] / (RHO * DX * DX)
    assert 0.05 < m_surf.min() and m_surf.max() < 1.5  # the strip between surface and first lattice layer


@pytest.mark.parametrize("name", sorted(SHAPES))
def test_fill_node_positions_and_normals(filled, name):
    shape = SHAPES[name]
    centres, thetas, origin, g = filled[name]
    n_s = n_surface_nodes(shape, DX)
    surface = g.surface
    assert np.all(surface[:, :n_s]) and not np.any(surface[:, n_s:])
    x, normal = g.x, g.normal
    for b in range(len(thetas)):
        ref = np.asarray(rotate(x[b], -thetas[b]))  # reference frame
        nrm = np.asarray(rotate(normal[b], -thetas[b]))
        heights = ref @ shape.outward_normals.T - np.sum(shape.array * shape.outward_normals, axis=1)
        # Surface nodes lie on the boundary, ~dx apart, with outward unit normals.
        hs = heights[:n_s]
        np.testing.assert_allclose(hs.max(axis=1), 0.0, atol=1e-5 * DX)
        gaps = np.linalg.norm(np.roll(ref[:n_s], -1, axis=0) - ref[:n_s], axis=1)
        assert np.all(np.abs(gaps / DX - 1.0) < 0.1)
        np.testing.assert_allclose(np.linalg.norm(nrm[:n_s], axis=1), 1.0, rtol=1e-5)
        assert np.all(np.sum(nrm[:n_s] * ref[:n_s], axis=1) > 0.0)  # outward
        on_edge = np.argmax(hs, axis=1)
        edge_node = np.abs(np.sort(hs, axis=1)[:, -2]) > 1e-3 * DX  # not a vertex node
        np.testing.assert_allclose(nrm[:n_s][edge_node], shape.outward_normals[on_edge[edge_node]], atol=1e-5)
        # Interior nodes: on the fluid lattice, deeper than margin*dx inside, zero normal.
        act = g.active[b]
        interior = act & ~surface[b]
        lattice = (x[b][interior] + centres[b] - origin) / DX
        np.testing.assert_allclose(lattice, np.rint(lattice), atol=1e-6)
        assert np.all(heights[interior].max(axis=1) < -0.6 * DX)
        assert np.all(normal[b][~surface[b]] == 0.0)
        # Every lattice candidate clearly deeper than the margin is an interior node, none shallower.
        depth = -heights[~surface[b]].max(axis=1) / DX
        cand = act[~surface[b]]
        assert np.all(cand[depth > 0.602]) and not np.any(cand[depth < 0.6])


def test_fill_float32_and_compact():
    shape = SHAPES["triangle"]
    _, _, _, g = _fill_many(shape, n=4, dtype=np.float32)
    assert g.x.dtype == jnp.float32
    mass, x = np.asarray(g.mass, np.float64), np.asarray(g.x, np.float64)
    np.testing.assert_allclose(mass.sum(axis=1), RHO * shape.area, rtol=1e-5)
    com = np.sum(mass[..., None] * x, axis=1) / mass.sum(axis=1)[:, None]
    assert np.max(np.abs(com)) < DX / 10
    one = jax.tree_util.tree_map(lambda a: a[0], g).compact()
    assert one.x.shape[0] == int(np.sum(g.active[0])) and np.all(one.active)
    assert np.sum(one.mass) == pytest.approx(RHO * shape.area, rel=1e-5)
