"""Erosion against impact speed: the fed cut (cutting-long) at several jet speeds over several seeds.

For every speed v the scene runs as a Monte Carlo batch (awj_jax/montecarlo.py) of the same seeds: the
jet (blocks[4]) and its grains at (0, -v), and t_end so that the same number of grains reach the target at
every speed (t_end = the arrival of the last of them plus its passage D / v), the seeds' streams drawn
layer by layer from their keys, so every speed sees the same grains in the same places (common random
numbers). Per seed the erosion ratio

    E = (target mass no longer intact and connected at t_end) / (mass of the grains arrived by t_end - D/v)

(awj_jax/erosion.py), then per speed its mean and 95 % interval over the seeds, and a power law
E = a v^n fitted by least squares to log E over every seed of the speeds where every seed eroded, with the
exponent's 95 % interval (Student t on the regression, and a bootstrap over seeds). A water-only control
(no grains) runs at the fastest speed. Writes benchmarks/results/erosion.json and erosion.png.

    python benchmarks/erosion.py [--speeds 170 300 450 600 900] [--seeds 3] [--grains 6] [--work runs/erosion]
    python benchmarks/erosion.py --quick      # 2 speeds, 1 seed, 2 grains: a smoke test of the script
    python benchmarks/erosion.py --replot     # the figure again from results/erosion.json

The Monte Carlo files stay in --work; a rerun resumes them (finished seeds are not run again).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from machine import machine_info  # noqa: E402

RESULTS = Path(__file__).resolve().parent / "results"
SCENE = "cutting-long"
JET = 4  # blocks[4] of cutting-long: the jet

# Velocity exponents n of E ~ v^n for ductile metals in the solid-particle erosion literature
LITERATURE = [
    {"source": "Finnie (1960), Wear 3, 87-103: micro-cutting of ductile metals at oblique incidence",
     "n": "2 (model; no erosion predicted at normal incidence); 2.2-2.4 measured"},
    {"source": "Sheldon & Kanhere (1972), Wear 21, 195-209: single particles at normal incidence, indentation "
               "model", "n": "3"},
    {"source": "Hutchings (1981), Wear 70, 269-281: spheres at normal incidence, critical plastic strain model",
     "n": "3 (and -2 for the particle mass needed before material comes off)"},
    {"source": "Lindsley & Marder (1999), Wear 225-229, 510-516: brass and steels", "n": "about 2.9, set by the "
     "test conditions (particles, apparatus) rather than the target or the mechanism"},
    {"source": "Oka, Okamura & Yoshida (2005), Wear 259, 95-101: n = 2.3 Hv^0.038 (Hv in GPa)",
     "n": "about 2.4 for Ti-6Al-4V (Hv about 3.4 GPa)"},
]


def scene_at(speed: float, grains: int, extra=()):
    """cutting-long at jet speed ``speed`` with t_end for ``grains`` arrivals (the same for every seed)."""
    from awj_jax.config import load_scene
    from awj_jax.erosion import stream_of

    base = [f"blocks[{JET}].velocity=[0.0,{-speed}]"] + list(extra)
    scene, _ = load_scene(SCENE, base + ["time.t_end=1e-5"])
    st = stream_of(scene, 0)
    if len(st.arrivals) <= grains:
        scene, _ = load_scene(SCENE, base + [f"time.t_end={3.0 * st.arrivals[-1]}"])
        st = stream_of(scene, 0)
    # the k-th arrival time is the same for every seed up to its lowest vertex's height: take the latest
    t_end = float(st.arrivals[grains - 1] + 2.0 * st.diameter / speed)
    scene, _ = load_scene(SCENE, base + [f"time.t_end={t_end:.6g}"])
    return scene, [f"time.t_end={t_end:.6g}"] + base


def power_law(v, e):
    """(n, a, 95 % interval of n (Student t), standard error) of log e = log a + n log v (least squares)."""
    from scipy.stats import t as student

    x, y = np.log(np.asarray(v, float)), np.log(np.asarray(e, float))
    n_pts = len(x)
    slope, icept = np.polyfit(x, y, 1)
    resid = y - (icept + slope * x)
    dof = n_pts - 2
    se = math.sqrt(np.sum(resid ** 2) / dof / np.sum((x - x.mean()) ** 2)) if dof > 0 else float("nan")
    half = float(student.ppf(0.975, dof) * se) if dof > 0 else float("nan")
    return float(slope), float(math.exp(icept)), [float(slope - half), float(slope + half)], float(se)


def bootstrap_exponent(per_speed, rng, n_boot=2000):
    """95 % interval of the exponent from resampling each speed's seeds (with replacement)."""
    speeds = [s for s, e in per_speed]
    out = []
    for _ in range(n_boot):
        v, e = [], []
        for s, vals in per_speed:
            pick = rng.choice(vals, size=len(vals), replace=True)
            v += [s] * len(pick)
            e += list(pick)
        if len(set(speeds)) >= 2:
            out.append(np.polyfit(np.log(v), np.log(e), 1)[0])
    return [float(np.percentile(out, 2.5)), float(np.percentile(out, 97.5))] if out else [math.nan, math.nan]


def plot(result, path: Path):
    from matplotlib.figure import Figure

    fig = Figure(figsize=(6.4, 4.4), layout="constrained")
    ax = fig.add_subplot()
    positive = [x for r in result["speeds"] for x in r["erosion_ratio"]["per_seed"] if x > 0]
    floor = 0.3 * min(positive) if positive else 1e-3  # the axis' lower end: intervals reaching 0 stop there
    labelled = set()

    def once(label):
        if label in labelled:
            return None
        labelled.add(label)
        return label

    for row in result["speeds"]:
        v = row["speed_m_s"]
        vals = np.asarray(row["erosion_ratio"]["per_seed"], float)
        ax.scatter(np.full(len(vals), v), np.where(vals > 0, vals, np.nan), color="C0", s=14, alpha=0.6,
                   label=once("seeds"))
        m, lo, hi = (row["erosion_ratio"][k] for k in ("mean", "ci95_low", "ci95_high"))
        if m > 0:
            ax.errorbar([v], [m], yerr=[[m - max(lo, floor)], [hi - m]], fmt="o", color="C1", capsize=3,
                        label=once("mean, 95 % interval (clipped at the axis)"))
        else:
            ax.scatter([v], [floor], marker="v", color="k", s=30, label=once("no erosion in any seed"))
    fit = result.get("fit")
    if fit and math.isfinite(fit.get("n", math.nan)):
        vs = np.geomspace(min(r["speed_m_s"] for r in result["speeds"]), max(r["speed_m_s"] for r in result["speeds"]))
        ax.plot(vs, fit["a"] * vs ** fit["n"], color="C1", lw=1,
                label=f"fit: n = {fit['n']:.2f} [{fit['n_ci95'][0]:.2f}, {fit['n_ci95'][1]:.2f}]")
        v0 = fit["speeds_fitted"][-1]
        e0 = fit["a"] * v0 ** fit["n"]
        for n_ref, style in ((2.0, ":"), (3.0, "--")):
            ax.plot(vs, e0 * (vs / v0) ** n_ref, color="0.5", ls=style, lw=1, label=f"v^{n_ref:.0f} (literature range)")
    ax.set_ylim(bottom=0.8 * floor)
    ax.set(xscale="log", yscale="log", xlabel="jet and grain speed v [m/s]",
           ylabel="removed target mass / delivered grain mass", title="cutting-long: erosion against speed")
    ax.legend(fontsize="small")
    fig.savefig(path, dpi=150)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--speeds", type=float, nargs="+", default=[170.0, 300.0, 450.0, 600.0, 900.0])
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--grains", type=int, default=6, help="grains that reach the target in every run")
    ap.add_argument("--work", default="runs/erosion", help="folder of the Monte Carlo files (resumed)")
    ap.add_argument("--out", default=str(RESULTS / "erosion.json"))
    ap.add_argument("--no-control", action="store_true", help="skip the water-only control")
    ap.add_argument("--quick", action="store_true", help="smoke test: 2 speeds, 1 seed, 2 grains")
    ap.add_argument("--replot", action="store_true", help="redraw the figure from an existing --out JSON")
    args = ap.parse_args(argv)
    if args.replot:
        out = Path(args.out)
        plot(json.loads(out.read_text()), out.with_suffix(".png"))
        print(f"wrote {out.with_suffix('.png')}")
        return 0
    if args.quick:
        args.speeds, args.seeds, args.grains = [600.0, 900.0], 1, 2
    from awj_jax.erosion import monte_carlo_rates
    from awj_jax.montecarlo import monte_carlo, summarize

    work = Path(args.work)
    work.mkdir(parents=True, exist_ok=True)
    seeds = list(range(args.seeds))
    rows = []
    t_start = time.time()
    for speed in args.speeds:
        scene, overrides = scene_at(speed, args.grains)
        path = work / f"{SCENE}_v{int(round(speed))}_g{args.grains}.h5"
        load0 = os.getloadavg()
        t0 = time.time()
        res = monte_carlo(scene, seeds, path, batch_size=len(seeds), resume=True)
        wall = time.time() - t0
        r = monte_carlo_rates(path)
        er = np.asarray(r["erosion_ratio"], float)
        row = {"speed_m_s": speed, "overrides": overrides, "file": str(path), "t_end_s": scene.time.t_end,
               "wall_s": wall, "seeds_run": res.computed, "particle_steps_per_s": res.particle_steps_per_s,
               "load_before": load0, "load_after": os.getloadavg(),
               "removed_mass_kg_m": np.asarray(r["removed_mass"]).tolist(),
               "delivered_grain_mass_kg_m": np.asarray(r["delivered_mass"]).tolist(),
               "depth_rate_m_s": r["depth_rate_summary"],
               "erosion_ratio": {k: float(np.asarray(v)[0]) for k, v in summarize(er[:, None]).items()}
               | {"per_seed": er.tolist()}}
        rows.append(row)
        print(f"v = {speed:g} m/s: E = {row['erosion_ratio']['mean']:.4g} [{row['erosion_ratio']['ci95_low']:.4g}, "
              f"{row['erosion_ratio']['ci95_high']:.4g}] over {len(er)} seeds; {wall:.0f} s", flush=True)
    result = {"machine": machine_info(), "scene": SCENE, "seeds": seeds, "grains_per_run": args.grains,
              "speeds": rows, "literature": LITERATURE, "quick": bool(args.quick)}
    fitted = [r for r in rows if np.all(np.asarray(r["erosion_ratio"]["per_seed"]) > 0)]
    result["speeds_without_erosion"] = [r["speed_m_s"] for r in rows if r not in fitted]
    if len(fitted) >= 2:
        v = [r["speed_m_s"] for r in fitted for _ in r["erosion_ratio"]["per_seed"]]
        e = [x for r in fitted for x in r["erosion_ratio"]["per_seed"]]
        n, a, ci, se = power_law(v, e)
        boot = bootstrap_exponent([(r["speed_m_s"], np.asarray(r["erosion_ratio"]["per_seed"])) for r in fitted],
                                  np.random.default_rng(0))
        result["fit"] = {"n": n, "a": a, "n_ci95": ci, "n_se": se, "n_bootstrap_ci95": boot,
                         "speeds_fitted": [r["speed_m_s"] for r in fitted], "points": len(v),
                         "law": "E = a v^n, v in m/s, least squares on log E over every seed"}
        print(f"exponent n = {n:.3f}, 95 % interval [{ci[0]:.3f}, {ci[1]:.3f}] (bootstrap [{boot[0]:.3f}, "
              f"{boot[1]:.3f}]) over {[r['speed_m_s'] for r in fitted]}")
    if not args.no_control:
        from awj_jax.config import load_scene

        speed = max(args.speeds)
        scene, _ = load_scene(SCENE, rows[-1]["overrides"] + ["grains=[]", f"name={SCENE}-water"])
        t0, load0 = time.time(), os.getloadavg()
        control = _control_run(scene, work / f"{SCENE}-water_v{int(round(speed))}.h5")
        control.update(speed_m_s=speed, wall_s=time.time() - t0, load_before=load0, load_after=os.getloadavg())
        result["water_only_control"] = control
        print(f"water only at {speed:g} m/s: depth {control['depth_m'] * 1e6:.2f} um, removed "
              f"{control['removed_mass_kg_m']:.3g} kg/m", flush=True)
    result["total_wall_s"] = time.time() - t_start
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result, indent=1))
    plot(result, out.with_suffix(".png"))
    print(f"wrote {out} and {out.with_suffix('.png')}")
    return 0


def _control_run(scene, path: Path) -> dict:
    """A water-only run of ``scene`` written to ``path``: its final kerf (depth, removed target mass)."""
    from awj_jax.config import resolved_toml
    from awj_jax.erosion import REMOVED
    from awj_jax.kerf_history import analyse_run
    from awj_jax.simulate import run_scene

    if path.exists():
        path.unlink()
    res = run_scene(scene, resolved_toml(scene), path, progress=False, overwrite=True)
    hist, _ = analyse_run(path)
    t = hist.table
    removed = float(sum(t[k][-1] for k in REMOVED))
    return {"file": str(path), "t_end_s": scene.time.t_end, "depth_m": float(t["depth"][-1]),
            "removed_mass_kg_m": removed, "steps": res.steps, "particles": res.particles}


if __name__ == "__main__":
    sys.exit(main())
