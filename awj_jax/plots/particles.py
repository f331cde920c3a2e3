"""Particles of one snapshot drawn as discs, coloured by material, damage, pressure or von Mises stress.

Particles are drawn as discs one particle spacing wide in data units, so they tile the material at any
zoom. Rigid grain nodes (body >= 0) are drawn black on top, wall particles light grey, failed particles
(damage reached 1) as small hollow grey circles.
"""

from __future__ import annotations

import numpy as np
from matplotlib.collections import EllipseCollection
from matplotlib.colors import Normalize
from matplotlib.lines import Line2D
from matplotlib.ticker import FuncFormatter

from awj_jax.material_record import MaterialRecord
from awj_jax.plots.classify import fluid_particles, material_colour, material_label, particle_groups
from awj_jax.plots.read import as_run, materials_of, particle_spacing
from awj_jax.plots.style import (
    CMAP,
    FAILED_COLOUR,
    FIELD,
    FLUID_PALE,
    GRAIN_COLOUR,
    SOLID_ONLY,
    WALL_COLOUR,
    available_colors,
    check_color,
    fmt_time,
    length_unit,
    stress_unit,
)


def discs(ax, xy, diameter, **kwargs) -> EllipseCollection:
    """Discs of ``diameter`` in data units centred at xy (N, 2) (scale correctly at any zoom)."""
    n = len(xy)
    coll = EllipseCollection(np.full(n, diameter), np.full(n, diameter), np.zeros(n), units="xy",
                             offsets=xy, offset_transform=ax.transData, **kwargs)
    ax.add_collection(coll, autolim=False)
    return coll


def colour_values(snap: dict, color: str, mask: np.ndarray,
                  materials: MaterialRecord) -> tuple[np.ndarray, np.ndarray]:
    """(values (M,) of the coloured particles, mask (N,) of them) for a continuous colouring; fluid
    particles are left out of the solid-only fields."""
    if color in SOLID_ONLY:
        mask = mask & ~fluid_particles(snap, materials)
    return np.asarray(snap[FIELD[color]], np.float64)[mask], mask


def clim_of(color: str, values: np.ndarray) -> tuple[float, float]:
    """Colour limits [SI] of a continuous colouring: damage 0..1, pressure symmetric at the 99.5th
    percentile of |p|, von Mises 0..99.5th percentile (robust to a few spikes)."""
    if color == "damage":
        return 0.0, 1.0
    v = values[np.isfinite(values)]
    if color == "pressure":
        q = float(np.percentile(np.abs(v), 99.5)) if len(v) else 0.0
        q = q if q > 0 else 1.0
        return -q, q
    q = float(np.percentile(v, 99.5)) if len(v) else 0.0
    return 0.0, q if q > 0 else 1.0


def colour_label(color: str, clim) -> tuple[float, str]:
    """(scale, colourbar label) of a continuous colouring."""
    if color == "damage":
        return 1.0, "damage D"
    scale, unit = stress_unit(max(abs(clim[0]), abs(clim[1])))
    return scale, ("pressure" if color == "pressure" else "von Mises stress") + f" [{unit}]"


def bounds(x: np.ndarray, pad: float):
    """((xmin, xmax), (ymin, ymax)) [m] of the points x (N, 2+) widened by ``pad``; the unit square if none."""
    if not len(x):
        return (0.0, 1.0), (0.0, 1.0)
    lo, hi = x[:, :2].min(axis=0) - pad, x[:, :2].max(axis=0) + pad
    return (float(lo[0]), float(hi[0])), (float(lo[1]), float(hi[1]))


def set_length_axes(ax, window, unit: tuple[float, str] | None = None) -> tuple[float, str]:
    """Limits of ``window`` [m] with axis ticks in mm or µm (chosen by the window size unless given)."""
    (x0, x1), (y0, y1) = window
    scale, name = unit or length_unit(max(x1 - x0, y1 - y0))
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    fmt = FuncFormatter(lambda v, _pos: f"{v * scale:.4g}")
    ax.xaxis.set_major_formatter(fmt)
    ax.yaxis.set_major_formatter(fmt)
    ax.set_xlabel(f"x [{name}]")
    ax.set_ylabel(f"y [{name}]")
    ax.set_aspect("equal")
    return scale, name


def new_axes(ax, figsize=(7.0, 5.0)):
    """``ax``, or the Axes of a new pyplot figure of ``figsize`` [in] when None."""
    if ax is not None:
        return ax
    import matplotlib.pyplot as plt

    return plt.subplots(figsize=figsize)[1]


def add_colorbar(fig, mappable, color: str, clim, **kwargs):
    """Colourbar of a continuous colouring, ticks in its unit (:func:`colour_label`)."""
    scale, label = colour_label(color, clim)
    cb = fig.colorbar(mappable, **kwargs)
    cb.formatter = FuncFormatter(lambda v, _pos: f"{v * scale:.3g}")
    cb.update_ticks()
    cb.set_label(label)
    return cb


def draw_snapshot(ax, snap: dict, time: float, materials: MaterialRecord, color: str, dx: float, window=None,
                  colorbar: bool = True, clim=None, legend: bool = True, unit=None, title: str | None = None):
    """Draw one snapshot on ax; returns (colour mappable or None for 'material', legend handles for 'material')."""
    x = np.asarray(snap["x"])[:, :2]
    masks = particle_groups(snap, window, margin=dx)
    if window is None:
        window = bounds(x[masks["main"] | masks["wall"] | masks["grain"] | masks["failed"]], dx)
    mappable, handles = None, []
    if masks["wall"].any():
        discs(ax, x[masks["wall"]], dx, facecolors=WALL_COLOUR, linewidths=0, zorder=1)
    main = masks["main"]
    if color == "material":
        mat = np.asarray(snap["mat"])
        for k in np.unique(mat[main]):
            sel = main & (mat == k)
            c = material_colour(int(k), materials)
            discs(ax, x[sel], dx, facecolors=c, linewidths=0, zorder=2)
            handles.append(Line2D([], [], ls="", marker="o", color=c, label=material_label(int(k), materials)))
        for key, c, label in (("wall", WALL_COLOUR, "wall"), ("grain", GRAIN_COLOUR, "grain")):
            if masks[key].any():
                handles.append(Line2D([], [], ls="", marker="o", color=c, label=label))
        if masks["failed"].any():
            handles.append(Line2D([], [], ls="", marker="o", mfc="none", color=FAILED_COLOUR, label="failed"))
        if legend and handles:
            ax.legend(handles=handles, loc="upper right", fontsize="small", framealpha=0.8)
    else:
        values, coloured = colour_values(snap, color, main, materials)
        pale = main & ~coloured
        if pale.any():
            discs(ax, x[pale], dx, facecolors=FLUID_PALE, linewidths=0, zorder=1.5)
        clim = clim_of(color, values) if clim is None else clim
        mappable = discs(ax, x[coloured], dx, cmap=CMAP[color], norm=Normalize(*clim), linewidths=0, zorder=2)
        mappable.set_array(values)
        if colorbar:
            add_colorbar(ax.figure, mappable, color, clim, ax=ax)
    if masks["failed"].any():
        discs(ax, x[masks["failed"]], 0.6 * dx, facecolors="none", edgecolors=FAILED_COLOUR, linewidths=0.4,
              zorder=3)
    if masks["grain"].any():
        discs(ax, x[masks["grain"]], dx, facecolors=GRAIN_COLOUR, linewidths=0, zorder=4)
    set_length_axes(ax, window, unit)
    ax.set_title(fmt_time(time) if title is None else title)
    return mappable, handles


def plot_snapshot(run, i: int = -1, color: str = "material", ax=None, window=None, colorbar: bool = True,
                  clim=None, legend: bool = True):
    """Active particles of snapshot ``i`` (negative: from the end) of ``run`` (RunData or path).

    color     'material' (categorical, legend), 'damage' (0..1), 'pressure' or 'von_mises' (colourbar in MPa or
              GPa; fluid particles drawn pale for damage and von Mises stress)
    window    ((xmin, xmax), (ymin, ymax)) [m] to zoom on; default: all active particles
    clim      (vmin, vmax) [SI] for the continuous colourings (default: see clim_of)
    Grain nodes are black, walls light grey, failed particles small hollow grey circles; equal aspect;
    title with the time in µs. Returns the Axes. Raises ValueError for an unknown colour or a field the
    snapshot lacks (e.g. damage in a water-only run).
    """
    check_color(color)
    run = as_run(run)
    snap = run.snapshot(i)
    if FIELD[color] not in snap:
        raise ValueError(f"color {color!r} needs the field {FIELD[color]!r}, which snapshot {i} of {run.path} "
                         f"lacks; available here: {', '.join(available_colors(snap)) or 'none'}")
    ax = new_axes(ax)
    draw_snapshot(ax, snap, float(run.times[i]), materials_of(run), color, particle_spacing(run, snap),
                  window=window, colorbar=colorbar, clim=clim, legend=legend)
    return ax
