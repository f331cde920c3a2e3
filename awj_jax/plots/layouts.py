"""Several runs side by side (columns) at a few instants (rows), each panel zoomed on the kerf."""

from __future__ import annotations

import math

import numpy as np
from matplotlib.layout_engine import ConstrainedLayoutEngine

from awj_jax.material_record import MaterialRecord
from awj_jax.plots.classify import fluid_particles, particle_groups
from awj_jax.plots.particles import add_colorbar, clim_of, colour_values, draw_snapshot
from awj_jax.plots.read import (
    KerfDataMissing,
    as_run,
    kerf_table,
    materials_of,
    particle_spacing,
    read_kerf,
    snapshot_removed_area,
)
from awj_jax.plots.style import FIELD, area_unit, available_colors, check_color, fmt_time, length_unit


def pick_closest(values, levels) -> list[int]:
    """For each level, the index of the entry of ``values`` closest to it (NaN entries never picked)."""
    v = np.asarray(values, np.float64)
    if not np.isfinite(v).any():
        raise ValueError("no finite values to pick from")
    d = np.abs(v[None, :] - np.asarray(levels, np.float64).reshape(-1)[:, None])
    return [int(k) for k in np.argmin(np.where(np.isfinite(d), d, np.inf), axis=1)]


def target_region(run, snap0: dict, materials: MaterialRecord, dx: float):
    """(window [m], surface0) around the kerf of a run, for plot_layouts."""
    k = read_kerf(run)
    t = kerf_table(run)
    x = np.asarray(snap0["x"])[:, :2]
    m = particle_groups(snap0)
    solid = m["main"] & ~fluid_particles(snap0, materials)
    pts = x[solid] if solid.any() else x[m["main"]] if m["main"].any() else x
    s0 = k["surface0"] if k is not None else math.nan
    if not math.isfinite(s0):
        s0 = float(pts[:, 1].max()) + 0.5 * dx if len(pts) else 0.0
    if k is not None and len(k["centres"]):
        tx0, tx1 = float(np.min(k["centres"])), float(np.max(k["centres"]))
    else:
        tx0, tx1 = (float(pts[:, 0].min()), float(pts[:, 0].max())) if len(pts) else (-1.0, 1.0)
    centre = 0.5 * (tx0 + tx1)
    half = 0.6 * 0.5 * (tx1 - tx0)
    depth = 0.0
    if t is not None:
        if "top_width" in t and np.isfinite(t["top_width"]).any() and np.nanmax(t["top_width"]) > 0:
            half = float(np.nanmax(t["top_width"]))
        if "depth" in t and np.isfinite(t["depth"]).any():
            depth = max(float(np.nanmax(t["depth"])), 0.0)
            if "x_deepest" in t and depth > 0:
                cut = np.asarray(t["depth"]) > 0
                centre = float(np.nanmedian(np.asarray(t["x_deepest"])[cut]))
    half = max(half, 4 * dx)
    depth = depth if depth > 0 else 0.3 * half
    margin = max(0.15 * half, 2 * dx)
    return ((centre - half, centre + half), (s0 - 1.5 * depth - margin, s0 + margin)), s0


def plot_layouts(runs, labels=None, at_removed_area=None, color: str = "damage", n_rows: int = 3, fig=None,
                 panel_size=None, window=None, snapshots=None):
    """Several runs side by side: one column per run (RunData or paths), one row per instant.

    at_removed_area  list of kerf removed-area levels [m²]: row r shows, for each run, the snapshot whose
                     removed area is closest to level r (runs compared at equal removal, not equal time);
                     default: ``n_rows`` equal fractions (1/n, ..., 1) of each run's end time.
    Each panel is zoomed on the target's top around the kerf (x within ± the largest top width, else 0.6 of the
    target's half width; y from surface0 - 1.5 x the largest depth - a margin to surface0 + a margin) and
    titled with its label, time and removed area. Continuous colourings share one colourbar. panel_size:
    (width, height) [in] of a panel (default 3.2 in wide, height from the window's aspect). window:
    ((x0, x1), (y0, y1)) [m], one zoom for every panel (default: each run's own, as above). snapshots: per run,
    the snapshot index of each row (instead of at_removed_area / the time fractions). Returns the Figure.
    """
    check_color(color)
    runs = [as_run(r) for r in runs]
    if not runs:
        raise ValueError("plot_layouts needs at least one run")
    labels = list(labels) if labels is not None else [r.path.stem for r in runs]
    if len(labels) != len(runs):
        raise ValueError(f"{len(labels)} labels for {len(runs)} runs")
    levels = None if at_removed_area is None else list(np.atleast_1d(at_removed_area))
    nr = len(snapshots[0]) if snapshots is not None else len(levels) if levels is not None else n_rows
    columns = []  # (run, label, materials, dx, window)
    for run, label in zip(runs, labels):
        materials = materials_of(run)
        snap0 = run.snapshot(0)
        dx = particle_spacing(run, snap0)
        own = target_region(run, snap0, materials, dx)[0] if window is None else window
        columns.append((run, label, materials, dx, own))
    if fig is None:
        import matplotlib.pyplot as plt

        aspect = max((w[1][1] - w[1][0]) / (w[0][1] - w[0][0]) for *_, w in columns)
        width = panel_size[0] if panel_size is not None else 3.2
        height = panel_size[1] if panel_size is not None else float(np.clip(width * aspect + 0.9, 1.5, 6.0))
        fig = plt.figure(figsize=(width * len(runs) + 1.2, height * nr + 0.3), layout="constrained")
    axes = fig.subplots(nr, len(runs), squeeze=False)
    panels = []  # (ax, snap, time, area, materials, dx, window, label)
    for c, (run, label, materials, dx, window) in enumerate(columns):
        areas = snapshot_removed_area(run)
        if snapshots is not None:
            picks = list(snapshots[c])
        elif levels is not None:
            if areas is None:
                raise KerfDataMissing(f"at_removed_area needs the kerf table of {run.path}")
            if not np.isfinite(areas).any():
                raise KerfDataMissing(f"at_removed_area: the kerf table of {run.path} has no finite removed_area")
            picks = pick_closest(areas, levels)
        else:
            picks = pick_closest(run.times, np.asarray(run.times[-1]) * np.arange(1, nr + 1) / nr)
        for r, i in enumerate(picks):
            snap = run.snapshot(i)
            if FIELD[color] not in snap:
                raise ValueError(f"color {color!r} needs the field {FIELD[color]!r}, which {run.path} lacks; "
                                 f"available: {', '.join(available_colors(snap))}")
            area = float(areas[i]) if areas is not None else math.nan
            panels.append((axes[r, c], snap, float(run.times[i]), area, materials, dx, window, label))
    clim = None
    if color != "material":
        vals = [colour_values(p[1], color, particle_groups(p[1], p[6])["main"], p[4])[0] for p in panels]
        clim = clim_of(color, np.concatenate(vals) if vals else np.zeros(0))
    span = max(max(p[6][0][1] - p[6][0][0], p[6][1][1] - p[6][1][0]) for p in panels)
    unit = length_unit(span)
    ascale, aunit = area_unit(max((abs(p[3]) for p in panels if math.isfinite(p[3])), default=0.0))
    mappable, handles = None, {}
    for ax, snap, time, area, materials, dx, window, label in panels:
        a = f", A = {area * ascale:.4g} {aunit}" if math.isfinite(area) else ""
        m, h = draw_snapshot(ax, snap, time, materials, color, dx, window=window, colorbar=False, clim=clim,
                             legend=False, unit=unit, title=f"{label}\n{fmt_time(time)}{a}")
        handles.update({hd.get_label(): hd for hd in h if hd.get_label() not in handles})
        ax.title.set_fontsize("small")
        if ax.get_subplotspec().colspan.start > 0:
            ax.set_ylabel("")
        if ax.get_subplotspec().rowspan.stop < nr:
            ax.set_xlabel("")
        mappable = m if m is not None else mappable
    if mappable is not None:
        add_colorbar(fig, mappable, color, clim, ax=axes.ravel().tolist(), shrink=0.8)
    if handles:
        constrained = isinstance(fig.get_layout_engine(), ConstrainedLayoutEngine)
        fig.legend(handles=list(handles.values()), loc="outside right upper" if constrained else "upper right",
                   fontsize="small")
    return fig
