"""``awj fit``: load a FIT.toml, minimise, estimate the uncertainty, write the report (also from Python: run_fit)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from awj_jax.fitting import identify, report
from awj_jax.fitting.optimise import minimise
from awj_jax.fitting.problem import FitProblem
from awj_jax.fitting.spec import NO_SEEDS, FitSpec, load_fit
from awj_jax.fitting.uncertainty import gauss_newton


def run_fit(fit, overrides=(), out: str | Path | None = None, progress: bool = True, plots: bool = True,
            problem: FitProblem | None = None, base: str | Path = ".", client=None,
            compile_cache: bool = False) -> dict:
    """Run the fit ``fit`` (a FIT.toml path, a built-in fit name, or a FitSpec whose relative paths start at
    ``base``); returns the result dict (report.result_dict).

    out: output stem (default fits/<name>); files <stem>.h5, <stem>.json and, with plots, <stem>_loss.png
    and <stem>_data.png. ``problem``: an already loaded FitProblem of the same spec (its compiled rollout).
    """
    if isinstance(fit, FitSpec):
        spec, base = fit, Path(base)
    else:
        spec, base = load_fit(fit, overrides)
    if client is not None and not spec.seeds:
        from awj_jax.output_policy import GuardError

        raise GuardError(NO_SEEDS)
    if problem is None:
        problem = FitProblem.load(spec, base)
    if client is not None:
        from awj_jax.fitting.cluster import ClusterProblem

        if not isinstance(problem, ClusterProblem):
            problem = ClusterProblem.of(problem, client, compile_cache=compile_cache)
    stem = Path(out) if out is not None else Path("fits") / spec.name
    bar = _progress(spec.iterations) if progress else None

    stem.parent.mkdir(parents=True, exist_ok=True)
    names = report.outputs(stem)
    partial = names["partial"]

    def callback(hist):
        if bar is not None:
            bar.update(1 if len(hist.loss) > 1 else 0)
            bar.set_postfix(loss=f"{hist.loss[-1]:.4g}", grad=f"{hist.grad_norm[-1]:.2g}")
        # the iterations so far, replaced atomically after each one: a killed fit keeps them
        report.write_json(partial, {"name": spec.name, "parameters": list(problem.paths),
                                    "history": {k: v.tolist() for k, v in hist.arrays().items()}})

    scatter0 = problem.seed_scatter(problem.u0)  # an ensemble: its sampling error weighs the data (FitProblem.sigmas)
    problem.set_scatter(scatter0)
    u_best, hist = minimise(problem.value_and_grad, problem.value, problem.u0, problem.space, spec.optimizer,
                            spec.iterations, spec.learning_rate, spec.tolerance, callback)
    if bar is not None:
        bar.close()
    interrupted = hist.stopped == "interrupted"
    unc = ident = None
    if not interrupted:
        if scatter0 is not None:  # the covariance with the scatter of the fitted constants' ensemble
            problem.set_scatter(problem.seed_scatter(u_best))
        J, r = problem.jacobian_and_residuals(u_best)
        unc = gauss_newton(J, r, u_best, problem.space)
        ident = identifiability(problem, u_best, J, r, float(np.nanmin(np.asarray(hist.loss, float))))
        preds = {"initial": problem.predictions(problem.u0), "fitted": problem.predictions(u_best),
                 "sigma": prediction_sigmas(problem, J, unc)}
    else:
        preds = {"initial": problem.predictions(problem.u0), "fitted": problem.predictions(u_best)}
    held = held_out_predictions(problem, u_best, unc) if unc is not None and problem.spec.predictions else []
    result = report.result_dict(problem, u_best, hist, unc, preds, ident, held)
    if scatter0 is not None:
        result["ensemble"] = {"seeds": list(spec.seeds), "members": len(spec.seeds),
                              "scatter_initial": [[np.ravel(s).tolist() for s in rows] for rows in scatter0],
                              "scatter_at": "initial" if interrupted else "fitted"}
    files = [report.write_hdf5(names["hdf5"], result), report.write_json(names["json"], result)]
    if plots and not interrupted:
        files += [report.plot_loss(names["loss"], result), report.plot_data(names["data"], result)]
    partial.unlink(missing_ok=True)
    result["files"] = [str(f) for f in files]
    if interrupted:  # the result so far is written; the command line exits 130 (Ctrl-C) or 143 (SIGTERM)
        wrote = ", ".join(map(str, files))
        raise type(hist.interrupt)(f"fit stopped after {len(hist.loss) - 1} iterations; wrote {wrote}")
    return result


def identifiability(problem, u, J, r, loss) -> dict:
    """The determined and undetermined combinations at u (identify.directions) and the profile of the loss
    ``problem.value`` along the weakest (a few forward runs)."""
    ident = identify.directions(J, u, problem.space, problem.paths)
    ident["profile"] = identify.profile(problem.value, u, problem.space, J, r, ident, loss0=loss)
    return ident


def prediction_sigmas(problem, J, unc) -> dict:
    """{"sigma": per experiment, per datum an array like its prediction, "covariance": (R_data, R_data)}: the
    fitted covariance propagated to the fit's own data (identify.data_prediction_jacobian, identify.propagate)."""
    rows, shapes = [], []
    sigmas = problem.sigmas()
    for i, e in enumerate(problem.spec.experiments):
        for j, d in enumerate(e.data):
            m = problem.measured[i][j]
            rows.append((int(np.size(m.value)), sigmas[i][j], float(d.weight)))
            shapes.append((i, j, np.shape(m.value)))
    G = identify.data_prediction_jacobian(J, rows)
    sigma, cov = identify.propagate(G, unc.eigenvalues, unc.eigenvectors, unc.scale)
    out, start = [[None] * len(e.data) for e in problem.spec.experiments], 0
    for (i, j, shape), (n, _, _) in zip(shapes, rows):
        out[i][j] = sigma[start:start + n].reshape(shape)
        start += n
    return {"sigma": out, "covariance": cov}


def held_out_predictions(problem, u, unc) -> list[dict]:
    """The FIT.toml ``[[predictions]]`` at u, each value with its sigma propagated from the covariance
    (FitProblem.held_out: the Jacobian in u by forward mode; identify.propagate)."""
    rows = []
    for pr, (y, G) in zip(problem.spec.predictions, problem.held_out(u)):
        sigma, _ = identify.propagate(G, unc.eigenvalues, unc.eigenvectors, unc.scale)
        for d, v, s in zip(pr.observables, y, sigma):
            rows.append({"prediction": pr.name, "params": dict(pr.params), "observable": d.observable,
                         "label": d.label or d.observable, "at": d.at, "units": d.units, "value": float(v),
                         "sigma": float(s) if np.isfinite(s) else None})
    return rows


def _progress(total):
    from tqdm.auto import tqdm

    return tqdm(total=total, desc="fit", unit="it")
