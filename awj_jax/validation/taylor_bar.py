"""Taylor bars on a rigid anvil, axisymmetric (r-z): final length and impact-face diameter.

``taylor-bar-cu-146`` (experiment): OFHC copper, L0 = 25.4 mm, D0 = 7.62 mm, 295 K, 146 m/s;
final length 18.69 mm, impact-face diameter 10.67 mm (Johnson & Cook 1983 test, as tabulated in
the public HighRateExptData collection; docs/references.md).

``taylor-bar-cu-146-fem`` (code to code): the same copper bar against this package's axisymmetric
finite-element solution with the same constants (:mod:`awj_jax.fem`), computed
when the case runs: it tells the SPH discretisation error apart from the Johnson-Cook model's
distance from the test. The finite elements are run with ``FEM_ELEMENTS_ACROSS`` elements across the
radius (converged: 6 and 12 give final lengths 19.80 / 19.81 mm and face diameters 11.99 / 12.08 mm;
the same solver gives the steel bar 26.49 mm and 11.35 mm at 8 elements against DynELA/Abaqus
26.54 / 11.155 mm). Against the test, the finite-element bar is 6.0 % long and its face 13 % wide:
that is the distance of the Johnson-Cook constants (frictionless rigid anvil) from the experiment.

``taylor-bar-42crmo4-287`` (code to code): 42CrMo4 steel, L0 = 32.4 mm, R0 = 3.2 mm, 287 m/s;
final length 26.52-26.56 mm and face diameter 11.15-11.16 mm from axisymmetric FEM (DynELA and
Abaqus; docs/references.md). The reference is the middle of each range. The two cases separate the
numerics (steel against converged FEM with the same constitutive model) from the constitutive
model (copper's JC constants against a test).

Tolerances: 3 % on the length, 5 % on the diameter (issue 3). A case passes only if both hold;
the reported metric is the final length, the diameter and its error are in ``details``.

Simulation: the scene of the case's name (x = r with the axis a mirror line, y = z with the anvil
the mirror plane y = 0: rigid and frictionless). Measured at the end time, when the bar is at
rest, on the intact particles (active, not failed; :func:`awj_jax.observables.bar_extent`, the rule the
fits' bar_length and bar_face_diameter use too): final length = highest particle + dx/2 (the particle's
half-cell), face diameter = 2 (largest radius among the particles of the lowest row + dx/2).
"""

from __future__ import annotations

import dataclasses
import functools
import math

import numpy as np

from awj_jax import fem
from awj_jax.config import load_scene
from awj_jax.materials import resolve
from awj_jax.observables import bar_extent, intact
from awj_jax.schema import ConfigError
from awj_jax.simulate import prepare
from awj_jax.validation import Case, CaseResult

FINAL_LENGTH_MM = 18.69
FACE_DIAMETER_MM = 10.67
LENGTH_TOLERANCE = 0.03
DIAMETER_TOLERANCE = 0.05
SOURCE = ("Johnson & Cook 1983 OFHC copper Taylor test, 146 m/s (HighRateExptData collection; docs/references.md)")


FEM_ELEMENTS_ACROSS = 12


@dataclasses.dataclass(frozen=True)
class TaylorReference:
    """One Taylor bar case: its scene and the reference final length and face diameter [mm]
    (``fem``: none stored, both computed by the finite-element bar of the scene's own constants)."""

    scene: str
    length_mm: float
    diameter_mm: float
    source: str
    dx_hint: str  # resolutions that divide the bar, for the error message
    fem: bool = False
    name: str = ""  # case name (default: the scene's)
    material: str = ""  # run the bar in this library material instead of the scene's
    fem_details: bool = False  # also run the finite-element bar of the same constants (reported in details)

    @property
    def case(self) -> str:
        return self.name or self.scene


COPPER_146 = TaylorReference("taylor-bar-cu-146", FINAL_LENGTH_MM, FACE_DIAMETER_MM, SOURCE,
                             "dx = R0/6, R0/15, R0/30 ... (0.635, 0.254, 0.127 mm) divide both")
COPPER_146_FEM = TaylorReference(
    "taylor-bar-cu-146", math.nan, math.nan,
    f"axisymmetric finite elements (awj_jax.fem), {FEM_ELEMENTS_ACROSS} elements across "
    "the radius, same Johnson-Cook constants and EOS; computed, not stored",
    COPPER_146.dx_hint, fem=True, name="taylor-bar-cu-146-fem")
COPPER_FIT = TaylorReference(
    "taylor-bar-cu-146", FINAL_LENGTH_MM, FACE_DIAMETER_MM,
    SOURCE + "; the bar in copper-ofhc-fit, the constants fitted to this test and the 130 m/s one "
    "(benchmarks/results/fit_copper/fem.json)", COPPER_146.dx_hint, name="taylor-bar-cu-fit",
    material="copper-ofhc-fit", fem_details=True)
STEEL_287 = TaylorReference(
    "taylor-bar-42crmo4-287", 0.5 * (26.52 + 26.56), 0.5 * (11.15 + 11.16),
    "axisymmetric FEM, DynELA and Abaqus: final length 26.52-26.56 mm, face diameter 11.15-11.16 mm "
    "(code to code; docs/references.md)",
    "dx = R0/8, R0/16, R0/32 ... (0.4, 0.2, 0.1 mm) divide both")


def measure(particles, dx: float) -> tuple[float, float]:
    """(final length, face diameter) [m] of the bar in state coordinates (anvil at y = 0, axis at x = 0): the
    one bar rule, :func:`awj_jax.observables.bar_extent` of the intact particles, in float64 on the host (the
    case's scene holds the bar alone)."""
    length, diameter = bar_extent(np.asarray(particles.x, dtype=np.float64), np.asarray(intact(particles)), dx)
    return float(length), float(diameter)


def simulate(overrides=(), ref: TaylorReference = COPPER_146):
    """Run the case's scene; returns (scene, RunResult, length [m], diameter [m])."""
    if ref.material:
        overrides = (f'blocks[0].material="{ref.material}"', *overrides)
    scene, _ = load_scene(ref.scene, overrides)
    if scene.domain.geometry != "axisymmetric" or not scene.domain.mirror_y:
        raise ConfigError(f"{ref.scene} needs domain.geometry = 'axisymmetric' and domain.mirror_y = true "
                          "(the rigid anvil)")
    bars = [b for b in scene.blocks if b.role == "solid"]
    if len(bars) != 1 or bars[0].velocity[0] != 0.0 or bars[0].velocity[1] >= 0.0:
        raise ConfigError(f"{ref.scene} needs one solid block moving towards the anvil: velocity = [0, -V]")
    dx = scene.discretisation.dx
    (r_lo, z_lo), (r_hi, z_hi) = bars[0].lower, bars[0].upper
    for name, size in (("radius", r_hi - r_lo), ("length", z_hi - z_lo)):
        cells = size / dx
        if abs(cells - round(cells)) > 1e-6 * cells:
            raise ConfigError(f"discretisation.dx = {dx:g} m must divide the bar {name} {size:g} m (here "
                              f"{cells:.3f} cells): otherwise the lattice bar is not the measured one; "
                              f"{ref.dx_hint}")
    prep = prepare(scene)
    state, nbrs = prep.start()
    res = prep.run(state, nbrs)
    length, diameter = measure(res.state.particles, scene.discretisation.dx)
    return scene, res, length, diameter


def fem_reference(scene, nr: int = FEM_ELEMENTS_ACROSS):
    """Finite-element (length, diameter) [m] and its FemResult for the bar of an SPH Taylor scene."""
    (bar,) = [b for b in scene.blocks if b.role == "solid"]
    (material,) = resolve([bar.material], scene.materials)
    radius, length = bar.upper[0] - bar.lower[0], bar.upper[1] - bar.lower[1]
    nz = max(1, round(nr * length / radius))
    res = fem.run(material, radius, length, -bar.velocity[1], nr, nz, scene.time.t_end)
    return res.length, res.diameter, res


def run(overrides=(), ref: TaylorReference = COPPER_146) -> CaseResult:
    scene, res, length, diameter = simulate(overrides, ref)
    fem = None
    if ref.fem:
        fem_length, fem_diameter, fem = fem_reference(scene)
        ref = dataclasses.replace(ref, length_mm=1e3 * fem_length, diameter_mm=1e3 * fem_diameter)
    elif ref.fem_details:
        _, _, fem = fem_reference(scene)
    d = res.diagnostics
    parts = res.state.particles
    left = ~np.asarray(parts.active)  # particles thrown out of the box: outside the measurement and energy sums
    mass = np.asarray(parts.mass)
    ke_left = float(d["kinetic"][-1] / d["kinetic"][0])
    energy = d["kinetic"] + d["internal"]
    length_mm, diameter_mm = 1e3 * length, 1e3 * diameter
    diameter_error = diameter_mm / ref.diameter_mm - 1.0  # signed
    metric = (f"final length; face diameter {diameter_mm:.2f} vs {ref.diameter_mm:g} mm, "
              f"{100 * diameter_error:+.1f} % (tol {100 * DIAMETER_TOLERANCE:.0f} %)")
    r = CaseResult.compare(
        ref.case, metric, length_mm, ref.length_mm, LENGTH_TOLERANCE,
        particles=int(res.particles), steps=res.steps, wall_s=res.wall_s, units="mm", reference_source=ref.source)
    r.passed = bool(r.passed and abs(diameter_error) <= DIAMETER_TOLERANCE)
    r.details = {
        # signed relative errors (measured / reference - 1); rel_error is the absolute length error
        "final_length_mm": length_mm, "length_error": length_mm / ref.length_mm - 1.0,
        "length_tolerance": LENGTH_TOLERANCE,
        "face_diameter_mm": diameter_mm, "face_diameter_reference_mm": ref.diameter_mm,
        "diameter_error": diameter_error, "diameter_tolerance": DIAMETER_TOLERANCE,
        "kinetic_energy_left": ke_left,
        "energy_error": float(np.abs(energy - energy[0]).max() / energy[0]),
        "max_plastic_strain": float(np.asarray(parts.solid.eps_p).max()),
        "particles_left_box": int(left.sum()),  # a bar at rest should lose none
        "mass_left_box_fraction": float(mass[left].sum() / mass.sum()),
        "dx_m": scene.discretisation.dx, "precision": scene.discretisation.precision,
    }
    if fem is not None:
        r.details["fem"] = {"final_length_mm": 1e3 * fem.length, "face_diameter_mm": 1e3 * fem.diameter,
                            "elements_across": fem.nr, "elements_along": fem.nz, "steps": fem.steps,
                            "wall_s": fem.wall_s, "energy_error": fem.energy_error,
                            "kinetic_energy_left": fem.kinetic_left, "max_plastic_strain": fem.max_plastic_strain,
                            "lift_off_mm": 1e3 * fem.lift_off}
        r.wall_s += fem.wall_s
    return r


CASE = Case("taylor-bar-cu-146", "axisymmetric OFHC copper Taylor bar at 146 m/s: final length and face diameter "
            "vs Johnson & Cook 1983", run, kind="validation")
COPPER_FEM_CASE = Case("taylor-bar-cu-146-fem", "axisymmetric OFHC copper Taylor bar at 146 m/s: final length "
                       "and face diameter vs finite elements with the same constants", functools.partial(
                           run, ref=COPPER_146_FEM))
FIT_CASE = Case("taylor-bar-cu-fit", "axisymmetric OFHC copper Taylor bar at 146 m/s with the fitted "
                "Johnson-Cook constants (copper-ofhc-fit): final length and face diameter vs Johnson & Cook 1983",
                functools.partial(run, ref=COPPER_FIT), kind="validation")
STEEL_CASE = Case("taylor-bar-42crmo4-287", "axisymmetric 42CrMo4 steel Taylor bar at 287 m/s: final length and "
                  "face diameter vs FEM (DynELA, Abaqus)", functools.partial(run, ref=STEEL_287))
