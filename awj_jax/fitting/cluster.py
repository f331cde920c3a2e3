"""An ensemble fit (FIT.toml ``seeds``) with its members spread over a dask.distributed cluster: one task each.

``awj fit FIT.toml --scheduler local:K | tcp://HOST:PORT`` (the scheduler of ``awj montecarlo``: parsed,
opened and its workers checked by :mod:`awj_jax.montecarlo_dask`). A :class:`ClusterProblem` is the fit's
:class:`~awj_jax.fitting.problem.FitProblem` with every ensemble rollout sent out: each evaluation at u (the
loss, its gradient, the residuals and their Jacobian, the seed scatter, the held-out predictions) is one
task per member, :func:`member_task`, given u and the parameter values of each experiment (or prediction)
as numpy arrays. The worker rolls that member out alone (``ensemble_rollout_fn``'s ``member``: the
ensemble's plan, shipped from the client, and its padding) for every row and returns the observables and
flags, and with ``jacobian`` the observables' Jacobian in u by forward mode. It builds the scene and the
compiled programs once per worker process (kept by a key of the scene, seeds, data coordinates and plan),
so later iterations compile nothing; one program serves every member (its index is traced). Where the
client has the persistent compilation cache (``awj fit``: :mod:`awj_jax.compile_cache`), the workers
enable it too, as Monte Carlo's do.

The client averages the members in seed order as the in-process ensemble mean does (mean, ``sem``, flags
any, time min), and forms from the means the residuals and the loss as :class:`FitProblem` does, the
Jacobian of the residuals sqrt(w) dy/du / sigma, and the gradient J^T (mask r) plus the priors'. The result
equals the in-process one to round-off: the in-process gradient is reverse mode through the vmapped
ensemble, this one forward mode through each member alone.

A task that raises is retried :data:`RETRIES` times; a worker that dies costs its task, which the scheduler
runs again (:data:`~awj_jax.montecarlo_dask.ALLOWED_FAILURES` deaths, as for Monte Carlo): a member's result
depends only on its inputs, so a rerun gives the same numbers. A task that still fails stops the fit with a
one-line error. A fit without ``seeds`` has nothing to spread: :data:`NO_SEEDS`.
"""

from __future__ import annotations

import copy
import dataclasses
import hashlib
import pickle
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from awj_jax.fitting.problem import FitProblem
from awj_jax.fitting.spec import NO_SEEDS
from awj_jax.output_policy import GuardError

RETRIES = 1  # reruns of a member's task that raised
FLAGS = ("overflow", "incomplete", "time")
_KEEP = 2  # problems a worker process keeps built and compiled
_WORKER: dict = {}  # (in a worker process) key -> (problem, compiled member programs)


def _payload(problem: FitProblem, crater_columns=None) -> tuple:
    """What a worker needs to build ``problem``'s ensemble: (spec, resolved scene TOML, the measured data with
    their values zeroed (the worker uses their coordinates and shapes only), plan, crater columns)."""
    from awj_jax.config import resolved_toml

    measured = [[dataclasses.replace(m, value=np.zeros_like(np.asarray(m.value, float))) for m in rows]
                for rows in copy.deepcopy(problem.measured)]
    return problem.spec, resolved_toml(problem.scene), measured, problem.plan, crater_columns


def _worker_problem(key: str, payload: tuple):
    """(problem, programs) of ``payload`` in this process, built and jitted on its first task."""
    hit = _WORKER.get(key)
    if hit is None:
        from awj_jax.fitting.precheck import Checked
        from awj_jax.montecarlo_dask import _scene

        spec, toml, measured, plan, columns = payload
        scene = _scene(toml)
        problem = FitProblem.load(spec, Path("."), plan=plan, crater_columns=columns,
                                  checked=Checked(scene=scene, measured=measured))
        member = problem.rollout.member

        def out(u, vals, b):
            o = member(problem._params_at(u, vals), b)
            return {k: v for k, v in o.items() if k not in ("steps", "dt")}

        def observed(u, vals, b):
            o = out(u, vals, b)
            return {k: v for k, v in o.items() if k not in FLAGS}, o

        while len(_WORKER) >= _KEEP:
            _WORKER.pop(next(iter(_WORKER)))
        hit = _WORKER[key] = (problem, {"out": jax.jit(out), "jac": jax.jit(jax.jacfwd(observed, has_aux=True))})
    return hit


def member_task(key: str, payload: tuple, b: int, u, rows, jacobian: bool, compile_cache: bool = False) -> list[dict]:
    """One task: member ``b`` (an index into the fit's seeds) at u (P,) for each row of ``rows`` (N, K) of
    experiment parameter values. Per row {"y": {observable: array}, "jac": {observable: d y / du} or None,
    "flags": {overflow, incomplete, time}}, numpy arrays. ``compile_cache``: enable the persistent compilation
    cache of :mod:`awj_jax.compile_cache` in this worker (as the client has it), so that a restarted worker
    loads its programs instead of compiling them."""
    from awj_jax import precision

    if compile_cache:
        from awj_jax import compile_cache as cache

        cache.enable()
    from awj_jax.montecarlo_dask import _scene

    with precision.scope(_scene(payload[1]).discretisation.precision):  # (the scene parsed once per process)
        problem, programs = _worker_problem(key, payload)
        u, bi, res = jnp.asarray(u), jnp.asarray(b, jnp.int32), []
        for vals in np.asarray(rows):
            if jacobian:
                jac, o = programs["jac"](u, jnp.asarray(vals), bi)
                jac = {k: np.asarray(v) for k, v in jac.items()}
            else:
                jac, o = None, programs["out"](u, jnp.asarray(vals), bi)
            o = {k: np.asarray(v) for k, v in o.items()}
            res.append({"y": {k: v for k, v in o.items() if k not in FLAGS}, "jac": jac,
                        "flags": {k: o[k] for k in FLAGS}})
    return res


@dataclasses.dataclass
class ClusterProblem(FitProblem):
    """A :class:`FitProblem` whose ensemble rollouts are tasks on ``client``'s cluster (module docstring)."""

    client: object = None
    payload: tuple = ()
    key: str = ""
    retries: int = RETRIES
    task: object = member_task
    compile_cache: bool = False

    @classmethod
    def of(cls, problem: FitProblem, client, crater_columns=None, retries: int = RETRIES, task=member_task,
           compile_cache: bool = False) -> ClusterProblem:
        """``problem`` (loaded in this process, with ``crater_columns``) on ``client``'s cluster; it shares its
        measured data. ``task``: what each task runs (the signature and result of :func:`member_task`);
        ``compile_cache``: its argument. A GuardError (:data:`NO_SEEDS`) without an ensemble."""
        if not problem.spec.seeds:
            raise GuardError(NO_SEEDS)
        payload = _payload(problem, crater_columns)
        key = hashlib.sha256(pickle.dumps(payload)).hexdigest()[:16]
        fields = {f.name: getattr(problem, f.name) for f in dataclasses.fields(FitProblem)}
        return cls(**fields, client=client, payload=payload, key=key, retries=retries, task=task,
                   compile_cache=compile_cache)

    def _members(self, u, rows, jacobian: bool) -> list[tuple[dict, dict | None]]:
        """Per row of ``rows``: (the ensemble's output at u, as the in-process ensemble mean gives it, and the
        mean Jacobian of its observables, or None), from one task per member, averaged in seed order."""
        u, rows = np.asarray(u), np.asarray(rows).reshape(len(rows), -1)
        extra = {"compile_cache": True} if self.compile_cache else {}
        futures = [self.client.submit(self.task, self.key, self.payload, b, u, rows, jacobian, retries=self.retries,
                                      pure=False, **extra) for b in range(len(self.spec.seeds))]
        try:
            done = []
            for b, fut in enumerate(futures):
                try:
                    done.append(fut.result())
                except Exception as exc:  # raised RETRIES + 1 times, or its workers kept dying
                    from awj_jax.montecarlo_dask import _failure

                    raise GuardError(f"--scheduler: the task of member {b} (seed {self.spec.seeds[b]}) failed: "
                                     f"{_failure(exc)[1]}") from None
        finally:
            for fut in futures:
                fut.cancel()
        n, out = len(done), []
        for r in range(len(rows)):
            per = [d[r] for d in done]
            ys = {k: jnp.stack([jnp.asarray(p["y"][k]) for p in per]) for k in per[0]["y"]}
            o = {k: jnp.mean(v, axis=0) for k, v in ys.items()}
            o["sem"] = {k: (jnp.std(v, axis=0, ddof=1) / np.sqrt(n) if n > 1 else jnp.zeros_like(o[k]))
                        for k, v in ys.items()}
            o.update({k: jnp.any(jnp.stack([jnp.asarray(p["flags"][k]) for p in per]))
                      for k in ("overflow", "incomplete")})
            o["time"] = jnp.min(jnp.stack([jnp.asarray(p["flags"]["time"]) for p in per]))
            jac = None if not jacobian else {
                k: jnp.mean(jnp.stack([jnp.asarray(p["jac"][k]) for p in per]), axis=0) for k in per[0]["jac"]}
            out.append((o, jac))
        return out

    def _predicted(self, u, vals):
        o = self._members(u, [vals], False)[0][0]
        self._check({k: o[k] for k in FLAGS})
        return o

    def value(self, u):
        """Loss at u from forward runs only (the line search's): one round of tasks for every experiment."""
        _, values, _, masks = self._layout
        total = float(self._compiled["prior_vg"](jnp.asarray(u))[0])
        data, sigmas = self._data(), self._sigmas()
        for (o, _), mask in zip(self._members(u, values, False), masks):
            self._check({k: o[k] for k in FLAGS})
            r = np.asarray(self._residuals_of(o, data, sigmas))
            total += 0.5 * float(np.sum(mask * r * r))
        return total

    def _residual_jacobian(self, jac, sigmas):
        """(R_data, P) d residuals / du of every datum from the observables' Jacobian ``jac``."""
        parts, p = [], len(self.paths)
        for (i, j), sigma in zip(self._layout[2], sigmas):
            w = self.spec.experiments[i].data[j].weight
            parts.append(jnp.sqrt(w) * jnp.reshape(jac[f"{i}:{j}"], (-1, p)) / jnp.reshape(sigma, (-1, 1)))
        return jnp.concatenate(parts)

    def _data_terms(self, u):
        """Per experiment (its mask, residuals (R_data,), their Jacobian (R_data, P)) at u: one round of tasks."""
        _, values, _, masks = self._layout
        data, sigmas = self._data(), self._sigmas()
        out = []
        for (o, jac), mask in zip(self._members(u, values, True), masks):
            self._check({k: o[k] for k in FLAGS})
            out.append((jnp.asarray(mask), self._residuals_of(o, data, sigmas), self._residual_jacobian(jac, sigmas)))
        return out

    def value_and_grad(self, u):
        """(loss, gradient (P,)) at u: 1/2 sum mask r^2 and J^T (mask r) of each experiment, plus the priors'."""
        total, grad = self._compiled["prior_vg"](jnp.asarray(u))
        for mask, r, jr in self._data_terms(u):
            total, grad = total + 0.5 * jnp.sum(mask * r * r), grad + jr.T @ (mask * r)
        return total, grad

    def jacobian_and_residuals(self, u):
        js, rs = [], []
        for mask, r, jr in self._data_terms(u):
            js.append(np.asarray(jr)[np.asarray(mask) > 0])
            rs.append(np.asarray(r)[np.asarray(mask) > 0])
        c = self._compiled
        js.append(np.asarray(c["prior_jac"](jnp.asarray(u))).reshape(-1, len(self.paths)))
        rs.append(np.asarray(c["prior_res"](jnp.asarray(u))))
        return np.concatenate(js), np.concatenate(rs)

    def held_out(self, u):
        if not self.spec.predictions:
            return []
        values, keys, _ = self._held_out  # (its forward-mode program is never called here)
        out = []
        for k, (pr, (o, jac)) in enumerate(zip(self.spec.predictions, self._members(u, values, True))):
            self._check({f: o[f] for f in FLAGS})
            names = [f"p{k}:{j}" for j in range(len(pr.observables))]
            out.append((np.array([float(np.reshape(o[n], ())) for n in names]),
                        np.stack([np.reshape(np.asarray(jac[n]), (-1,)) for n in names])))
        return out
