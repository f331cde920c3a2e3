"""Johnson-Cook stress path of a homogeneous patch driven at a constant rate (REFERENCE.md, JC at one point).

Two cases on the built-in scene ``jc-patch`` (a square Ti-6Al-4V patch, plane strain):

* ``jc-uniaxial-strain``: L = [[0, 0], [0, -r]] (compression along y at the rate r = case.uniaxial_rate,
  eps_xx = eps_zz = 0) up to the logarithmic strain case.uniaxial_strain = r t_end;
* ``jc-simple-shear``: L = [[0, g], [0, 0]] (g = case.shear_rate) up to gamma = case.shear_strain = g t_end.

Driver
------
The momentum equation is replaced by the prescribed affine motion x(t) = x_c + F(t) (X - x_c) about the
patch centre x_c, F = exp(L t) (diag(1, exp(-r t)) and [[1, g t], [0, 1]]), with v = L (x - x_c) on every
particle. Everything else is the SPH code path of :func:`awj_jax.integrate.step`: per step,

  S, rho, e  += dt/2 * old rates                     (first half kick)
  x, v        = affine motion at t^{n+1}              (instead of the drift with v^{n+1/2})
  predicted   = second half kick with the old rates, then solid.cap_to_yield
  rates       = physics.fluid.rates(predicted)        (SPH velocity gradient -> Jaumann rate dS)
  S, rho, e   = half state + dt/2 * new rates, p and c from the EOS
  S, eps_p, T = solid.end_of_step (exact JC radial return with adiabatic heating)

in one jit-compiled ``lax.scan`` (:func:`drive`). No wave travels (the velocity is imposed), so the
step is not CFL-limited: the case takes case.steps equal steps of dt = t_end / steps (the result
hardly depends on it: the worst error is the same to 1e-5 for 100 to 1000 steps). The neighbour
list is computed once from the known motion: every pair that comes within the kernel support at
some step (:func:`path_neighbours`); pairs outside the support add exactly zero to every SPH sum,
so this is the list a search would give, without a search in the scan. ``wall_s`` is the time of
the drive call, compilation included when the shapes and precision are new to the process.

Measured: the mean over interior particles (>= 3h from the deformed patch edge at every step: their
kernel support is full, and so is most of that of their neighbours, whose continuity densities set
the volumes m_j / rho_j in the velocity gradient) of the von Mises stress and of the
stress difference sigma_yy - sigma_xx = S_yy - S_xx (uniaxial strain) or the shear stress S_xy (shear),
at 10 equally spaced strain levels up to the final strain.

Reference (independent of :mod:`awj_jax.physics`, numpy + scipy's stiff ODE solver)
----------------------------------------------------------------------------------
The same material model for the homogeneous deformation, written as an ODE in 3x3 tensors with
D = sym(L), W = skew(L) (L embedded in 3D, plane strain):

  dS/dt     = 2G (D - tr(D)/3 I) - 2G eps_dot_p (3/2) S / sigma_eq + W S - S W      (Jaumann)
  deps_p/dt = eps_dot_p
  dT/dt     = beta sigma_eq eps_dot_p / (rho cp)                                     (adiabatic)
  drho/dt   = -rho tr(D)

where eps_dot_p follows from the Johnson-Cook flow rule sigma_eq = sigma_y(eps_p, eps_dot_p, T) solved
for the rate (the JC rate term inverted, i.e. an overstress law):

  sigma_st  = (A + B eps_p^n)(1 - T*^m)
  eps_dot_p = eps_dot0 exp((sigma_eq / sigma_st - 1) / C)   if sigma_eq > sigma_st, else 0.

(At sigma_eq = sigma_st the JC rate is anywhere in [0, eps_dot0]; the jump of eps_dot0 = 4e-4 /s is
negligible next to the driven rates.) It is integrated with Radau IIA (rtol 1e-10). In the plastic
range it approaches the closed-form JC curve sigma_y(eps_p, eps_dot_p, T) with the rigid-plastic rate
eps_dot_p = (2/3) r (uniaxial strain) or g / sqrt(3) (shear), which is reported alongside
(:func:`rigid_plastic_curve`). Constants come from the scene's material record, so
``--set materials[0].jc_b=...`` moves the reference with the run.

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

import functools
import math
import time

import jax
import jax.numpy as jnp
import numpy as np

from awj_jax.config import load_scene
from awj_jax.materials import resolve
from awj_jax.physics import fluid
from awj_jax.physics import solid as solid_lib
from awj_jax.pytree import replace
from awj_jax.schema import ConfigError
from awj_jax.simulate import prepare
from awj_jax.validation import Case, CaseResult

TOLERANCE = 0.01
SCENE = "jc-patch"
SAMPLES = 10  # strain levels compared along the path
INTERIOR_H = 3.0  # interior particles: at least this many h from the deformed patch edge
MIN_STEPS = 50
CASE_KEYS = ("uniaxial_rate", "uniaxial_strain", "shear_rate", "shear_strain", "steps")


# ------------------------------------------------------------------------------------------- drive


def velocity_gradient(kind: str, rate: float) -> np.ndarray:
    """In-plane velocity gradient L[i, j] = dv_i/dx_j (2, 2) [1/s] of the drive."""
    if kind == "uniaxial":
        return np.array([[0.0, 0.0], [0.0, -rate]])
    return np.array([[0.0, rate], [0.0, 0.0]])


def deformation_gradient(kind: str, rate: float, t) -> np.ndarray:
    """F(t) = exp(L t), shape t.shape + (2, 2), closed form for the two drives."""
    t = np.asarray(t, dtype=np.float64)
    F = np.zeros(t.shape + (2, 2))
    F[..., 0, 0] = 1.0
    if kind == "uniaxial":
        F[..., 1, 1] = np.exp(-rate * t)
    else:
        F[..., 0, 1] = rate * t
        F[..., 1, 1] = 1.0
    return F


def _kick(parts, rates, half_dt):
    """rho, e and S advanced by half_dt with ``rates`` on moving particles (velocity is prescribed)."""
    m = parts.moving
    sol = parts.solid
    return replace(
        parts,
        rho=jnp.where(m, parts.rho + half_dt * rates.drho, parts.rho),
        e=jnp.where(m, parts.e + half_dt * rates.de, parts.e),
        solid=replace(sol, S=jnp.where(m[:, None], sol.S + half_dt * rates.dS, sol.S)),
    )


def _interior_stats(parts, interior):
    """Per-step record over the interior particles (mask ``interior`` (N,) bool): means and spread."""
    sol = parts.solid
    w = interior.astype(parts.rho.dtype)
    count = jnp.sum(w)

    def mean(a):
        return jnp.sum(w * a) / count

    S = sol.S
    seq = jnp.sqrt(1.5 * (S[:, 0] ** 2 + S[:, 1] ** 2 + S[:, 3] ** 2 + 2.0 * S[:, 2] ** 2))
    big = jnp.asarray(jnp.inf, seq.dtype)
    return {"S": jnp.stack([mean(S[:, k]) for k in range(4)]), "seq": mean(seq),
            "seq_min": jnp.min(jnp.where(interior, seq, big)), "seq_max": jnp.max(jnp.where(interior, seq, -big)),
            "eps_p": mean(sol.eps_p), "T": mean(sol.T), "rho": mean(parts.rho),
            "n_failed": jnp.sum(sol.failed.astype(jnp.int32))}


@functools.partial(jax.jit, static_argnums=0)
def drive(model, params, parts, idx, L, F_seq, X, centre, dt, interior):
    """Run the driven patch through ``F_seq`` (n, 2, 2): one step per deformation gradient.

    parts: Particles at t = 0 (any velocity); idx (N, K) Dense neighbour index valid along the whole
    path (:func:`path_neighbours`); L (2, 2) [1/s]; X (N, 2) [m] initial positions relative to
    ``centre`` (2,) [m] (state frame); dt [s]; interior (N,) bool.
    Returns (Particles at t_end, dict of per-step arrays of the interior).
    """
    L = L.astype(parts.x.dtype)

    def motion(F):
        d = X @ F.T
        return centre + d, d @ L.T  # x = x_c + F X, v = L (x - x_c)

    x0, v0 = motion(jnp.eye(2, dtype=X.dtype))
    materials = params.materials
    rates, parts = fluid.rates(model, params, replace(parts, x=x0, v=v0), idx)

    def body(carry, F):
        parts, rates = carry
        half = _kick(parts, rates, 0.5 * dt)
        x, v = motion(F)
        half = replace(half, x=x, v=v)
        predicted = _kick(half, rates, 0.5 * dt)
        if model.plasticity:
            predicted = solid_lib.cap_to_yield(model.kinds, materials, predicted)
        rates, _ = fluid.rates(model, params, predicted, idx)
        parts = _kick(half, rates, 0.5 * dt)
        p, c = materials.pressure_and_sound_speed(model.kinds, parts.mat, parts.rho, parts.e)
        parts = solid_lib.end_of_step(model, materials, replace(parts, p=p, c=c), dt)
        return (parts, rates), _interior_stats(parts, interior)

    (parts, _), hist = jax.lax.scan(body, (parts, rates), F_seq)
    return parts, hist


def path_neighbours(X, F_seq, cutoff, width_multiple=16):
    """Dense neighbour index (N, K) holding every pair that comes within ``cutoff`` at some step.

    X (N, 2) reference positions [m]; F_seq (n, 2, 2) deformation gradients along the path. Pairs
    beyond the kernel support contribute exactly zero to every SPH sum (their kernel and gradient
    vanish), so this one list serves the whole run and the scan needs no neighbour search. Padding
    entries hold N; K is rounded up to ``width_multiple`` (cases with the same K share one compile).
    """
    from scipy.spatial import cKDTree

    n = len(X)
    s_min = np.linalg.svd(F_seq, compute_uv=False).min()  # |F dX| >= s_min |dX|
    cand = cKDTree(X).query_pairs(cutoff / s_min * (1.0 + 1e-9), output_type="ndarray")
    d = X[cand[:, 0]] - X[cand[:, 1]]
    r2 = np.full(len(cand), np.inf)
    for F in F_seq:
        r2 = np.minimum(r2, np.sum((d @ F.T) ** 2, axis=1))
    cand = cand[r2 < cutoff**2]
    pairs = np.concatenate([cand, cand[:, ::-1]])
    counts = np.bincount(pairs[:, 0], minlength=n)
    k = max(int(counts.max()), 1)
    k = -(-k // width_multiple) * width_multiple
    idx = np.full((n, k), n, dtype=np.int64)
    order = np.argsort(pairs[:, 0], kind="stable")
    pairs = pairs[order]
    start = np.concatenate([[0], np.cumsum(counts)[:-1]])
    slot = np.arange(len(pairs)) - start[pairs[:, 0]]
    idx[pairs[:, 0], slot] = pairs[:, 1]
    return idx


# --------------------------------------------------------------------------------------- reference


def _flow(material):
    """Closures (static_stress(eps_p, T), overstress_rate(seq, eps_p, T)) of the JC constants."""
    A, B, n, C, m = material.jc_a, material.jc_b, material.jc_n, material.jc_c, material.jc_m
    t_room, t_melt, eps0 = material.t_room, material.t_melt, material.eps_dot0

    def static_stress(eps_p, T):
        t_star = min(max((T - t_room) / (t_melt - t_room), 0.0), 1.0)
        return (A + B * max(eps_p, 0.0) ** n) * (1.0 - t_star**m)

    def rate(seq, eps_p, T):
        st = static_stress(eps_p, T)
        if st <= 0.0:
            return 0.0 if seq <= 0.0 else math.inf
        if seq <= st:
            return 0.0
        return eps0 * math.exp(min((seq / st - 1.0) / C, 60.0))  # cap: only Newton trial states get there

    return static_stress, rate


def reference_path(material, L2, times):
    """J2 / Johnson-Cook ODE of the module docstring for the homogeneous motion with gradient L2 (2, 2).

    material: :class:`~awj_jax.materials.Material` (Johnson-Cook, C > 0); times (k,) [s], increasing.
    Returns dict of arrays over ``times``: S (k, 3, 3) [Pa], seq (k,) [Pa], eps_p (k,), T (k,) [K],
    rho (k,) [kg/m^3].
    """
    from scipy.integrate import solve_ivp

    G, beta, cp = material.shear_modulus, material.taylor_quinney, material.cp
    L = np.zeros((3, 3))
    L[:2, :2] = L2
    D = 0.5 * (L + L.T)
    W = 0.5 * (L - L.T)
    Dev = D - np.trace(D) / 3.0 * np.eye(3)
    trD = np.trace(D)
    _, rate = _flow(material)
    s_scale = material.jc_a  # stress unit of the state vector

    def rhs(_, y):
        S = y[:9].reshape(3, 3) * s_scale
        eps_p, T, rho = y[9], y[10], y[11]
        seq = math.sqrt(1.5 * float(np.sum(S * S)))
        edp = rate(seq, eps_p, T)
        dS = 2.0 * G * Dev + W @ S - S @ W
        if edp > 0.0:
            dS = dS - 2.0 * G * edp * 1.5 * S / seq
        dT = beta * seq * edp / (rho * cp)
        return np.concatenate([dS.ravel() / s_scale, [edp, dT, -rho * trD]])

    y0 = np.concatenate([np.zeros(9), [0.0, material.t_room, material.rho0]])
    atol = np.concatenate([np.full(9, 1e-12), [1e-13, 1e-9, 1e-9]])
    with np.errstate(over="ignore", invalid="ignore"):  # far-off Newton trial states are rejected by Radau
        sol = solve_ivp(rhs, (0.0, float(times[-1])), y0, method="Radau", t_eval=np.asarray(times, float),
                        rtol=1e-10, atol=atol)
    if not sol.success:
        raise RuntimeError(f"reference ODE failed: {sol.message}")
    y = sol.y.T
    S = y[:, :9].reshape(-1, 3, 3) * s_scale
    S = 0.5 * (S + np.swapaxes(S, 1, 2))
    seq = np.sqrt(1.5 * np.sum(S * S, axis=(1, 2)))
    return {"S": S, "seq": seq, "eps_p": y[:, 9], "T": y[:, 10], "rho": y[:, 11]}


def rigid_plastic_curve(material, eps_p, eps_dot_p, T):
    """Closed-form Johnson-Cook flow stress sigma_y(eps_p, eps_dot_p, T) [Pa] (numpy, scalars or arrays)."""
    t_star = np.clip((np.asarray(T) - material.t_room) / (material.t_melt - material.t_room), 0.0, 1.0)
    rate = 1.0 + material.jc_c * np.log(np.maximum(np.asarray(eps_dot_p) / material.eps_dot0, 1.0))
    return (material.jc_a + material.jc_b * np.asarray(eps_p) ** material.jc_n) * rate * (1.0 - t_star**material.jc_m)


# ------------------------------------------------------------------------------------- the cases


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
            or scene.domain.mirror_x or scene.domain.symmetry_y:
        raise ConfigError("jc-patch needs a plane-strain domain without periodic axes or symmetry planes")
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
                         "homogeneous motion, Radau ODE (REFERENCE.md: JC at one material point)",
        details=details)


def run_uniaxial(overrides=()) -> CaseResult:
    return evaluate(simulate("uniaxial", overrides))


def run_shear(overrides=()) -> CaseResult:
    return evaluate(simulate("shear", overrides))


UNIAXIAL = Case("jc-uniaxial-strain", "driven Ti-6Al-4V patch in uniaxial strain: stress path vs Johnson-Cook "
                "(J2, Jaumann, adiabatic) reference", run_uniaxial)
SHEAR = Case("jc-simple-shear", "driven Ti-6Al-4V patch in simple shear: stress path vs Johnson-Cook "
             "(J2, Jaumann, adiabatic) reference", run_shear)
