"""An ensemble fit over dask.distributed (awj_jax/fitting/cluster.py, `awj fit --scheduler`): the refusals before
JAX loads, and (heavy tier) the loss, gradient and Jacobian through a two-worker cluster equal to the in-process
ones, also when a worker dies mid-task."""

import dataclasses
import os
import subprocess
import sys

import numpy as np
import pytest
from test_montecarlo import mc_kill_toml

from awj_jax.fitting import cluster

FIT_WITHOUT_SEEDS = """
name = "t"
scene = "taylor-bar-cu-146"
[[parameters]]
path = "materials.copper-ofhc.jc_a"
lower = 2e7
upper = 4e8
[[experiments]]
name = "146"
[[experiments.data]]
observable = "bar_length"
value = 18.69
units = "mm"
sigma = 0.1
"""


def test_scheduler_refusals_of_a_fit_come_before_jax_loads(tmp_path):
    """`awj fit --scheduler`: a bad value, a fit without seeds (nothing to spread) and a missing `distributed`
    package are exit 2 with one line each, before JAX is imported and before any output is written."""
    fit = tmp_path / "fit.toml"
    fit.write_text(FIT_WITHOUT_SEEDS)
    base = ["fit", str(fit), "--out", str(tmp_path / "out" / "t"), "--quiet"]
    code = (f"import sys; from awj_jax.cli import main; print(main({base + ['--scheduler', 'local:0']!r}), "
            f"main({base + ['--scheduler', 'local:1']!r}), 'jax' in sys.modules); sys.modules['distributed'] = None; "
            f"print(main({base + ['--scheduler', 'local:1']!r}), 'jax' in sys.modules)")
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert p.stdout.split() == ["2", "2", "False", "2", "False"], p.stdout + p.stderr
    err = p.stderr.strip().splitlines()
    assert len(err) == 3 and "Traceback" not in p.stderr, p.stderr
    assert "--scheduler local:0" in err[0] and "out of range" in err[0]
    assert err[1] == f"awj fit: {cluster.NO_SEEDS}"
    assert "pip install 'awj_jax[distributed]'" in err[2]
    assert not (tmp_path / "out").exists()


# ------------------------------------------------------------------ the client's sums, on a stand-in ensemble

W = (1.0, 2.0, 4.0)  # three members: y_b = a smooth function of (a, b, v) times w_b, as below
CALLS = []  # (member, jacobian) of each stand-in task: the in-thread workers share this process


def _toy_member(params, b):
    """Member b's observables of the stand-in ensemble (experiment data i:0 scalar, i:1 a 2-column profile, a
    held-out p0:0) and its flags."""
    import jax.numpy as jnp

    w = jnp.asarray(W)[b]
    a, c, v = params["a"], params["b"], params["v"]
    y = {"p0:0": w * a + c * c}
    for i in (0, 1):
        y[f"{i}:0"] = w * a * c + 1e-3 * v * (i + 1)
        y[f"{i}:1"] = jnp.stack([w * a * a, w * jnp.sin(c) + 1e-3 * v])
    return y | {"overflow": jnp.asarray(False), "incomplete": jnp.asarray(False), "time": jnp.asarray(1e-6),
                "steps": jnp.asarray(3), "dt": jnp.zeros(3)}


def _toy_params(space, u, vals):
    theta = space.theta(u)
    return {"a": theta[0], "b": theta[1], "v": vals[0]}


def _toy_task(key, payload, b, u, rows, jacobian):
    """A stand-in for member_task: the toy member's outputs (and their Jacobian in u by forward mode), in float64
    (the x64 switch of a thread is its own)."""
    from awj_jax import precision

    CALLS.append((b, jacobian))
    space = payload[0]
    with precision.float64():
        return [_toy_row(space, b, u, vals, jacobian) for vals in rows]


def _toy_row(space, b, u, vals, jacobian):
    import jax

    def obs(x):
        o = _toy_member(_toy_params(space, x, vals), b)
        return {k: v for k, v in o.items() if k not in ("overflow", "incomplete", "time", "steps", "dt")}, o

    jac, o = jax.jacfwd(obs, has_aux=True)(u)
    return {"y": {k: np.asarray(v) for k, v in o.items() if k in jac},
            "jac": {k: np.asarray(v) for k, v in jac.items()} if jacobian else None,
            "flags": {k: np.asarray(o[k]) for k in ("overflow", "incomplete", "time")}}


def _cached_task(key, payload, b, u, rows, jacobian, compile_cache=False):
    CALLS.append(("compile_cache", compile_cache))
    return _toy_task(key, payload, b, u, rows, jacobian)


def _raising_task(key, payload, b, u, rows, jacobian):
    CALLS.append((b, jacobian))
    if b == 1:
        raise RuntimeError("the member\nwent wrong")
    return _toy_task(key, payload, b, u, rows, jacobian)


def _toy_problem():
    """A FitProblem of two experiments (a scalar and a 2-column profile each), a log-scale parameter with a
    prior, a linear one, a held-out prediction, and the stand-in ensemble as its vmapped rollout."""
    import jax

    from awj_jax.config import parse_scene
    from awj_jax.fitting.data import Measured
    from awj_jax.fitting.problem import FitProblem, _ensemble_mean
    from awj_jax.fitting.space import Space
    from awj_jax.fitting.spec import FitSpec
    from awj_jax.schema import load

    v = "blocks.jet.velocity[1]"
    data = [{"observable": "crater_depth", "value": 1.0, "sigma": 0.3},
            {"observable": "surface_profile", "csv": "p.csv", "sigma": 0.2, "weight": 2.0}]
    spec = load(FitSpec, {
        "name": "toy", "scene": "cutting", "seeds": [5, 6, 7],
        "parameters": [{"path": "materials.ti6al4v.jc_a", "lower": 0.1, "upper": 3.0, "scale": "log", "prior": 1.2,
                        "prior_sigma": 0.1, "prior_source": "a test"},
                       {"path": "materials.ti6al4v.jc_b", "lower": 0.1, "upper": 3.0, "scale": "linear"}],
        "experiments": [{"name": "e0", "params": {v: -600.0}, "data": data},
                        {"name": "e1", "params": {v: -500.0}, "data": data}],
        "predictions": [{"name": "h", "params": {v: -700.0}, "observables": [{"observable": "crater_depth"}]}]})
    measured = [[Measured(value=np.asarray(2.0 + i), sigma=0.3),
                 Measured(value=np.array([1.0, 0.5 * i]), sigma=0.2, coordinate=np.array([0.0, 1e-5]))]
                for i in (0, 1)]
    space = Space(lower=(0.1, 0.1), upper=(3.0, 3.0), log=(True, False))

    def ens(params):
        return jax.vmap(lambda b: _toy_member(params, b))(np.arange(len(W)))

    ens.members, ens.plan, ens.member = [None] * len(W), None, _toy_member

    class Toy(FitProblem):
        def _params_at(self, u, vals):
            return _toy_params(self.space, u, vals)

    return Toy(spec=spec, scene=parse_scene(mc_kill_toml(2.0)), built=None, space=space, paths=("a", "b"),
               theta0=np.array([1.0, 1.5]), measured=measured, rollout=_ensemble_mean(ens), plan=None)


def test_the_clients_sums_of_the_members_equal_the_in_process_ensemble(x64):
    """A stand-in ensemble of three members, two experiments and a prior, over a two-worker (in-thread)
    LocalCluster: the loss, its gradient (in process: reverse mode through the vmapped mean), the loss of the
    forward runs, the residuals and their Jacobian, the seed scatter, the predictions and the held-out
    prediction with its Jacobian equal the in-process ones to rtol 1e-12 (float64); one task per member per
    evaluation, the experiments in it; the workers are asked to use the compilation cache when the client has
    it. A task that keeps raising is run RETRIES + 1 times and stops the fit
    with one line naming the member and its seed."""
    from distributed import Client, LocalCluster

    from awj_jax.output_policy import GuardError

    problem = _toy_problem()
    u = problem.u0 + np.array([0.1, -0.2])
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=False, dashboard_address=":0") as c, \
            Client(c) as client:
        cp = cluster.ClusterProblem.of(problem, client, task=_toy_task)
        cp.payload = (problem.space,) + cp.payload[1:]  # (the stand-in's own payload: the bounded space)
        CALLS.clear()
        v1, g1 = cp.value_and_grad(u)
        assert sorted(CALLS) == [(0, True), (1, True), (2, True)]
        v0, g0 = problem.value_and_grad(u)
        np.testing.assert_allclose(v1, v0, rtol=1e-12)
        np.testing.assert_allclose(g1, g0, rtol=1e-12)
        np.testing.assert_allclose(cp.value(u), problem.value(u), rtol=1e-12)
        np.testing.assert_allclose(cp.residuals(u), problem.residuals(u), rtol=1e-12)
        for got, want in zip(cp.jacobian_and_residuals(u), problem.jacobian_and_residuals(u)):
            np.testing.assert_allclose(got, want, rtol=1e-12)
        for rows_got, rows_want in zip(cp.seed_scatter(u), problem.seed_scatter(u)):
            for got, want in zip(rows_got, rows_want):
                assert np.all(want > 0)
                np.testing.assert_allclose(got, want, rtol=1e-12)
        for rows_got, rows_want in zip(cp.predictions(u), problem.predictions(u)):
            for got, want in zip(rows_got, rows_want):
                np.testing.assert_allclose(got, want, rtol=1e-12)
        ((y1, j1),), ((y0, j0),) = cp.held_out(u), problem.held_out(u)
        np.testing.assert_allclose(y1, y0, rtol=1e-12)
        np.testing.assert_allclose(j1, j0, rtol=1e-12)
        cached = cluster.ClusterProblem.of(problem, client, task=_cached_task, compile_cache=True)
        cached.payload = cp.payload
        CALLS.clear()
        assert cached.value(u) == cp.value(u) and CALLS.count(("compile_cache", True)) == len(W)  # (one round)
        bad = cluster.ClusterProblem.of(problem, client, task=_raising_task)
        bad.payload = cp.payload
        CALLS.clear()
        with pytest.raises(GuardError, match=r"^--scheduler: the task of member 1 \(seed 6\) failed: "
                                              r"RuntimeError: the member went wrong$"):
            bad.value(u)
        assert CALLS.count((1, False)) == cluster.RETRIES + 1


def test_an_ensemble_fit_without_seeds_has_nothing_to_spread():
    problem = _toy_problem()
    plain = dataclasses.replace(problem, spec=dataclasses.replace(problem.spec, seeds=()))
    with pytest.raises(cluster.GuardError, match="this fit has no seeds"):
        cluster.ClusterProblem.of(plain, client=None)


# ------------------------------------------------------------------ the heavy tier: through a real cluster

def ensemble_fit(tmp_path):
    """The smallest ensemble fit: the scene of test_montecarlo's kill tests (60 um of TC4 under a 170 m/s jet
    with 2 random triangles, dx 20 um, float64) to 2e-8 s, two layouts (seeds 1, 2), the target's shear modulus
    fitted to a 5-column surface profile (zeros: the loss and its gradient are what is compared)."""
    from awj_jax.fitting.spec import FitSpec
    from awj_jax.schema import load

    (tmp_path / "scene.toml").write_text(mc_kill_toml(2.0))
    cols = np.linspace(-8e-5, 8e-5, 5)
    (tmp_path / "p.csv").write_text("x [um],y [um]\n" + "".join(f"{1e6 * c:.6g},0.0\n" for c in cols))
    return load(FitSpec, {
        "name": "ens", "scene": "scene.toml", "seeds": [1, 2], "t_end": 2e-8, "checkpoint": "none",
        "parameters": [{"path": "materials.ti6al4v.shear_modulus", "lower": 2e10, "upper": 8e10, "initial": 4.4e10,
                        "scale": "log"}],
        "experiments": [{"name": "e", "data": [
            {"observable": "surface_profile", "csv": "p.csv", "units": "um", "sigma": 0.01}]}]})


def _dies_once(key, payload, b, u, rows, jacobian, marker):
    """member_task, but the first call of all ends its worker process (no answer, no exception): the nanny
    starts the worker again and the scheduler runs the task again."""
    try:
        os.close(os.open(marker, os.O_CREAT | os.O_EXCL))
    except FileExistsError:
        return cluster.member_task(key, payload, b, u, rows, jacobian)
    os._exit(1)


def test_an_ensemble_fit_through_two_workers_equals_the_in_process_fit(tmp_path, x64):
    """Two worker processes, one member each: the loss and its gradient (reverse mode through the vmapped
    ensemble in process; forward mode through each member alone on the workers, summed on the client) agree to
    rtol 1e-9 (float64); the loss of the forward runs alone (the line search's) too; J^T r of the
    Gauss-Newton Jacobian is the gradient; and with a worker that dies in its task the result is bitwise the
    same (the task runs again)."""
    import functools
    import time

    from distributed import Client, LocalCluster

    from awj_jax.fitting.problem import FitProblem

    spec = ensemble_fit(tmp_path)
    problem = FitProblem.load(spec, tmp_path)
    u = problem.u0 + 0.05
    t0 = time.perf_counter()
    v0, g0 = (np.asarray(a) for a in problem.value_and_grad(u))
    t1 = time.perf_counter()
    assert np.isfinite(v0) and v0 > 0 and np.all(np.isfinite(g0)) and np.all(g0 != 0.0)
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0") as c, \
            Client(c) as client:
        cp = cluster.ClusterProblem.of(problem, client)
        v1, g1 = (np.asarray(a) for a in cp.value_and_grad(u))
        t2 = time.perf_counter()
        value = cp.value(u)
        J, r = cp.jacobian_and_residuals(u)
        dying = cluster.ClusterProblem.of(problem, client, task=functools.partial(
            _dies_once, marker=str(tmp_path / "died")))
        v2, g2 = (np.asarray(a) for a in dying.value_and_grad(u))
        assert (tmp_path / "died").exists()
    print(f"loss {v0!r} in process ({t1 - t0:.0f} s), {v1!r} over the cluster ({t2 - t1:.0f} s, compiling); "
          f"gradient {g0} / {g1}: max relative difference {np.max(np.abs(g1 - g0) / np.abs(g0)):.2e}")
    np.testing.assert_allclose(v1, v0, rtol=1e-9)
    np.testing.assert_allclose(g1, g0, rtol=1e-9)
    np.testing.assert_allclose(value, v0, rtol=1e-9)
    np.testing.assert_allclose(0.5 * r @ r, v1, rtol=1e-12)
    np.testing.assert_allclose(J.T @ r, g1, rtol=1e-12)
    assert v2 == v1 and np.array_equal(g2, g1)  # the rerun task: the same numbers
