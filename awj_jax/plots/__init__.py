"""Figures of a run file (matplotlib; works headless, no display needed).

Data are SI; the axes use human units (lengths in mm or µm by magnitude, times in µs, stresses in MPa or GPa).

* :func:`plot_snapshot`       particles of one snapshot coloured by material, damage, pressure or von Mises stress
* :func:`plot_kerf_profiles`  the target surface profile of every snapshot, coloured by time
* :func:`plot_depth`          kerf depth and removed area against time
* :func:`plot_layouts`        several runs side by side (columns) at a few instants (rows), zoomed on the kerf
* :func:`plot_run`            writes the PNGs of one run file (used by ``awj plot``)

Modules: :mod:`~awj_jax.plots.read` (materials, particle spacing and kerf data of a run file),
:mod:`~awj_jax.plots.classify` (particle groups, fluid rows), :mod:`~awj_jax.plots.style` (colours, units),
:mod:`~awj_jax.plots.particles` (one snapshot), :mod:`~awj_jax.plots.kerf`, :mod:`~awj_jax.plots.layouts`,
:mod:`~awj_jax.plots.write` (the PNG files).

Which material is a fluid (drawn light blue, pale for damage and von Mises stress) comes from the run
file's material record (:mod:`awj_jax.material_record`); a file of format < 2 has it guessed from its
stored scene TOML (:func:`~awj_jax.plots.read.materials_of`).

Kerf data (optional): the HDF5 group ``/kerf`` and the table ``tables/kerf``. Functions that need them
raise :class:`KerfDataMissing` (a ValueError) without them; :func:`plot_run` skips the kerf figures.
"""

from awj_jax.plots.kerf import plot_depth, plot_kerf_profiles
from awj_jax.plots.layouts import pick_closest, plot_layouts
from awj_jax.plots.particles import plot_snapshot
from awj_jax.plots.read import (
    KerfDataMissing,
    kerf_table,
    material_names,
    materials_of,
    particle_spacing,
    read_kerf,
    snapshot_removed_area,
)
from awj_jax.plots.style import COLORS, available_colors
from awj_jax.plots.write import plot_run

__all__ = ["COLORS", "KerfDataMissing", "available_colors", "kerf_table", "material_names", "materials_of",
           "particle_spacing", "pick_closest", "plot_depth", "plot_kerf_profiles", "plot_layouts", "plot_run",
           "plot_snapshot", "read_kerf", "snapshot_removed_area"]
