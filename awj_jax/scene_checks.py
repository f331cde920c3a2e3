"""The checks of a scene that reach across its sections: the jet inlet's and the total-Lagrangian solver's.

:class:`~awj_jax.config.Scene` runs them when it is validated (JAX-free, at load time), after each field
has passed its own range checks:

* :func:`check_inflow` -- an ``[inflow]`` the inlet (awj_jax/inflow.py) can feed: its jet, the band of
  :func:`inflow_band` and the grains group laid out in the jet (:func:`inflow_grains`);
* :func:`check_total_lagrangian` -- a scene that numerics.solid_formulation = 'total-lagrangian' can run
  (elastic solids alone).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from awj_jax.lattice import LATTICE_TOL
from awj_jax.materials import resolve
from awj_jax.schema import ConfigError

if TYPE_CHECKING:
    from awj_jax.config import Scene

TOTAL_LAGRANGIAN = "total-lagrangian"


def check_total_lagrangian(scene: Scene) -> None:
    """Raise ConfigError unless ``scene`` can run with numerics.solid_formulation = 'total-lagrangian':
    elastic solids with the linear EOS (no background pressure) in solid or clamp blocks only, plane
    strain, no periodic axes, mirror planes or grains (the formulation has no fluid, walls or contact)."""
    what = "numerics.solid_formulation = 'total-lagrangian'"
    if scene.grains:
        raise ConfigError(f"{what} is for elastic solids alone: the scene has grains (no contact in it)")
    if scene.domain.geometry != "plane-strain":
        raise ConfigError(f"{what} needs domain.geometry = 'plane-strain' (got {scene.domain.geometry!r})")
    if scene.domain.periodic_x or scene.domain.periodic_y or any(scene.domain.mirror_planes):
        raise ConfigError(f"{what} does not support periodic axes or mirror planes (domain.periodic_x/y, "
                          "domain.mirror_x/y)")
    for i, b in enumerate(scene.blocks):
        label = f"blocks[{i}] ({b.name or b.material})"
        if b.role not in ("solid", "clamp"):
            raise ConfigError(f"{what} takes solid and clamp blocks only: {label} has role = {b.role!r} "
                              "(no fluid or walls)")
        (m,) = resolve([b.material], scene.materials)
        if m.strength != "elastic" or m.eos != "linear":
            raise ConfigError(f"{what} needs elastic materials with the linear EOS: {label} material "
                              f"{m.name!r} has strength = {m.strength!r}, eos = {m.eos!r}")
        if m.p_background != 0.0:
            raise ConfigError(f"{what}: {label} material {m.name!r} has p_background = {m.p_background}; "
                              "the hyperelastic solid starts stress-free")


def inflow_band(scene: Scene) -> tuple[tuple[float, float], tuple[float, float]]:
    """(lower, upper) corners [m] of the inlet band of ``scene.inflow``: the jet's width, the top band rows of
    the domain (``InflowSpec.rows``)."""
    jet = next(b for b in scene.blocks if b.name == scene.inflow.jet)
    depth = scene.inflow.rows(scene.discretisation) * scene.discretisation.dx
    top = scene.domain.upper[1]
    return (jet.lower[0], top - depth), (jet.upper[0], top)


def inflow_grains(scene: Scene) -> list[int]:
    """Indices of the ``[[grains]]`` groups laid out in the inflow jet (they keep arriving through the inlet)."""
    if scene.inflow is None:
        return []
    return [i for i, g in enumerate(scene.grains) if g.jet and g.jet == scene.inflow.jet]


def check_inflow(scene: Scene) -> None:
    """ConfigError unless ``scene.inflow`` describes an inlet this code can feed (JAX-free, at load time).

    The jet must be a rectangular fluid block moving along -y that reaches the domain's upper edge, in a
    plane-strain box without mirror planes or a periodic y axis; its band must lie inside it and touch no
    solid, clamp or wall block nor an explicit grain; grains laid out in it need layout = 'random' with a
    concentration (they arrive at that rate), one group at most.
    """
    spec_ = scene.inflow
    names = [b.name for b in scene.blocks]
    what = f"inflow.jet = {spec_.jet!r}"
    if not spec_.jet or spec_.jet not in names:
        raise ConfigError(f"{what} names no block; block names: {', '.join(repr(n) for n in names if n) or 'none'}")
    i_jet = names.index(spec_.jet)
    jet = scene.blocks[i_jet]
    if jet.shape != "rectangle" or jet.role != "fluid":
        raise ConfigError(f"{what} must name a rectangular fluid block (blocks[{i_jet}] is a {jet.shape} with role = "
                          f"{jet.role!r})")
    d = scene.domain
    if d.geometry != "plane-strain" or any(d.mirror_planes) or d.periodic_y:
        raise ConfigError("inflow needs domain.geometry = 'plane-strain' without mirror planes or periodic_y (the "
                          "inlet is the domain's upper edge)")
    vx, vy = jet.velocity
    if vx != 0.0 or not vy < 0.0:
        raise ConfigError(f"{what}: blocks[{i_jet}].velocity = {list(jet.velocity)} m/s; the inlet feeds along -y from "
                          "the domain's upper edge: give velocity = [0, -v_j] with v_j > 0")
    dx = scene.discretisation.dx
    if abs(jet.upper[1] - d.upper[1]) > LATTICE_TOL * dx + 1e-12 * abs(d.upper[1]):
        raise ConfigError(f"{what}: the jet's upper[1] = {jet.upper[1]} m must be the domain's upper edge "
                          f"domain.upper[1] = {d.upper[1]} m (the inlet)")
    (bx0, by0), (bx1, by1) = inflow_band(scene)
    band = f"the inflow band x in [{bx0:.6g}, {bx1:.6g}] m, y in [{by0:.6g}, {by1:.6g}] m"
    rows = spec_.rows(scene.discretisation)
    for k, b in enumerate(scene.blocks):
        if k == i_jet or b.role == "fluid":
            continue
        (lo0, lo1), (hi0, hi1) = b.bounds
        if min(hi0, bx1) - max(lo0, bx0) > 1e-12 and min(hi1, by1) - max(lo1, by0) > 1e-12:
            raise ConfigError(f"{band} ({rows} rows of dx = {dx:.6g} m below the domain's upper edge) overlaps "
                              f"blocks[{k}] ({b.name or b.material}, role = {b.role!r}); the band must hold the jet's "
                              "water only: lower inflow.band_rows or move the block")
    if by0 < jet.lower[1] - LATTICE_TOL * dx:
        raise ConfigError(f"inflow.band_rows = {rows}: {band} reaches below the jet block {spec_.jet!r} (its "
                          f"lower[1] = {jet.lower[1]} m); lower inflow.band_rows or lengthen the jet")
    streams = inflow_grains(scene)
    if len(streams) > 1:
        raise ConfigError(f"grains{streams}: one grains group at most may be laid out in the inflow jet "
                          f"{spec_.jet!r}")
    for i in streams:
        g = scene.grains[i]
        if g.layout != "random" or g.concentration is None or g.count is not None or g.layers is not None:
            raise ConfigError(f"grains[{i}] ({g.label}) in the inflow jet {spec_.jet!r} keeps arriving at its "
                              "concentration: it needs layout = 'random' with concentration (no count, no layers)")
        if g.velocity is not None and tuple(g.velocity) != tuple(jet.velocity):
            raise ConfigError(f"grains[{i}].velocity = {list(g.velocity)}: grains in the inflow jet enter at the "
                              f"jet's velocity {list(jet.velocity)}; leave velocity unset")
    for i, g in enumerate(scene.grains):
        for c in g.centres:
            if bx0 <= c[0] <= bx1 and by0 <= c[1] <= by1:
                raise ConfigError(f"grains[{i}] ({g.label}): an explicit grain at {list(c)} m lies in {band}")
