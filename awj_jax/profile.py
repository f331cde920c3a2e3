"""Surface and crater profiles of a target from particle positions.

The target's surface at column x_c is the top of its highest particle in
that column: for columns of width w (edges ``x_edges``, (C + 1,)),

    y_s(x_c) = max { y_i : particle i of the target, x_i in the column } + dx/2

(NaN for an empty column). Failed (eroded) and inactive particles are not
part of the target. The crater depth is the initial surface height minus
the lowest point of the profile.
"""

from __future__ import annotations

import numpy as np


def surface_profile(x, use, x_edges, dx: float):
    """(centres (C,), y_s (C,)) [m]: the surface height of the particles x (N, 2) where ``use`` (N,)."""
    x = np.asarray(x, np.float64)[np.asarray(use, bool)]
    edges = np.asarray(x_edges, np.float64)
    col = np.digitize(x[:, 0], edges) - 1
    inside = (col >= 0) & (col < len(edges) - 1)
    top = np.full(len(edges) - 1, -np.inf)
    np.maximum.at(top, col[inside], x[inside, 1])
    top = np.where(np.isfinite(top), top + 0.5 * dx, np.nan)
    return 0.5 * (edges[:-1] + edges[1:]), top


def crater_depth(x, use, x_edges, dx: float, surface0: float) -> float:
    """Depth [m] of the lowest point of the surface profile below the initial surface height ``surface0``."""
    _, top = surface_profile(x, use, x_edges, dx)
    return float(surface0 - np.nanmin(top))
