"""Kerf figures of a run: the surface profile of every snapshot, and depth and removed area over time."""

from __future__ import annotations

import math

import matplotlib
import numpy as np
from matplotlib.cm import ScalarMappable
from matplotlib.colors import Normalize

from awj_jax.plots.particles import new_axes
from awj_jax.plots.read import KerfDataMissing, as_run, kerf_table, read_kerf
from awj_jax.plots.style import area_unit, length_unit


def plot_kerf_profiles(run, ax=None, cmap: str = "viridis"):
    """Surface profile y(x) of the intact target at every snapshot (from /kerf), coloured by time (colourbar
    in µs), with the initial surface as a dashed line. Returns the Axes; KerfDataMissing without /kerf."""
    run = as_run(run)
    k = read_kerf(run)
    if k is None:
        raise KerfDataMissing(f"{run.path} has no /kerf group (kerf profiles)")
    ax = new_axes(ax)
    xc, prof, time = np.asarray(k["centres"]), k["profiles"], np.asarray(k["time"], np.float64)
    s0 = k["surface0"]
    finite = prof[np.isfinite(prof)]
    span = max(float(np.ptp(xc)) if len(xc) else 0.0, float(np.ptp(finite)) if len(finite) else 0.0)
    scale, unit = length_unit(span if span > 0 else 1.0)
    t_us = time * 1e6
    norm = Normalize(float(t_us.min()) if len(t_us) else 0.0, float(t_us.max()) if len(t_us) else 1.0)
    if norm.vmin == norm.vmax:
        norm = Normalize(norm.vmin - 0.5, norm.vmax + 0.5)
    cm = matplotlib.colormaps[cmap]
    for row, t in zip(prof, t_us):
        ax.plot(xc * scale, row * scale, color=cm(norm(t)), lw=1.0)
    if math.isfinite(s0):
        ax.axhline(s0 * scale, color="k", ls="--", lw=1.0, label="initial surface")
        ax.legend(loc="lower right", fontsize="small")
    sm = ScalarMappable(norm=norm, cmap=cm)
    ax.figure.colorbar(sm, ax=ax, label="t [µs]")
    ax.set_xlabel(f"x [{unit}]")
    ax.set_ylabel(f"surface height y [{unit}]")
    ax.set_title("kerf profiles")
    return ax


def plot_depth(run, ax=None):
    """Kerf depth [µm] against time [µs] from the kerf table, with the removed area on a twin axis (kept as
    ``ax.right_ax``). Returns the (left) Axes; KerfDataMissing without tables/kerf."""
    run = as_run(run)
    t = kerf_table(run)
    if t is None or "depth" not in t:
        raise KerfDataMissing(f"{run.path} has no kerf table with a depth column (tables/kerf)")
    ax = new_axes(ax)
    t_us = np.asarray(t["time"], np.float64) * 1e6
    lines = ax.plot(t_us, np.asarray(t["depth"]) * 1e6, "C0-", marker=".", label="depth")
    ax.set_xlabel("t [µs]")
    ax.set_ylabel("kerf depth [µm]", color="C0")
    if "removed_area" in t:
        area = np.asarray(t["removed_area"], np.float64)
        fin = area[np.isfinite(area)]
        scale, unit = area_unit(float(np.max(np.abs(fin))) if len(fin) else 0.0)
        ax2 = ax.twinx()
        lines += ax2.plot(t_us, area * scale, "C1--", marker=".", label="removed area")
        ax2.set_ylabel(f"removed area [{unit}]", color="C1")
        ax.right_ax = ax2
    ax.legend(handles=lines, loc="upper left", fontsize="small")
    ax.set_title("kerf depth")
    return ax
