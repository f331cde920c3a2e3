"""Crater metrics of a normal impact, from the deformed surface and the indenter's history, and their mesh study.

Pure numpy, solver-blind: the finite-element reference (:mod:`awj_jax.fem.impact`) and an SPH run measure
their craters with the same rules. Frame: the original surface is y = 0, the target below it, the symmetry
axis x = 0 (plane strain or axisymmetric: the surface is given on one side of the axis, x >= 0).

:func:`crater_metrics` (:class:`CraterMetrics`):

* ``depth_max`` = -min_t z_tip(t): the indenter's deepest penetration below y = 0 (z_tip the height of its
  lowest point);
* ``depth_final`` = -min y of the final surface (the crater depth after rebound, at one instant);
  :func:`rebound_depth` reads it as a mean over a window after the rebound instead;
* ``diameter`` = 2 x_0, x_0 the first crossing of y = 0 from below by the final surface going outward from
  the axis (linear between the points; NaN if it never comes back to y = 0);
* ``pile_up`` = max y of the final surface;
* ``v_in`` = -v(0) the impact speed, ``v_out`` = v(end) the rebound velocity (upward > 0; <= 0 if the
  indenter has not left), ``restitution`` e = v_out / v_in.

:func:`grid_convergence`: Richardson's observed order and Roache's grid convergence index (GCI) of a metric
on three meshes refined by a constant ratio r (f1 the finest, f3 the coarsest):

    p = ln|(f3 - f2) / (f2 - f1)| / ln r,   f_ext = f1 + (f1 - f2) / (r^p - 1),
    GCI_fine = Fs |e21| / (r^p - 1),   e21 = (f2 - f1) / f1,   Fs = 1.25,

with the sign of (f3 - f2) / (f2 - f1) reported: negative means oscillatory convergence (Celik et al. 2008
take |.| as above and flag it); equal f2 and f1 (or f3 and f2) leave p undefined (None), and p <= 0 (the
differences do not shrink) leaves f_ext and the GCI undefined.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np


@dataclasses.dataclass(frozen=True)
class CraterMetrics:
    """The crater of one impact [m, m/s] (module docstring)."""

    depth_max: float
    depth_final: float
    diameter: float
    pile_up: float
    v_in: float
    v_out: float
    restitution: float

    def as_dict(self) -> dict:
        return dataclasses.asdict(self)


def surface_crossing(x: np.ndarray, y: np.ndarray) -> float:
    """x [m] where the surface (x, y) (N,), sorted by x, first rises from y < 0 to y >= 0 (linear between the
    points); NaN if it never does."""
    below = y < 0.0
    up = np.nonzero(below[:-1] & ~below[1:])[0]
    if len(up) == 0:
        return math.nan
    i = up[0]
    return float(x[i] + (x[i + 1] - x[i]) * (0.0 - y[i]) / (y[i + 1] - y[i]))


def crater_metrics(surface_x, surface_y, z_tip, v) -> CraterMetrics:
    """Metrics of the final surface points (surface_x, surface_y) (N,) [m] (any order: sorted by x here) and
    the indenter's history z_tip (T,) [m] (its lowest point's height) and v (T,) [m/s] (its z velocity,
    v[0] the impact velocity < 0, v[-1] the final) (module docstring)."""
    x = np.asarray(surface_x, dtype=np.float64)
    y = np.asarray(surface_y, dtype=np.float64)
    order = np.argsort(x, kind="stable")
    x, y = x[order], y[order]
    z_tip = np.asarray(z_tip, dtype=np.float64)
    v = np.asarray(v, dtype=np.float64)
    v_in, v_out = float(-v[0]), float(v[-1])
    return CraterMetrics(depth_max=float(-z_tip.min()), depth_final=float(-y.min()),
                         diameter=2.0 * surface_crossing(x, y), pile_up=float(y.max()), v_in=v_in, v_out=v_out,
                         restitution=v_out / v_in if v_in > 0.0 else math.nan)


def rebound_depth(t, depth, t_from: float) -> tuple[float, float]:
    """(mean, spread = max - min) [m] of the crater depth ``depth`` (T,) [m] (the floor's depth below y = 0,
    > 0 down) over the samples t (T,) [s] with t >= ``t_from``: the crater after rebound, read over a window
    rather than at one instant, since a clamped block still rings then (its floor moves by a fraction of a
    micrometre over a period of a few wave transits). NaN, NaN if no sample is in the window."""
    t = np.asarray(t, dtype=np.float64)
    d = np.asarray(depth, dtype=np.float64)[t >= t_from]
    if d.size == 0:
        return math.nan, math.nan
    return float(d.mean()), float(d.max() - d.min())


def grid_convergence(f_coarse: float, f_medium: float, f_fine: float, ratio: float) -> dict:
    """Observed order, extrapolated value and fine-grid GCI (module docstring; :func:`awj_jax.convergence.grid_study`
    with h = 1, r, r^2) of values on three meshes with refinement ``ratio`` r > 1. Returns {"order",
    "extrapolated", "gci", "oscillatory"} (None where undefined; gci is relative, a fraction of f_fine)."""
    from awj_jax.convergence import grid_study

    values = (float(f_fine), float(f_medium), float(f_coarse))
    out = {"order": None, "extrapolated": None, "gci": None, "oscillatory": None}
    if not all(map(math.isfinite, values)) or values[1] == values[0] or values[2] == values[1]:
        return out
    study = grid_study(values, (1.0, ratio, ratio * ratio))

    def defined(v):
        return v if math.isfinite(v) else None

    return {"order": defined(study.order), "extrapolated": defined(study.extrapolated), "gci": defined(study.gci),
            "oscillatory": not study.monotone}
