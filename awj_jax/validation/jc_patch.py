"""Johnson-Cook stress path of a homogeneous patch driven at a constant rate (docs/references.md, JC at one point).

Two cases on the built-in scene ``jc-patch`` (a square Ti-6Al-4V patch, plane strain):

* ``jc-uniaxial-strain``: L = [[0, 0], [0, -r]] (compression along y at the rate r = case.uniaxial_rate,
  eps_xx = eps_zz = 0) up to the logarithmic strain case.uniaxial_strain = r t_end;
* ``jc-simple-shear``: L = [[0, g], [0, 0]] (g = case.shear_rate) up to gamma = case.shear_strain = g t_end.

Driver (:mod:`awj_jax.validation.jc_patch_driver`): the patch follows the prescribed affine motion
x = x_c + F(t) X, v = L (x - x_c); everything else is the SPH code path of a step. The case takes case.steps
equal steps of dt = t_end / steps (the result hardly depends on it: the worst error is the same to 1e-5
for 100 to 1000 steps). ``wall_s`` is the time of the drive call, compilation included when the shapes
and precision are new to the process.

Reference (:mod:`awj_jax.validation.jc_reference`): the same J2 / Johnson-Cook model (Jaumann rate,
overstress form of the JC rate term, adiabatic heating) for the homogeneous motion, integrated as a stiff
ODE with Radau IIA, independent of :mod:`awj_jax.physics`; the closed-form JC curve at the rigid-plastic
rate is reported alongside.

Measured: the mean over interior particles (>= 3h from the deformed patch edge at every step: their
kernel support is full, and so is most of that of their neighbours, whose continuity densities set
the volumes m_j / rho_j in the velocity gradient) of the von Mises stress and of the
stress difference sigma_yy - sigma_xx = S_yy - S_xx (uniaxial strain) or the shear stress S_xy (shear),
at 10 equally spaced strain levels up to the final strain.

Metric: the largest relative error, over the quantities above and the strain levels of the plastic
part of the path (levels past twice the strain of first yield), tolerance 1 % (the issue).

What limits the agreement: the uncorrected SPH gradient of a linear field on the square lattice,
sum_j V_j (x_j - x_i) (x) grad_i W_ij = 1.0105 I at h = 1.3 dx (cubic spline), off-diagonal terms up
to ~1 % on the sheared lattice. The elastic part of the path is therefore ~1.1 % stiff (listed in
the details as ``elastic_check``, not part of the metric); on the plastic part the stress sits on the
yield surface and only the ~1 % excess plastic strain (hardening, heating) shows: 0.09 % (uniaxial
strain) and 0.22 % (shear) at the defaults, float32 and float64 alike. With
``--set numerics.gradient_correction=true`` (exact gradient of a linear field) the errors fall to
5e-5 and 1.5e-4, the rest being the SPH continuity density (up to 0.15 % off mid-path, so slightly
different heating rho cp).
"""

from __future__ import annotations

import math
import time

import jax
import jax.numpy as jnp
import numpy as np

from awj_jax.config import load_scene
from awj_jax.materials import resolve
from awj_jax.schema import ConfigError
from awj_jax.simulate import prepare
from awj_jax.validation import Case, CaseResult
from awj_jax.validation.jc_patch_driver import deformation_gradient, drive, path_neighbours, velocity_gradient
from awj_jax.validation.jc_reference import reference_path, rigid_plastic_curve

TOLERANCE = 0.01
SCENE = "jc-patch"
SAMPLES = 10  # strain levels compared along the path
INTERIOR_H = 3.0  # interior particles: at least this many h from the deformed patch edge
MIN_STEPS = 50
CASE_KEYS = ("uniaxial_rate", "uniaxial_strain", "shear_rate", "shear_strain", "steps")


def _case_params(scene, kind):
    """(rate [1/s], final strain, steps) of the case, checked; ConfigError naming the field otherwise."""
    unknown = sorted(set(scene.case) - set(CASE_KEYS))
    if unknown:
        import difflib

        hints = [f"{k!r}" + (f" (did you mean {c[0]!r}?)" if (c := difflib.get_close_matches(k, CASE_KEYS, 1))
                             else "") for k in unknown]
        raise ConfigError(f"case: unknown key(s) {', '.join(hints)}; the jc-patch cases take {', '.join(CASE_KEYS)}")
    missing = [k for k in CASE_KEYS if k not in scene.case]
    if missing:
        raise ConfigError(f"case: missing key(s) {', '.join(missing)} (the jc-patch scene defines them)")
    get = {k: float(scene.case[k]) for k in CASE_KEYS}
    rate_key, strain_key = ("uniaxial_rate", "uniaxial_strain") if kind == "uniaxial" else ("shear_rate",
                                                                                           "shear_strain")
    rate, strain = get[rate_key], get[strain_key]
    if not rate > 0.0:
        what = "the compressive rate -L_yy" if kind == "uniaxial" else "the shear rate L_xy"
        raise ConfigError(f"case.{rate_key} = {rate:g} must be > 0 ({what} [1/s])")
    if not strain > 0.0:
        raise ConfigError(f"case.{strain_key} = {strain:g} must be > 0")
    if kind == "uniaxial" and strain > 0.7:
        raise ConfigError(f"case.uniaxial_strain = {strain:g} must be <= 0.7 (logarithmic strain; the patch "
                          "height shrinks by exp(-strain) and the interior would hold no particle)")
    steps = get["steps"]
    if steps != int(steps) or steps < MIN_STEPS:
        raise ConfigError(f"case.steps = {steps:g} must be an integer >= {MIN_STEPS}")
    return rate, strain, int(steps), (rate_key, strain_key)


def _patch(scene):
    blocks = scene.blocks
    if len(blocks) != 1 or blocks[0].role != "solid" or blocks[0].shape != "rectangle":
        raise ConfigError("jc-patch needs exactly one block, a rectangle with role = 'solid'")
    (material,) = resolve([blocks[0].material], scene.materials)
    if material.strength != "johnson-cook":
        raise ConfigError(f"blocks[0].material {material.name!r} has strength = {material.strength!r}; the "
                          "jc-patch cases need 'johnson-cook'")
    if not material.jc_c > 0.0:
        raise ConfigError(f"material {material.name!r}: jc_c = {material.jc_c:g} must be > 0 for these cases "
                          "(the reference inverts the JC rate term into an overstress law)")
    if material.failure != "none":
        raise ConfigError(f"material {material.name!r}: failure = {material.failure!r}; the reference JC curve "
                          "has no damage, set failure = 'none'")
    if scene.domain.geometry != "plane-strain" or scene.domain.periodic_x or scene.domain.periodic_y \
            or any(scene.domain.mirror_planes):
        raise ConfigError("jc-patch needs a plane-strain domain without periodic axes or mirror planes")
    return blocks[0], material


def _interior(X, F_seq, half, h):
    """Indices of particles >= INTERIOR_H h from every edge of the deformed patch at every step.

    X (N, 2) positions relative to the centre in the reference configuration; half (2,) half sizes [m].
    The image of the edge X = +-a lies at distance |X -+ a| |det F| / |F e_y| from F X (and likewise
    for the edges Y = +-b).
    """
    det = np.abs(np.linalg.det(F_seq))
    ey = np.linalg.norm(F_seq[:, :, 1], axis=1)
    ex = np.linalg.norm(F_seq[:, :, 0], axis=1)
    dist_x = (half[0] - np.abs(X[:, 0]))[:, None] * (det / ey)[None, :]
    dist_y = (half[1] - np.abs(X[:, 1]))[:, None] * (det / ex)[None, :]
    d = np.minimum(dist_x.min(axis=1), dist_y.min(axis=1))
    return np.nonzero(d >= INTERIOR_H * h)[0]


def simulate(kind: str, overrides=()):
    """Run one driven patch. Returns a dict with the scene, material, history and reference."""
    scene, _ = load_scene(SCENE, overrides)
    rate, strain, steps, keys = _case_params(scene, kind)
    block, material = _patch(scene)
    t_end = strain / rate
    dt = t_end / steps
    times = dt * np.arange(1, steps + 1)
    L = velocity_gradient(kind, rate)
    F_seq = deformation_gradient(kind, rate, times)

    prep = prepare(scene)
    built = prep.built
    parts0 = built.particles
    origin = np.asarray(built.origin)
    centre = 0.5 * (np.asarray(block.lower) + np.asarray(block.upper)) - origin  # state frame
    X = np.asarray(parts0.x, dtype=np.float64) - centre
    half = 0.5 * (np.asarray(block.upper) - np.asarray(block.lower))

    # The deformed patch must stay inside the domain (outside it, a particle of a real run is outflow).
    corners = np.array([[sx * half[0], sy * half[1]] for sx in (-1, 1) for sy in (-1, 1)])
    moved = centre + np.einsum("tij,cj->tci", F_seq, corners)
    box = np.asarray(scene.domain.size)
    if moved.min() < 0.0 or np.any(moved > box):
        raise ConfigError(f"case.{keys[1]} = {strain:g}: the deformed patch leaves the domain "
                          f"[{scene.domain.lower}, {scene.domain.upper}]; widen domain.lower/upper")
    interior = _interior(X, np.concatenate([np.eye(2)[None], F_seq]), half, scene.h)
    if len(interior) == 0:
        raise ConfigError(f"blocks[0] holds no particle >= {INTERIOR_H:g} h from the edge at case.{keys[1]} = "
                          f"{strain:g}; enlarge the patch (blocks[0].lower/upper) or lower the strain")

    dtype = parts0.x.dtype
    model, params = built.model, built.params
    F_all = np.concatenate([np.eye(2)[None], F_seq])
    idx = path_neighbours(X, F_all, model.cutoff)
    mask = np.zeros(len(X), dtype=bool)
    mask[interior] = True
    t0 = time.perf_counter()
    _, hist = drive(model, params, parts0, jnp.asarray(idx, jnp.int32), jnp.asarray(L, dtype),
                    jnp.asarray(F_seq, dtype), jnp.asarray(X, dtype), jnp.asarray(centre, dtype),
                    jnp.asarray(dt, dtype), jnp.asarray(mask))
    jax.block_until_ready(hist)
    wall = time.perf_counter() - t0
    hist = {k: np.asarray(v, dtype=np.float64) for k, v in hist.items()}
    t_ref = time.perf_counter()
    ref = reference_path(material, L, times)
    ref_s = time.perf_counter() - t_ref
    return {"scene": scene, "material": material, "kind": kind, "rate": rate, "strain": strain, "steps": steps,
            "dt": dt, "times": times, "hist": hist, "ref": ref, "interior": interior, "particles": int(parts0.n),
            "wall_s": wall, "reference_s": ref_s, "keys": keys}


def _component(kind, S):
    """The case's second quantity from deviators: S (k, 4) in the (xx, yy, xy, zz) layout or (k, 3, 3)."""
    if S.ndim == 3:
        xx, yy, xy = S[:, 0, 0], S[:, 1, 1], S[:, 0, 1]
    else:
        xx, yy, xy = S[:, 0], S[:, 1], S[:, 2]
    return yy - xx if kind == "uniaxial" else xy


def evaluate(sim) -> CaseResult:
    """Compare the driven run with the reference at the sampled strain levels (module docstring)."""
    kind, hist, ref, material = sim["kind"], sim["hist"], sim["ref"], sim["material"]
    steps, rate = sim["steps"], sim["rate"]
    strain_at = rate * sim["times"]
    plastic_steps = np.nonzero(ref["eps_p"] > 0.0)[0]
    if len(plastic_steps) == 0:
        raise ConfigError(f"case.{sim['keys'][1]} = {sim['strain']:g} stays elastic: no plastic part to compare")
    first_yield = strain_at[plastic_steps[0]]
    samples = [int(round(k * steps / SAMPLES)) - 1 for k in range(1, SAMPLES + 1)]
    comp_name = "sigma_yy - sigma_xx" if kind == "uniaxial" else "S_xy"
    comp_m = _component(kind, hist["S"])
    comp_r = _component(kind, ref["S"])
    levels, worst = [], None
    for i in samples:
        e_seq = abs(hist["seq"][i] / ref["seq"][i] - 1.0)
        e_comp = abs(comp_m[i] / comp_r[i] - 1.0)
        plastic = strain_at[i] >= 2.0 * first_yield
        levels.append({"strain": float(strain_at[i]), "plastic": bool(plastic),
                       "von_mises_Pa": float(hist["seq"][i]), "von_mises_ref_Pa": float(ref["seq"][i]),
                       "von_mises_err": float(e_seq), "component_Pa": float(comp_m[i]),
                       "component_ref_Pa": float(comp_r[i]), "component_err": float(e_comp),
                       "eps_p": float(hist["eps_p"][i]), "eps_p_ref": float(ref["eps_p"][i]),
                       "T_K": float(hist["T"][i]), "T_ref_K": float(ref["T"][i])})
        if plastic:
            for name, m, r, e in (("von Mises stress", hist["seq"][i], ref["seq"][i], e_seq),
                                  (comp_name, comp_m[i], comp_r[i], e_comp)):
                if worst is None or e > worst[3]:
                    worst = (name, m, r, e, strain_at[i])
    if worst is None:
        raise ConfigError(f"case.{sim['keys'][1]} = {sim['strain']:g} is below twice the strain of first yield "
                          f"({first_yield:.3g}): no plastic part to compare")
    # Elastic part (details only): half the strain of first yield, if a step lands there.
    el = int(np.searchsorted(strain_at, 0.5 * first_yield))
    elastic = None
    if strain_at[el] < first_yield:
        elastic = {"strain": float(strain_at[el]), "von_mises_Pa": float(hist["seq"][el]),
                   "von_mises_ref_Pa": float(ref["seq"][el]),
                   "von_mises_err": float(abs(hist["seq"][el] / ref["seq"][el] - 1.0))}
    plastic_rate = (2.0 / 3.0) * rate if kind == "uniaxial" else rate / math.sqrt(3.0)
    end = -1
    closed = float(rigid_plastic_curve(material, ref["eps_p"][end], plastic_rate, ref["T"][end]))
    all_plastic = strain_at >= 2.0 * first_yield
    path_err = np.abs(hist["seq"][all_plastic] / ref["seq"][all_plastic] - 1.0)
    name, m, r, _, at = worst
    label = "uniaxial strain" if kind == "uniaxial" else "simple shear"
    strain_name = "log strain" if kind == "uniaxial" else "gamma"
    details = {
        "precision": sim["scene"].discretisation.precision, "dx_m": sim["scene"].discretisation.dx,
        "h_m": sim["scene"].h, "gradient_correction": sim["scene"].numerics.gradient_correction,
        "rate_1_s": rate, "final_strain": sim["strain"], "dt_s": sim["dt"], "interior_particles": len(sim["interior"]),
        "first_yield_strain": float(first_yield), "worst_quantity": name, "worst_strain": float(at),
        "end_von_mises_Pa": float(hist["seq"][end]), "end_von_mises_ref_Pa": float(ref["seq"][end]),
        "end_von_mises_err": float(abs(hist["seq"][end] / ref["seq"][end] - 1.0)),
        "end_component": comp_name, "end_component_Pa": float(comp_m[end]), "end_component_ref_Pa": float(comp_r[end]),
        "end_component_err": float(abs(comp_m[end] / comp_r[end] - 1.0)),
        "end_closed_form_jc_Pa": closed, "closed_form_plastic_rate_1_s": plastic_rate,
        "end_eps_p": float(hist["eps_p"][end]), "end_eps_p_ref": float(ref["eps_p"][end]),
        "end_T_K": float(hist["T"][end]), "end_T_ref_K": float(ref["T"][end]),
        "end_rho": float(hist["rho"][end]), "end_rho_ref": float(ref["rho"][end]),
        "end_interior_von_mises_spread": float((hist["seq_max"][end] - hist["seq_min"][end]) / hist["seq"][end]),
        "max_err_all_plastic_steps": float(path_err.max()),
        "n_failed": int(hist["n_failed"][end]), "elastic_check": elastic, "levels": levels,
        "reference_s": sim["reference_s"],
    }
    return CaseResult.compare(
        f"jc-{'uniaxial-strain' if kind == 'uniaxial' else 'simple-shear'}",
        f"{label} at {rate:.3g}/s: worst {name} on the plastic path ({strain_name} {at:.3g})",
        m, r, TOLERANCE, particles=sim["particles"], steps=steps, wall_s=sim["wall_s"], units="Pa",
        reference_source="J2 Jaumann hypoelasticity + Johnson-Cook (overstress form) with adiabatic heating, "
                         "homogeneous motion, Radau ODE (Johnson & Cook 1983; docs/references.md)",
        details=details)


def run_uniaxial(overrides=()) -> CaseResult:
    return evaluate(simulate("uniaxial", overrides))


def run_shear(overrides=()) -> CaseResult:
    return evaluate(simulate("shear", overrides))


UNIAXIAL = Case("jc-uniaxial-strain", "driven Ti-6Al-4V patch in uniaxial strain: stress path vs Johnson-Cook "
                "(J2, Jaumann, adiabatic) reference", run_uniaxial)
SHEAR = Case("jc-simple-shear", "driven Ti-6Al-4V patch in simple shear: stress path vs Johnson-Cook "
             "(J2, Jaumann, adiabatic) reference", run_shear)
