"""Elastic wave: speed of a small longitudinal pulse in a Ti-6Al-4V bar in uniaxial strain.

Set-up (scene ``elastic-wave``): a bar periodic along x (so every column is
the same and the problem is 1D), free at both ends in y. At t = 0 a
right-going simple wave is laid on it,

    v_y = A exp(-(y - y0)^2 / (2 w^2)),   eps_yy = -v_y / c_L,
    rho = rho0 / (1 + eps_yy),            m = rho dx^2,
    S_yy = (4 G / 3) eps_yy,              S_xx = S_zz = -(2 G / 3) eps_yy,

so sigma_yy = -p + S_yy = -rho0 c_L v_y (the EOS gives p = -K eps_yy to first
order) and the pulse runs in +y only.

Reference (linear elasticity, uniaxial strain): the P-wave speed

    c_L = sqrt((K + 4 G / 3) / rho0),   K = rho0 c0^2,

of the scene's material (its EOS bulk sound speed c0 and shear modulus G),
recomputed on every run (``Material.longitudinal_speed``).

Measured: the pulse position y_c(t) = centroid of the pulse above half its
peak (weights max(v_y - v_max / 2, 0), continuous in the particle values, so
it does not jump when a particle crosses the threshold), recorded at
``case.samples`` equally spaced times from 0 to t_end; the wave speed is the
least-squares slope of y_c against t.

Choices (documented because they set the error):

* amplitude A = 3 m/s: peak stress rho0 c_L A = 83 MPa, peak von Mises stress
  2 G A / c_L = 40 MPa, far below the Johnson-Cook A = 1060 MPa (the Hugoniot
  elastic limit (K + 4G/3) A_JC / (2 G) is 2.2 GPa), so the bar stays elastic;
  the strain 5e-4 also keeps the Mie-Grueneisen nonlinearity (S1 up / c0) at
  1e-3 %. The pulse is compressive everywhere, so Monaghan's artificial
  stress (tension only) is inactive.
* width w = 10 dx = 7.7 h: the Gaussian's spectrum is negligible beyond
  k w = 3, i.e. k h < 0.4, where the SPH dispersion error of the cubic spline
  is small (w = 5 dx changes the measured speed by about 1 %).
* av_alpha = 0.1, av_beta = 0: the pulse is smooth (no shock); alpha = 1
  acts on the compressing front only and damps the peak by about 6 % per
  100 ns, deforming the pulse (alpha = 0.1: about 1 %).
* the pulse starts 7.5 w from the lower free end and stops 7.5 w from the
  upper one (exp(-28) of the peak at the ends), so no free surface is loaded.
"""

from __future__ import annotations

import difflib

import jax.numpy as jnp
import numpy as np

from awj_jax.config import load_scene
from awj_jax.materials import resolve
from awj_jax.physics.strength import von_mises_np
from awj_jax.pytree import replace
from awj_jax.schema import ConfigError
from awj_jax.simulate import prepare
from awj_jax.validation import Case, CaseResult

TOLERANCE = 0.03
CASE_KEYS = ("amplitude", "pulse_width", "pulse_center", "samples")
MIN_WIDTH_DX = 5.0  # pulse standard deviation in particle spacings (SPH dispersion)
END_CLEARANCE = 6.0  # pulse standard deviations between the pulse and a free end
MAX_HEL_FRACTION = 0.5  # peak stress / Hugoniot elastic limit


def check_case_keys(scene, allowed, case_name: str) -> None:
    """ConfigError for a ``[case]`` key the case does not read (a typo would otherwise be ignored)."""
    for key in scene.case:
        if key not in allowed:
            close = difflib.get_close_matches(key, allowed, n=1)
            hint = f"; did you mean case.{close[0]}?" if close else ""
            raise ConfigError(f"case.{key} is not a parameter of {case_name}{hint} "
                              f"parameters: {', '.join(allowed)}")


def hugoniot_elastic_limit(material) -> float:
    """Hugoniot elastic limit [Pa]: normal stress at first yield in uniaxial strain.

    In uniaxial strain the von Mises stress is 2 G |eps|, so yield (at the
    Johnson-Cook A, zero plastic strain, rate term >= 1 ignored: a lower bound)
    comes at sigma_HEL = (K + 4 G / 3) A / (2 G) = A (1 - nu) / (1 - 2 nu).
    Infinite for strength = 'elastic'.
    """
    if material.strength != "johnson-cook":
        return float("inf")
    m = material.bulk_modulus() + 4.0 * material.shear_modulus / 3.0
    return m * material.jc_a / (2.0 * material.shear_modulus)


def pulse_particles(scene, particles, material, amplitude, width, center):
    """Particles carrying the right-going simple wave of the module docstring."""
    c_l = material.longitudinal_speed()
    x = np.asarray(particles.x, dtype=np.float64)
    y = x[:, 1] + scene.domain.lower[1]
    v = amplitude * np.exp(-0.5 * ((y - center) / width) ** 2)
    eps = -v / c_l
    rho = material.rho0 / (1.0 + eps)
    g = material.shear_modulus
    S = np.zeros((len(y), 4))
    S[:, 0] = S[:, 3] = -(2.0 * g / 3.0) * eps
    S[:, 1] = (4.0 * g / 3.0) * eps
    dt = particles.rho.dtype
    dx = scene.discretisation.dx
    return replace(particles, v=jnp.asarray(np.stack([np.zeros_like(v), v], 1), dt), rho=jnp.asarray(rho, dt),
                   mass=jnp.asarray(rho * dx * dx, dt), solid=replace(particles.solid, S=jnp.asarray(S, dt)))


def pulse_position(y, v) -> tuple[float, float]:
    """(centroid of the pulse above half its peak [m], peak v [m/s]) from particle y (N,) and v_y (N,)."""
    vmax = float(np.max(v))
    w = np.maximum(v - 0.5 * vmax, 0.0)
    return float(np.sum(w * y) / np.sum(w)), vmax


def _setup(overrides):
    scene, _ = load_scene("elastic-wave", overrides)
    check_case_keys(scene, CASE_KEYS, "elastic-wave")
    if len(scene.blocks) != 1 or scene.blocks[0].role != "solid" or scene.blocks[0].shape != "rectangle":
        raise ConfigError("elastic-wave needs exactly one rectangular block with role = 'solid'")
    if not scene.domain.periodic_x or scene.domain.periodic_y:
        raise ConfigError("elastic-wave needs domain.periodic_x = true and periodic_y = false (a bar in "
                          "uniaxial strain with free ends)")
    bar = scene.blocks[0]
    (mat,) = resolve([bar.material], scene.materials)
    amp = scene.case.get("amplitude", 3.0)
    width = scene.case.get("pulse_width", 10.0 * scene.discretisation.dx)
    center = scene.case.get("pulse_center", bar.lower[1] + 7.5 * width)
    samples = scene.case.get("samples", 9)
    c_l = mat.longitudinal_speed()
    hel = hugoniot_elastic_limit(mat)
    peak = mat.rho0 * c_l * amp
    if not amp > 0.0:
        raise ConfigError(f"case.amplitude = {amp} m/s must be > 0 (peak particle velocity of the pulse)")
    if peak > MAX_HEL_FRACTION * hel:
        raise ConfigError(f"case.amplitude = {amp} m/s gives a peak stress {peak / 1e6:.0f} MPa above "
                          f"{MAX_HEL_FRACTION:.0%} of the Hugoniot elastic limit {hel / 1e6:.0f} MPa of "
                          f"{mat.name!r}: the pulse would not stay elastic; use amplitude <= "
                          f"{MAX_HEL_FRACTION * hel / (mat.rho0 * c_l):.3g} m/s")
    if width < MIN_WIDTH_DX * scene.discretisation.dx:
        raise ConfigError(f"case.pulse_width = {width:.3g} m is {width / scene.discretisation.dx:.1f} dx; use >= "
                          f"{MIN_WIDTH_DX:.0f} dx so that SPH dispersion stays small")
    travel = c_l * scene.time.t_end
    lo, hi = bar.lower[1] + END_CLEARANCE * width, bar.upper[1] - END_CLEARANCE * width
    if center < lo or center + travel > hi:
        raise ConfigError(
            f"case.pulse_center = {center:.4g} m with time.t_end = {scene.time.t_end:.3g} s moves the pulse over "
            f"[{center:.4g}, {center + travel:.4g}] m; it must stay within [{lo:.4g}, {hi:.4g}] m "
            f"({END_CLEARANCE:.0f} pulse widths from the bar's free ends)")
    if samples != int(samples) or samples < 3:
        raise ConfigError(f"case.samples = {samples} must be an integer >= 3 (pulse positions in the fit)")
    return scene, mat, amp, width, center, int(samples)


def run(overrides=()) -> CaseResult:
    scene, mat, amp, width, center, samples = _setup(overrides)
    c_ref = mat.longitudinal_speed()
    prep = prepare(scene)
    state, nbrs = prep.start(pulse_particles(scene, prep.built.particles, mat, amp, width, center))
    y0 = scene.domain.lower[1]
    times, positions, peaks = [], [], []
    steps, wall = 0, 0.0
    for k in range(samples):
        if k:
            res = prep.runner.run(state, nbrs, scene.time.t_end * k / (samples - 1))
            state, nbrs = res.state, res.nbrs
            steps += res.steps
            wall += res.wall_s
        parts = state.particles
        yc, vmax = pulse_position(np.asarray(parts.x[:, 1], np.float64) + y0, np.asarray(parts.v[:, 1], np.float64))
        times.append(float(state.time))
        positions.append(yc)
        peaks.append(vmax)
    slope, intercept = np.polyfit(times, positions, 1)
    resid = np.asarray(positions) - (slope * np.asarray(times) + intercept)
    sol = state.particles.solid
    S = np.asarray(sol.S, np.float64)
    vm = von_mises_np(S)
    return CaseResult.compare(
        "elastic-wave", "longitudinal wave speed (uniaxial strain)", float(slope), c_ref, TOLERANCE,
        particles=int(state.particles.n), steps=steps, wall_s=wall, units="m/s",
        reference_source="c_L = sqrt((rho0 c0^2 + 4G/3) / rho0) of the scene's material (linear elasticity)",
        details={"material": mat.name, "amplitude_m_s": amp, "pulse_width_m": width, "pulse_width_dx":
                 width / scene.discretisation.dx, "peak_stress_Pa": mat.rho0 * c_ref * amp,
                 "hugoniot_elastic_limit_Pa": hugoniot_elastic_limit(mat), "bulk_speed_m_s": mat.c0,
                 "times_s": times, "positions_m": positions, "fit_residual_rms_m": float(np.sqrt(np.mean(resid**2))),
                 "peak_velocity_end_over_start": peaks[-1] / peaks[0], "max_von_mises_end_Pa": float(vm.max()),
                 "eps_p_max": float(np.max(np.asarray(sol.eps_p))), "precision": scene.discretisation.precision,
                 "dx_m": scene.discretisation.dx},
    )


CASE = Case("elastic-wave", "small longitudinal pulse in a Ti-6Al-4V bar (uniaxial strain): wave speed vs "
            "sqrt((K + 4G/3)/rho)", run)
