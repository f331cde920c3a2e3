"""A fit as residuals of the bounded coordinates u: r(u) (R,), loss(u) = 1/2 |r(u)|^2.

For experiment e (the scene with its ``params`` set) and datum d of it, the differentiable rollout
(:func:`awj_jax.differentiable.rollout_fn`) predicts y_d(theta(u)); the residual is

    r_d = sqrt(w_d) (y_d - y_d^measured) / sigma_d          (a vector for a profile),

and a parameter with a Gaussian prior adds (log theta - log prior) / prior_sigma ('log' scale) or
(theta - prior) / prior_sigma ('linear'). All experiments share one compiled rollout: they differ in
traced parameters only (an impact speed is an initial velocity), so changing experiment recompiles nothing:
the experiment's parameter values are an argument of the compiled loss, with a mask that selects its data,
and the host sums the experiments (:meth:`FitProblem.value_and_grad`). Held-out predictions (FIT.toml
``[[predictions]]``) are further observables of the same rollout, with their own parameter values;
:meth:`FitProblem.held_out` gives them with their Jacobian in u (a forward-mode program of their own).
"""

from __future__ import annotations

import dataclasses
import functools
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from awj_jax import observables as obs_lib
from awj_jax.differentiable import RolloutPlan, ensemble_rollout_fn, plan_rollout, rollout_fn
from awj_jax.fitting.data import Measured, unit_scale
from awj_jax.fitting.fem_bar import fem_observable, fem_rollout_fn
from awj_jax.fitting.precheck import check_fit
from awj_jax.fitting.space import Space
from awj_jax.fitting.spec import FitSpec
from awj_jax.params import ParamError, get_param, set_params
from awj_jax.scene import build
from awj_jax.schema import ConfigError

_MODEL_NAME = {"plastic": "Johnson-Cook plasticity", "failing": "failure model", "solid": "strength"}
_MATERIAL_SWITCH = {  # constants that act only when the material has that model
    "plastic": ("jc_a", "jc_b", "jc_n", "jc_c", "jc_m", "eps_dot0", "taylor_quinney"),
    "failing": ("jc_d1", "jc_d2", "jc_d3", "jc_d4", "jc_d5"),
    "solid": ("shear_modulus",),
}
_NUMERIC_SWITCH = {"av_alpha": "artificial_viscosity", "av_beta": "artificial_viscosity",
                   "artificial_stress": "artificial_stress", "artificial_stress_exponent": "artificial_stress",
                   "contact_exponent": "contact", "shifting": "shifting", "density_diffusion": "density_diffusion",
                   "gravity": "has_gravity", "dt": "fixed_dt"}


def check_used(built, path: str) -> None:
    """ConfigError if the parameter at ``path`` exists but has no effect in this scene (not compiled)."""
    try:
        get_param(built.params, path)
    except ParamError as exc:
        raise ConfigError(str(exc)) from None
    head = path.split(".")[0].split("[")[0]
    table, model = built.params.materials, built.model
    if head == "materials":
        name, field = path.split(".")[1], path.split(".")[2].split("[")[0]
        row = table.index(name)
        for flag, fields in _MATERIAL_SWITCH.items():
            if field in fields and not getattr(model.kinds, flag)[row]:
                raise ConfigError(f"parameter {path!r} has no effect: material {name!r} has no "
                                  f"{_MODEL_NAME[flag]} in this scene")
        if field == "viscosity" and not model.viscosity:
            raise ConfigError(f"parameter {path!r} has no effect: the scene has numerics.viscosity = false")
    elif head == "numerics":
        field = path.split(".")[1].split("[")[0]
        flag = _NUMERIC_SWITCH.get(field)
        if flag is not None and not getattr(model, flag):
            raise ConfigError(f"parameter {path!r} has no effect: that term is not compiled in this scene "
                              f"(Model.{flag} is false; set it nonzero in the scene)")
        if field == "contact_stiffness" and (not model.contact or model.contact_moduli):
            raise ConfigError(f"parameter {path!r} has no effect: the scene " + (
                "has no contact" if not model.contact else
                "derives the contact stiffness from its materials; set numerics.contact_stiffness in the scene"))
        if field in ("cfl", "force_factor"):
            raise ConfigError(f"parameter {path!r} chooses the time step, which carries no gradient")


def _observable(name: str, scene, coordinate, origin, at=None):
    """obs(built, state) of a datum: ``name`` (spec.OBSERVABLES) in absolute coordinates."""
    if name == "bar_diameter_at":
        return obs_lib.bar_diameter_at(scene, at - origin[1])
    if name == "bar_length":
        return obs_lib.bar_length(scene)
    if name == "bar_face_diameter":
        return obs_lib.bar_face_diameter(scene)
    if name == "eroded_mass":
        return obs_lib.eroded_mass(scene)
    if name in ("bar_radius", "bar_radius_smooth"):
        make = obs_lib.bar_radius_at if name == "bar_radius" else obs_lib.bar_radius_smooth
        inner = make(scene, np.asarray(coordinate) - origin[1])
        return lambda built, state: inner(built, state) + origin[0]
    # surface_profile / crater_depth: columns across the target
    if name == "surface_profile":
        inner = obs_lib.surface_profile_smooth(scene, np.asarray(coordinate) - origin[0])
        return lambda built, state: inner(built, state) + origin[1]
    raise ConfigError(f"observable {name!r} needs column centres: use surface_profile")


@dataclasses.dataclass
class FitProblem:
    """A loaded fit: scene, parameters, measured data and the differentiable rollout."""

    spec: FitSpec
    scene: object
    built: object
    space: Space
    paths: tuple[str, ...]
    theta0: np.ndarray
    measured: list  # per experiment: list of Measured
    rollout: object
    plan: RolloutPlan
    scatter: list | None = None  # per experiment, per datum: the ensemble's sampling error (set_scatter), or None

    @classmethod
    def load(cls, spec: FitSpec, base: Path, plan: RolloutPlan | None = None, crater_columns=None,
             checked=None) -> FitProblem:
        """``plan``: the rollout's plan (an ensemble's too; default: planned now); ``checked``: the result of
        :func:`~awj_jax.fitting.precheck.check_fit` of ``spec`` (default: checked now, its files read)."""
        if checked is None:
            checked = check_fit(spec, base)  # the JAX-free checks: paths, ranges, data (precheck.py)
        scene = checked.scene
        built = build(scene)
        paths = tuple(p.path for p in spec.parameters)
        for path in paths:
            check_used(built, path)
        for e in spec.experiments:
            for path in e.params:
                check_used(built, path)
        theta0 = np.array([p.initial if p.initial is not None else float(get_param(built.params, p.path))
                           for p in spec.parameters])
        space = Space(lower=tuple(p.lower for p in spec.parameters), upper=tuple(p.upper for p in spec.parameters),
                      log=tuple(p.scale == "log" for p in spec.parameters))
        for p, t in zip(spec.parameters, theta0):
            if not p.lower < t < p.upper:
                raise ConfigError(f"parameter {p.path!r}: its start value {t:g} lies outside ({p.lower:g}, "
                                  f"{p.upper:g}); give initial or widen the bounds")
        origin = built.origin
        measured, observables = [], {}
        for i, e in enumerate(spec.experiments):
            rows = []
            for j, d in enumerate(e.data):
                where = f"experiments[{i}].data[{j}] ({d.observable})"
                m = checked.measured[i][j]
                rows.append(m)
                at = None if d.at is None else d.at * unit_scale(d.units, "length", where)
                if spec.solver == "fem":
                    observables[f"{i}:{j}"] = _fem_observable(d.observable, m.coordinate, at, where)
                elif d.observable == "crater_depth":
                    cols = crater_columns if crater_columns is not None else _columns(scene)
                    observables[f"{i}:{j}"] = obs_lib.crater_depth(scene, cols)
                else:
                    observables[f"{i}:{j}"] = _observable(d.observable, scene, m.coordinate, origin, at)
            measured.append(rows)
        for k, pr in enumerate(spec.predictions):  # held out: observables of the same rollout, no data
            for path in pr.params:
                check_used(built, path)
            for j, d in enumerate(pr.observables):
                where = f"predictions[{k}].observables[{j}] ({d.observable})"
                at = None if d.at is None else d.at * unit_scale(d.units, "length", where)
                if spec.solver == "fem":
                    observables[f"p{k}:{j}"] = _fem_observable(d.observable, None, at, where)
                elif d.observable == "crater_depth":
                    cols = crater_columns if crater_columns is not None else _columns(scene)
                    observables[f"p{k}:{j}"] = obs_lib.crater_depth(scene, cols)
                else:
                    observables[f"p{k}:{j}"] = _observable(d.observable, scene, None, origin, at)
        t_end = spec.t_end or scene.time.t_end
        if spec.solver == "fem":
            try:
                f = fem_rollout_fn(scene, observables, t_end, spec.fem_elements, built=built)
            except ValueError as exc:
                raise ConfigError(f"solver = 'fem': {exc}") from None
            return cls(spec=spec, scene=scene, built=built, space=space, paths=paths, theta0=theta0,
                       measured=measured, rollout=f, plan=f.plan)
        if spec.seeds:
            ens = ensemble_rollout_fn(scene, spec.seeds, observables, t_end=t_end, checkpoint=spec.checkpoint,
                                      plan=plan)
            return cls(spec=spec, scene=scene, built=ens.members[0], space=space, paths=paths, theta0=theta0,
                       measured=measured, rollout=_ensemble_mean(ens), plan=ens.plan)
        if plan is None:
            plans = [plan_rollout(built, t_end, set_params(built.params, {**dict(zip(paths, theta0)), **e.params}))
                     for e in spec.experiments + spec.predictions]
            plan = RolloutPlan(t_end=t_end, n_steps=max(p.n_steps for p in plans), width=max(p.width for p in plans),
                               cell_capacity=max(p.cell_capacity for p in plans),
                               planned_steps=max(p.planned_steps for p in plans))
        f = rollout_fn(scene, observables, t_end=t_end, plan=plan, checkpoint=spec.checkpoint, built=built)
        return cls(spec=spec, scene=scene, built=built, space=space, paths=paths, theta0=theta0,
                   measured=measured, rollout=f, plan=plan)

    @property
    def u0(self) -> np.ndarray:
        return self.space.u(self.theta0)

    # ------------------------------------------------------------------ the experiments as traced inputs
    @functools.cached_property
    def _layout(self):
        """(experiment parameter paths (K,), their values (E, K), data keys in order, per experiment a mask
        over the concatenated residuals of all data)."""
        exp_paths = tuple(sorted({k for e in self.spec.experiments + self.spec.predictions for k in e.params}))
        values = np.array([[e.params[k] if k in e.params else float(get_param(self.built.params, k))
                            for k in exp_paths] for e in self.spec.experiments], float)
        values = values.reshape(len(self.spec.experiments), -1)
        keys, owner, sizes = [], [], []
        for i, e in enumerate(self.spec.experiments):
            for j in range(len(e.data)):
                keys.append((i, j))
                sizes.append(int(np.size(self.measured[i][j].value)))
                owner.append(i)
        masks = np.zeros((len(self.spec.experiments), sum(sizes)))
        start = 0
        for (i, _), n in zip(keys, sizes):
            masks[i, start:start + n] = 1.0
            start += n
        return exp_paths, values, keys, masks

    def _params_at(self, u, vals):
        exp_paths = self._layout[0]
        theta = self.space.theta(u)
        values = {p: theta[k] for k, p in enumerate(self.paths)}
        values.update({p: vals[k] for k, p in enumerate(exp_paths)})
        return set_params(self.built.params, values)

    def _data(self):
        """The measured values, one array per datum in ``_layout`` order: an argument of the compiled programs,
        so that new data (:meth:`set_measured`) run without compiling again."""
        return tuple(jnp.asarray(self.measured[i][j].value) for i, j in self._layout[2])

    def sigmas(self) -> list[list[np.ndarray]]:
        """Per experiment, per datum: the sigma of its residuals (like the datum's value),

            sigma_eff = sqrt(sigma_d^2 + s_d^2),

        sigma_d the datum's own (FIT.toml ``sigma``) and s_d the ensemble's sampling error of the mean
        prediction (:meth:`set_scatter`; 0 without an ensemble): a fit through an ensemble never weighs a
        datum more than the seed scatter of its prediction allows."""
        out = []
        for i, e in enumerate(self.spec.experiments):
            rows = []
            for j in range(len(e.data)):
                m: Measured = self.measured[i][j]
                s = 0.0 if self.scatter is None else np.asarray(self.scatter[i][j], float)
                rows.append(np.broadcast_to(np.sqrt(m.sigma ** 2 + np.square(s)), np.shape(m.value)).astype(float))
            out.append(rows)
        return out

    def _sigmas(self):
        """:meth:`sigmas` raveled, one array per datum in ``_layout`` order: an argument of the compiled
        programs, so that a new scatter (:meth:`set_scatter`) runs without compiling again."""
        sig = self.sigmas()
        return tuple(jnp.asarray(np.ravel(sig[i][j])) for i, j in self._layout[2])

    def seed_scatter(self, u) -> list[list[np.ndarray]] | None:
        """Per experiment, per datum: the standard error of the ensemble-mean prediction at u,
        s_d = std_b(y_b) / sqrt(B) over the B members (ddof 1), from one forward run per experiment; None
        without an ensemble (FIT.toml ``seeds``)."""
        if not self.spec.seeds:
            return None
        _, values, _, _ = self._layout
        out = []
        for i, e in enumerate(self.spec.experiments):
            o = self._predicted(u, values[i])
            out.append([np.asarray(o["sem"][f"{i}:{j}"], float) for j in range(len(e.data))])
        return out

    def set_scatter(self, scatter) -> None:
        """Use ``scatter`` (:meth:`seed_scatter`: per experiment, per datum, like its value; None: none) in the
        residuals' sigma (:meth:`sigmas`)."""
        if scatter is not None:
            for i, e in enumerate(self.spec.experiments):
                for j in range(len(e.data)):
                    s, shape = np.asarray(scatter[i][j], float), np.shape(self.measured[i][j].value)
                    if s.shape != shape or not np.all(np.isfinite(s)) or np.any(s < 0):
                        raise ValueError(f"experiments[{i}].data[{j}]: the scatter must be {shape} values >= 0 "
                                         f"(finite), not {s.shape}")
        self.scatter = scatter

    def _residuals_of(self, out, data, sigmas):
        """(R_data,) residuals sqrt(w) (predicted - measured) / sigma_eff of every datum, from a rollout's
        ``out`` (sigma_eff: :meth:`_sigmas`)."""
        parts = []
        for (i, j), value, sigma in zip(self._layout[2], data, sigmas):
            w = self.spec.experiments[i].data[j].weight
            parts.append(jnp.sqrt(w) * (jnp.ravel(out[f"{i}:{j}"]) - jnp.ravel(value)) / sigma)
        return jnp.concatenate(parts)

    def _data_residuals(self, u, vals, data, sigmas):
        """(R_data,) residuals of every datum of every experiment, with the parameters of one experiment
        (``vals`` (K,)), and the rollout's output (its flags)."""
        out = self.rollout(self._params_at(u, vals))
        return self._residuals_of(out, data, sigmas), {k: out[k] for k in ("overflow", "incomplete", "time")}

    def set_measured(self, experiment: int, datum: int, value) -> None:
        """Replace the measured values of one datum (same shape; its sigma and coordinate stay). The compiled
        programs take the data as an argument, so the next loss or gradient does not compile again (an
        identical-twin study makes its data with :meth:`predictions` of the same problem)."""
        m = self.measured[experiment][datum]
        value = np.asarray(value, float)
        if value.shape != np.shape(m.value) or not np.all(np.isfinite(value)):
            raise ValueError(f"experiments[{experiment}].data[{datum}]: {value.shape} values (finite) are needed "
                             f"in place of {np.shape(m.value)}")
        self.measured[experiment][datum] = dataclasses.replace(m, value=value)

    def _prior_residuals(self, u):
        theta = self.space.theta(jnp.asarray(u))
        parts = []
        for k, p in enumerate(self.spec.parameters):
            if p.prior is not None:
                if p.scale == "log":
                    parts.append(jnp.atleast_1d((jnp.log(theta[k]) - np.log(p.prior)) / p.prior_sigma))
                else:
                    parts.append(jnp.atleast_1d((theta[k] - p.prior) / p.prior_sigma))
        return jnp.concatenate(parts) if parts else jnp.zeros((0,), theta.dtype)

    @functools.cached_property
    def _compiled(self):
        """The compiled programs: the loss and gradient (reverse mode), the residual Jacobian with the residuals
        (forward mode) and the plain rollout ``pred``, whose output also gives the loss and the residuals on
        the host (so a fit compiles three rollouts, not five)."""
        def loss_e(u, vals, mask, data, sigmas):
            r, flags = self._data_residuals(u, vals, data, sigmas)
            return 0.5 * jnp.sum(mask * r * r), flags

        def prior(u):
            r = self._prior_residuals(u)
            return 0.5 * jnp.sum(r * r)

        def res_twice(u, vals, data, sigmas):
            r = self._data_residuals(u, vals, data, sigmas)[0]
            return r, r

        return {"vg": jax.jit(jax.value_and_grad(loss_e, has_aux=True)),
                "prior_vg": jax.jit(jax.value_and_grad(prior)),
                "jac_res": jax.jit(jax.jacfwd(res_twice, has_aux=True)),
                "prior_res": jax.jit(self._prior_residuals), "prior_jac": jax.jit(jax.jacfwd(self._prior_residuals)),
                "pred": jax.jit(lambda u, vals: self.rollout(self._params_at(u, vals)))}

    def _predicted(self, u, vals):
        """The rollout's output for one experiment (``pred``), checked."""
        o = self._compiled["pred"](jnp.asarray(u), jnp.asarray(vals))
        self._check({k: o[k] for k in ("overflow", "incomplete", "time")})
        return o

    def _check(self, flags):
        from awj_jax.differentiable import checked

        checked({k: np.asarray(v) for k, v in flags.items()})

    def value_and_grad(self, u):
        """(loss, gradient (P,)) at u, summed over the experiments (host)."""
        _, values, _, masks = self._layout
        c = self._compiled
        data, sigmas = self._data(), self._sigmas()
        total, grad = c["prior_vg"](jnp.asarray(u))
        for vals, mask in zip(values, masks):
            (v, flags), g = c["vg"](jnp.asarray(u), jnp.asarray(vals), jnp.asarray(mask), data, sigmas)
            self._check(flags)
            total, grad = total + v, grad + g
        return total, grad

    def value(self, u):
        """Loss at u (host): forward runs only (``pred``, with the residuals summed on the host)."""
        _, values, _, masks = self._layout
        total = float(self._compiled["prior_vg"](jnp.asarray(u))[0])
        data, sigmas = self._data(), self._sigmas()
        for vals, mask in zip(values, masks):
            r = np.asarray(self._residuals_of(self._predicted(u, vals), data, sigmas))
            total += 0.5 * float(np.sum(mask * r * r))
        return total

    def loss(self, u):
        return self.value(u)

    def residuals(self, u):
        """(R,) residuals at u: each experiment's own data, then the priors (host)."""
        _, values, _, masks = self._layout
        data, sigmas = self._data(), self._sigmas()
        rows = [np.asarray(self._residuals_of(self._predicted(u, v), data, sigmas))[m > 0]
                for v, m in zip(values, masks)]
        return np.concatenate(rows + [np.asarray(self._compiled["prior_res"](jnp.asarray(u)))])

    def jacobian(self, u):
        """(R, P) d residuals / du at u by forward mode (:meth:`jacobian_and_residuals`)."""
        return self.jacobian_and_residuals(u)[0]

    def jacobian_and_residuals(self, u):
        """((R, P) d residuals / du, (R,) residuals) at u from one compiled forward-mode program (it carries the
        residuals along), run per experiment; then the priors'."""
        _, values, _, masks = self._layout
        c = self._compiled
        data, sigmas = self._data(), self._sigmas()
        js, rs = [], []
        for v, m in zip(values, masks):
            j, r = c["jac_res"](jnp.asarray(u), jnp.asarray(v), data, sigmas)
            js.append(np.asarray(j)[m > 0])
            rs.append(np.asarray(r)[m > 0])
        js.append(np.asarray(c["prior_jac"](jnp.asarray(u))).reshape(-1, len(self.paths)))
        rs.append(np.asarray(c["prior_res"](jnp.asarray(u))))
        return np.concatenate(js), np.concatenate(rs)

    @functools.cached_property
    def _held_out(self):
        """(values (K_pred, len(exp_paths)) of the held-out predictions' parameters, their output keys in order,
        the compiled forward-mode program: (u, vals) -> (d outputs / du (Q, P), (outputs (Q,), flags)))."""
        exp_paths = self._layout[0]
        values = np.array([[pr.params[k] if k in pr.params else float(get_param(self.built.params, k))
                            for k in exp_paths] for pr in self.spec.predictions], float)
        values = values.reshape(len(self.spec.predictions), -1)
        keys = [f"p{k}:{j}" for k, pr in enumerate(self.spec.predictions) for j in range(len(pr.observables))]

        def outputs(u, vals):
            out = self.rollout(self._params_at(u, vals))
            y = jnp.stack([jnp.reshape(out[k], ()) for k in keys])
            return y, (y, {k: out[k] for k in ("overflow", "incomplete", "time")})

        return values, keys, jax.jit(jax.jacfwd(outputs, has_aux=True))

    def held_out(self, u):
        """Per held-out prediction (FIT.toml ``[[predictions]]``): (values (Q_k,), d values / du (Q_k, P)) at u,
        from one compiled forward-mode program (compiled on first use)."""
        if not self.spec.predictions:
            return []
        values, keys, program = self._held_out
        out = []
        for k, pr in enumerate(self.spec.predictions):
            jac, (y, flags) = program(jnp.asarray(u), jnp.asarray(values[k]))
            self._check(flags)
            rows = [keys.index(f"p{k}:{j}") for j in range(len(pr.observables))]
            out.append((np.asarray(y)[rows], np.asarray(jac)[rows]))
        return out

    def predictions(self, u):
        """Predicted value of every datum, per experiment: [[array per datum] per experiment]."""
        _, values, _, _ = self._layout
        out = []
        for i, e in enumerate(self.spec.experiments):
            o = self._predicted(u, values[i])
            out.append([np.asarray(o[f"{i}:{j}"]) for j in range(len(e.data))])
        return out


def _ensemble_mean(ens):
    """A rollout function whose observables are the means over the ensemble's B members (flags: any member),
    with ``sem``: per observable the standard error of that mean, std_b(y_b) / sqrt(B) (ddof 1; 0 for one
    member), held out of differentiation. ``f.member(params, b)``: member b alone (the ensemble's)."""
    flags = ("overflow", "incomplete")
    members = len(ens.members)

    def f(params, dts=None):
        out = ens(params)
        keys = [k for k in out if k not in flags + ("time", "steps", "dt")]
        mean = {k: jnp.mean(out[k], axis=0) for k in keys}
        y = {k: jax.lax.stop_gradient(out[k]) for k in keys}
        sem = {k: (jnp.std(y[k], axis=0, ddof=1) / np.sqrt(members) if members > 1 else jnp.zeros_like(mean[k]))
               for k in keys}
        mean.update({k: jnp.any(out[k]) for k in flags}, time=jnp.min(out["time"]), sem=sem)
        return mean

    f.plan = ens.plan
    f.member = getattr(ens, "member", None)
    return f


def _fem_observable(name: str, coordinate, at, where):
    if name == "bar_diameter_at":
        radius = fem_observable("bar_radius", [at])
        return lambda mesh, s: 2.0 * radius(mesh, s)[0]
    try:
        return fem_observable(name, coordinate)
    except ValueError as exc:
        raise ConfigError(f"{where}: {exc}") from None


def _columns(scene):
    """Column centres (C,) in absolute x across the target's solid blocks, one dx apart."""
    dx = scene.discretisation.dx
    lo = min(b.bounds[0][0] for b in scene.blocks if b.role == "solid")
    hi = max(b.bounds[1][0] for b in scene.blocks if b.role == "solid")
    n = max(1, int(round((hi - lo) / dx)))
    return lo + dx * (np.arange(n) + 0.5) - scene.domain.lower[0]
