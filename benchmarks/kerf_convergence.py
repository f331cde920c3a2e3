"""The kerf as an ensemble statistic under refinement: the same seeds of one scene at several dx, compared
seed by seed, and float32 against float64 at one dx.

For each dx it runs ``awj montecarlo SCENE --seeds N --set discretisation.dx=DX`` (resumable: a rerun keeps
the finished seeds of each file). A seed's grain layout is the same at every dx and in both precisions, and
every block stays where the scene writes it (:mod:`awj_jax.lattice`), so a resolution study changes dx only.
At the final sample time it reports, for each kerf metric:

* per dx: the ensemble mean, standard deviation, coefficient of variation (CV) and the 95 % interval of the
  mean (Student t), over the seeds that finished at every dx;
* between successive dx: the paired difference of the same seeds (finer minus coarser), its mean and 95 %
  interval, relative to the finer mean (:func:`awj_jax.convergence.paired_difference`);
* converged: the paired difference of the two finest dx within 5 % of the finer mean, with its interval
  inside +-10 %;
* with three or more dx: the observed order, Richardson-extrapolated mean and GCI of the three finest means
  (:func:`awj_jax.convergence.grid_study`), and each mean's error against the extrapolated value;
* with ``--precision-dx``: float64 against float32 at that dx, paired the same way;
* the seeds needed for a +-5 % interval of the mean, (t CV / 0.05)^2 with t ~ 1.96;
* speed against error (``speed_vs_error``): per dx, the particle-steps per seed (estimated; the figure's
  axis, which does not depend on the machine's load), the wall time per seed and the error of the ensemble mean
  against the Richardson value with its 95 % interval, and the coarsest dx whose error plus interval is
  within 10 % and within 5 % (none where no dx is, or where there is no extrapolated value). This replaces
  the single-seed cutting case of ``benchmarks/speed_vs_error.py``, whose error against dx was a coin toss.

Writes ``benchmarks/results/kerf_convergence.json`` (with the machine, precision, particle counts and the
wall time of each ensemble: the processes' and the runs' own seconds, summed over the calls that ran its
seeds, kept in ``<work>/<ensemble>.wall.json``), ``kerf_convergence.png`` (each metric's mean and 95 %
interval against dx) and ``kerf_convergence_speed_vs_error.png``.

    python benchmarks/kerf_convergence.py [--scene cutting] [--dx 2e-5 1.4e-5 1e-5] [--seeds 16]
        [--batch 8] [--t-end 3e-7] [--precision-dx 2e-5] [--work runs/kerf_convergence]
"""

from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from machine import machine_info  # noqa: E402

RESULTS = Path(__file__).resolve().parent / "results"
REPORTED = ("removed_area", "depth", "top_width", "taper_deg")
UNITS = {"removed_area": "m^2", "depth": "m", "top_width": "m", "taper_deg": "deg"}
CONVERGED_MEAN, CONVERGED_INTERVAL = 0.05, 0.10


def run_ensemble(scene: str, dx: float, precision: str, seeds: int, batch: int, t_end: float | None,
                 work: Path) -> dict:
    """Run (or resume) the ensemble at dx in precision; returns its file, wall time and the CLI's report."""
    tag = f"{scene}_dx{dx * 1e6:g}um_{precision}"
    out = Path(os.path.relpath(work / f"{tag}.h5"))  # relative: the JSON names no one machine's folders
    sets = [f"discretisation.dx={dx!r}", f"discretisation.precision={precision}"]
    if t_end is not None:
        sets.append(f"time.t_end={t_end!r}")
    cmd = [sys.executable, "-m", "awj_jax.cli", "montecarlo", scene, "--seeds", str(seeds), "--batch", str(batch),
           "--out", str(out), "--quiet"] + [a for s in sets for a in ("--set", s)]
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    print(f"[{tag}] {wall:.0f} s\n{proc.stdout[-1500:]}{proc.stderr[-1500:]}", flush=True)
    if proc.returncode:
        raise SystemExit(f"{tag}: awj montecarlo exited {proc.returncode}")
    ran = re.search(r"(\d+) seeds run .* in ([\d.]+) s", proc.stdout)
    books = work / f"{tag}.wall.json"  # the ensemble's time over every call that ran seeds of it (resumes add up)
    rec = json.loads(books.read_text()) if books.exists() else {"process_s": 0.0, "run_s": 0.0, "seeds_run": 0}
    if ran and int(ran.group(1)) > 0:
        rec = {"process_s": rec["process_s"] + wall, "run_s": rec["run_s"] + float(ran.group(2)),
               "seeds_run": rec["seeds_run"] + int(ran.group(1))}
        books.write_text(json.dumps(rec) + "\n")
    return {"file": str(out), "dx": dx, "precision": precision, "wall_s": round(rec["process_s"], 1),
            "run_s": round(rec["run_s"], 1), "seeds_run": rec["seeds_run"], "command": " ".join(cmd[1:])}


def final_values(path) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """(seeds (N,), {metric: (N,) value at the final time, NaN for a seed stopped or not done})."""
    from awj_jax.montecarlo import read_monte_carlo, summarised

    mc = read_monte_carlo(path)
    ok = summarised(mc)
    vals = {m: np.where(ok, mc["metrics"][m][:, -1], np.nan) for m in REPORTED}
    return np.asarray(mc["seeds"]), vals


def estimated_particle_steps(scene: str, dx: float, t_end: float | None) -> float:
    """Particle-steps of one seed at dx as the pre-run check estimates them (:func:`awj_jax.guards.estimate`:
    particles x t_end / dt): the cost axis that does not depend on how busy the machine was."""
    from awj_jax.config import load_scene
    from awj_jax.guards import estimate

    sets = [f"discretisation.dx={dx!r}"] + ([f"time.t_end={t_end!r}"] if t_end is not None else [])
    return float(estimate(load_scene(scene, sets)[0]).particle_steps)


def particle_count(scene: str, dx: float, precision: str) -> int:
    """Particles of the scene's seed-0 member at dx (grain nodes and spare slots included)."""
    from awj_jax import precision as precision_mode
    from awj_jax.config import load_scene
    from awj_jax.scene import build

    sc, _ = load_scene(scene, [f"discretisation.dx={dx!r}", f"discretisation.precision={precision}"])
    with precision_mode.scope(precision):
        return int(build(sc).particles.n)


def analyse(ensembles: list[dict], precision_pair: tuple[dict, dict] | None = None) -> dict:
    """The figures of the module docstring from the ensembles (coarsest first), as a JSON-ready dict."""
    from awj_jax.convergence import grid_study, paired_difference, t_interval

    data = [final_values(e["file"]) for e in ensembles]
    seeds = data[0][0]
    for s, _ in data:
        if not np.array_equal(s, seeds):
            raise SystemExit("the ensembles hold different seeds: run them with the same --seeds")
    dxs = [e["dx"] for e in ensembles]
    out = {}
    for m in REPORTED:
        per = [d[1][m] for d in data]
        common = np.all([np.isfinite(v) for v in per], axis=0)
        levels = []
        for dx, v in zip(dxs, per):
            mean, half, n = t_interval(v[common])
            std = float(np.std(v[common], ddof=1)) if n > 1 else float("nan")
            levels.append({"dx": dx, "n": n, "mean": mean, "std": std, "cv": std / abs(mean) if mean else None,
                           "ci95_half_width": half, "seeds_for_5pct": (1.96 * std / (0.05 * mean)) ** 2
                           if mean else None})
        pairs = []
        for i in range(1, len(dxs)):
            d = paired_difference(per[i][common], per[i - 1][common])  # finer minus coarser, relative to coarser
            d_fine = paired_difference(per[i - 1][common], per[i][common])  # coarser minus finer, rel. to finer
            pairs.append({"coarse_dx": dxs[i - 1], "fine_dx": dxs[i], "fine_minus_coarse": d["mean"],
                          "half_width": d["half_width"], "rel_to_fine": -d_fine["rel_mean"],
                          "rel_half_width_to_fine": d_fine["rel_half_width"], "n": d["n"]})
        last = pairs[-1] if pairs else None
        converged = bool(last and abs(last["rel_to_fine"]) <= CONVERGED_MEAN
                         and abs(last["rel_to_fine"]) + last["rel_half_width_to_fine"] <= CONVERGED_INTERVAL)
        rec = {"units": UNITS[m], "levels": levels, "paired": pairs, "converged": converged}
        if len(dxs) >= 3:
            f = [lv["mean"] for lv in levels[::-1][:3]]
            h = dxs[::-1][:3]
            study = grid_study(f, h)
            rec["grid_study"] = study.as_dict()
            if np.isfinite(study.extrapolated):
                rec["error_vs_extrapolated"] = [{"dx": lv["dx"], "rel_error": (lv["mean"] - study.extrapolated)
                                                 / abs(study.extrapolated),
                                                 "rel_half_width": lv["ci95_half_width"] / abs(study.extrapolated)}
                                                for lv in levels]
        out[m] = rec
    result = {"metrics": out}
    if precision_pair is not None:
        (_, v32), (_, v64) = (final_values(e["file"]) for e in precision_pair)
        result["float64_vs_float32"] = {"dx": precision_pair[0]["dx"], "metrics": {
            m: paired_difference(v64[m], v32[m]) for m in REPORTED}}
    return result


def speed_vs_error(result: dict, ensembles: list[dict]) -> dict:
    """Cost per seed against the error of each dx's ensemble mean (module docstring), per metric."""
    out = {}
    wall = {e["dx"]: e["wall_s"] / max(e["seeds_run"], 1) for e in ensembles if e["precision"] == "float32"}
    for m, rec in result["metrics"].items():
        rows = rec.get("error_vs_extrapolated")
        if not rows:
            out[m] = {"note": "no extrapolated value (fewer than three dx, or no monotone convergence)"}
            continue
        pts = [{"dx": r["dx"], "wall_s_per_seed": wall.get(r["dx"]), "rel_error": r["rel_error"],
                "rel_half_width": r["rel_half_width"],
                "particle_steps_per_seed": estimated_particle_steps(result["scene"], r["dx"], result["t_end_s"])}
               for r in rows]
        pick = {}
        for target in (0.10, 0.05):
            ok = [p["dx"] for p in pts if abs(p["rel_error"]) + p["rel_half_width"] <= target]
            pick[f"{target:.0%}"] = max(ok) if ok else None
        out[m] = {"points": pts, "dx_for": pick}
    return out


def plot_speed(result: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5, 3.6))
    for m, rec in result["speed_vs_error"].items():
        pts = rec.get("points")
        if not pts:
            continue
        ax.errorbar([p["particle_steps_per_seed"] for p in pts], [abs(p["rel_error"]) * 100 for p in pts],
                    yerr=[p["rel_half_width"] * 100 for p in pts], fmt="o-", capsize=3, label=m)
        for p in pts:
            ax.annotate(f"{p['dx'] * 1e6:g} um", (p["particle_steps_per_seed"], abs(p["rel_error"]) * 100), fontsize=7)
    ax.set_xscale("log")
    ax.set_xlabel("particle-steps per seed (estimated)")
    ax.set_ylabel("|error of the ensemble mean| vs extrapolated [%]")
    ax.set_title(f"{result['scene']}: {result['seeds']} seeds, 95 % intervals", fontsize=9)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def plot(result: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(REPORTED), figsize=(4 * len(REPORTED), 3.4))
    for ax, m in zip(axes, REPORTED):
        rec = result["metrics"][m]
        dx = np.array([lv["dx"] for lv in rec["levels"]]) * 1e6
        mean = np.array([lv["mean"] for lv in rec["levels"]])
        half = np.array([lv["ci95_half_width"] for lv in rec["levels"]])
        ax.errorbar(dx, mean, yerr=half, fmt="o-", capsize=3, label="ensemble mean, 95 % CI")
        ext = rec.get("grid_study", {}).get("extrapolated")
        if ext is not None and np.isfinite(ext):
            ax.axhline(ext, ls="--", color="k", lw=0.8, label="Richardson extrapolation")
        ax.set_xlabel("dx [um]")
        ax.set_title(f"{m} [{rec['units']}]")
        ax.invert_xaxis()
    axes[0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--scene", default="cutting")
    ap.add_argument("--dx", type=float, nargs="+", default=[2e-5, 1.4e-5, 1e-5], help="coarsest first [m]")
    ap.add_argument("--seeds", type=int, default=16)
    ap.add_argument("--batch", type=int, default=8)
    ap.add_argument("--t-end", type=float, help="time.t_end [s] (default: the scene's)")
    ap.add_argument("--precision-dx", type=float, help="also run float64 at this dx (one of --dx)")
    ap.add_argument("--work", default="runs/kerf_convergence", help="folder of the Monte Carlo files")
    ap.add_argument("--out", default=str(RESULTS / "kerf_convergence.json"))
    ap.add_argument("--note", default="", help="free text kept in the JSON (e.g. how busy the machine was)")
    args = ap.parse_args(argv)
    dxs = sorted(args.dx, reverse=True)
    if args.precision_dx is not None and args.precision_dx not in dxs:
        ap.error(f"--precision-dx {args.precision_dx} is not one of --dx {dxs}")
    work = Path(args.work)
    work.mkdir(parents=True, exist_ok=True)
    ensembles = [run_ensemble(args.scene, dx, "float32", args.seeds, args.batch, args.t_end, work) for dx in dxs]
    pair = None
    if args.precision_dx is not None:
        f32 = next(e for e in ensembles if e["dx"] == args.precision_dx)
        pair = (f32, run_ensemble(args.scene, args.precision_dx, "float64", args.seeds, args.batch, args.t_end,
                                  work))
    result = {"machine": machine_info(jax_runtime=True), "note": args.note, "scene": args.scene, "seeds": args.seeds,
              "t_end_s": args.t_end, "precision": "float32 (float64 where named)", "ensembles": ensembles
              + ([pair[1]] if pair else []), "criteria": {"converged_mean": CONVERGED_MEAN,
                                                        "converged_interval": CONVERGED_INTERVAL}}
    result |= analyse(ensembles, pair)
    for e in result["ensembles"]:
        e["particles"] = particle_count(args.scene, e["dx"], e["precision"])
    result["speed_vs_error"] = speed_vs_error(result, ensembles)
    out = Path(args.out)
    tmp = out.with_suffix(".json.part")
    tmp.write_text(json.dumps(result, indent=1, default=float) + "\n")
    tmp.replace(out)
    plot(result, out.with_suffix(".png"))
    speed = out.with_name(out.stem + "_speed_vs_error.png")
    plot_speed(result, speed)
    print(f"wrote {out}, {out.with_suffix('.png')} and {speed}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
