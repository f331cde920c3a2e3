"""Colours, colourings and axis units of the figures (data are SI; axes in human units)."""

from __future__ import annotations

COLORS = ("material", "damage", "pressure", "von_mises")
FIELD = {"material": "mat", "damage": "damage", "pressure": "p", "von_mises": "von_mises"}  # colouring -> field
SOLID_ONLY = {"damage", "von_mises"}  # fluid particles are drawn pale for these
CMAP = {"damage": "YlOrRd", "pressure": "RdBu_r", "von_mises": "viridis"}
SOLID_PALETTE = ("#d95f02", "#7570b3", "#1b9e77", "#e7298a", "#66a61e", "#e6ab02", "#a6761d", "#666666")
FLUID_COLOUR = "#9ecae1"
FLUID_PALE = "#e3eef8"
WALL_COLOUR = "#c8c8c8"
FAILED_COLOUR = "#808080"
GRAIN_COLOUR = "black"
DPI = 150


def check_color(color: str) -> None:
    """ValueError unless ``color`` is one of :data:`COLORS`."""
    if color not in COLORS:
        raise ValueError(f"unknown color {color!r}; allowed values: {', '.join(COLORS)}")


def available_colors(snap: dict) -> list[str]:
    """The colourings of COLORS whose field is in the snapshot ``snap``."""
    return [c for c in COLORS if FIELD[c] in snap]


def length_unit(extent: float) -> tuple[float, str]:
    """(scale, name) for lengths spanning ``extent`` [m]: µm below 2 mm, else mm."""
    return (1e6, "µm") if extent < 2e-3 else (1e3, "mm")


def stress_unit(magnitude: float) -> tuple[float, str]:
    """(scale, name) for stresses of ``magnitude`` [Pa]: GPa from 2 GPa, else MPa."""
    return (1e-9, "GPa") if magnitude >= 2e9 else (1e-6, "MPa")


def area_unit(magnitude: float) -> tuple[float, str]:
    """(scale, name) for areas of ``magnitude`` [m²]: µm² below 0.01 mm², else mm²."""
    return (1e12, "µm²") if magnitude < 1e-8 else (1e6, "mm²")


def fmt_time(t: float) -> str:
    """'t = ... µs' for a time ``t`` [s]."""
    return f"t = {t * 1e6:.4g} µs"
