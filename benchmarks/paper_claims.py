"""The source paper's three layout claims as statistics over random seeds, at two resolutions (issue 33).

Runs the four layouts of :mod:`paper_layouts` (the same scenes and overrides: 30 kerf snapshots, the jet at
``--speed``, ``t_end`` rescaled) at each ``--dx``: the three deterministic layouts (single row, double row,
uniform: fixed positions and orientations, no random element) once, the random layout once per seed
(``grains[0].seed``). Run files go into a work folder outside the repository (``--work``), one HDF5 file
and one small JSON (overrides, wall time, load average, particle count) per run.

Then, for each seed s at each dx, the comparison of :func:`paper_layouts.compare` over the four runs (the
equal-area levels from the smallest final dent area among those four), and each claim's difference,
oriented so that a positive value is the source paper's claim holding:

* claim 1 (single row cuts a V): centre - side depth of the single row at the last level. One
  deterministic layout: no seed interval; the spread over the snapshots at or beyond the last level is
  reported, labelled as such;
* claim 2 (random's taper > uniform's): d_s = taper_random_s - taper_uniform at the last level [deg];
* claim 3 (uniform's initial dent flatter): d_s = RMS_random_s - RMS_uniform at the first level [m].

Per dx: mean, std, n and the 95 % Student-t interval of the mean; "holds" if the whole interval lies
above the margin of paper_layouts (0.1 dx for lengths, 1 deg for the taper), "contradicted" if it lies
below -margin, else "undecided". A claim holds overall only if it holds at every dx.

    python benchmarks/paper_claims.py run --dx 14e-6 10e-6 --seeds 1-8 --work WORK [--jobs 2]
    python benchmarks/paper_claims.py analyse --dx 14e-6 10e-6 --seeds 1-8 --work WORK [--note TEXT]

``analyse`` writes ``benchmarks/results/paper_claims.json`` and ``paper_claims.png`` (``figure`` redraws the
PNG from the JSON). A run that is already finished in WORK is kept; one that another runner is writing
(its ``.partial`` file changed in the last two minutes) is skipped.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import paper_layouts as pl  # noqa: E402

RESULTS = HERE / "results"
DETERMINISTIC = ("paper-single-row", "paper-double-row", "paper-uniform")
RANDOM = "paper-random"
SPEED = 600.0
CONFIDENCE = 0.95
# two-sided 95 % Student-t quantiles t_{0.975, dof}, dof 1-30 (standard table, e.g. NIST/SEMATECH 1.4.2.7)
T975 = (12.7062, 4.3027, 3.1824, 2.7764, 2.5706, 2.4469, 2.3646, 2.3060, 2.2622, 2.2281,
        2.2010, 2.1788, 2.1604, 2.1448, 2.1314, 2.1199, 2.1098, 2.1009, 2.0930, 2.0860,
        2.0796, 2.0739, 2.0687, 2.0639, 2.0595, 2.0555, 2.0518, 2.0484, 2.0452, 2.0423)


# --------------------------------------------------------------------------------------------- runs

def run_name(layout: str, seed: int | None) -> str:
    return layout if seed is None else f"{layout}_s{seed}"


def dx_folder(dx: float) -> str:
    return f"dx{dx * 1e6:g}um"


def run_overrides(dx: float, seed: int | None, speed: float = SPEED) -> list[str]:
    """The exact --set overrides of one run: paper_layouts' (snapshots, jet speed, rescaled t_end), the
    resolution, and for the random layout its seed."""
    from awj_jax.config import load_scene

    scene = load_scene(pl.LAYOUTS[0])[0]
    t_end = scene.time.t_end * pl.SOURCE_PAPER_SPEED / speed if speed != pl.SOURCE_PAPER_SPEED else None
    out = pl.overrides(speed, t_end) + [f"discretisation.dx={dx!r}"]
    if seed is not None:
        out.append(f"grains[0].seed={int(seed)}")
    return out


def jobs_for(dxs, seeds, layouts=None) -> list[tuple[float, str, int | None]]:
    """(dx, layout, seed or None) of every run, dx by dx in the order given."""
    layouts = layouts or (*DETERMINISTIC, RANDOM)
    out = []
    for dx in dxs:
        for name in layouts:
            out += [(dx, name, s) for s in seeds] if name == RANDOM else [(dx, name, None)]
    return out


class _LoadSampler:
    """The 1-minute load average every `every` seconds while a run goes on."""

    def __init__(self, every: float = 15.0):
        self.every, self.samples, self._stop = every, [os.getloadavg()[0]], threading.Event()
        self._t = threading.Thread(target=self._loop, daemon=True)
        self._t.start()

    def _loop(self):
        while not self._stop.wait(self.every):
            self.samples.append(os.getloadavg()[0])

    def stop(self) -> dict:
        self._stop.set()
        self._t.join()
        s = self.samples + [os.getloadavg()[0]]
        return {"load1_start": s[0], "load1_end": s[-1], "load1_mean": float(np.mean(s)), "load1_max": max(s),
                "samples": len(s)}


def run_one(work: Path, dx: float, layout: str, seed: int | None, reuse: bool = True) -> dict:
    """`awj run` one layout (a subprocess, at nice priority inherited from the caller); the sidecar JSON
    records the overrides, wall time, load and exit code. A finished run (sidecar with rc 0) is kept."""
    folder = work / dx_folder(dx)
    folder.mkdir(parents=True, exist_ok=True)
    name = run_name(layout, seed)
    h5, side = folder / f"{name}.h5", folder / f"{name}.json"
    if reuse and side.is_file() and h5.is_file():
        rec = json.loads(side.read_text())
        if rec.get("rc") == 0:
            return rec
    partial = h5.with_name(h5.name + ".partial")
    if partial.is_file() and time.time() - partial.stat().st_mtime < 120:  # another runner has it now
        print(f"{name} dx {dx * 1e6:g} um: running elsewhere, skipped", flush=True)
        return {"layout": layout, "seed": seed, "dx_m": dx, "rc": None, "skipped": "running elsewhere"}
    sets = run_overrides(dx, seed)
    cmd = [sys.executable, "-c", "import sys; from awj_jax.cli import main; sys.exit(main(sys.argv[1:]))",
           "run", layout, "--out", str(h5), "--overwrite", "--quiet", "--no-plots", "--yes"]
    for s in sets:
        cmd += ["--set", s]
    started = time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())
    load = _LoadSampler()
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    rec = {"layout": layout, "seed": seed, "dx_m": dx, "file": f"{dx_folder(dx)}/{h5.name}", "overrides": sets,
           "rc": proc.returncode, "wall_s": wall, "started_utc": started, "load": load.stop(),
           "stderr_tail": proc.stderr[-2000:] if proc.returncode else ""}
    side.write_text(json.dumps(rec, indent=2) + "\n")
    print(f"{name} dx {dx * 1e6:g} um: rc {proc.returncode}, {wall:.0f} s, load {rec['load']['load1_mean']:.2f}",
          flush=True)
    return rec


def run_all(work: Path, jobs, n_jobs: int = 2) -> list[dict]:
    with ThreadPoolExecutor(max_workers=max(1, n_jobs)) as ex:
        return list(ex.map(lambda j: run_one(work, *j), jobs))


def layout_check(dxs, seeds) -> dict:
    """Whether a layout is the same at every dx: the grain centres and angles each scene draws
    (``grain_placement``) and, from the built particles, the block extents (outermost particle +- half its
    spacing) and particle counts, per layout (the random one per seed)."""
    from awj_jax.config import load_scene
    from awj_jax.lattice import block_spacing
    from awj_jax.scene import build
    from awj_jax.scene_grains import grain_placement

    out = {}
    for layout in (*DETERMINISTIC, RANDOM):
        for seed in (seeds if layout == RANDOM else [None]):
            per_dx = {}
            for dx in dxs:
                scene = load_scene(layout, run_overrides(dx, seed))[0]
                _, centres, angles, _ = grain_placement(scene, 0)
                built = build(scene)
                x = np.asarray(built.particles.x) + np.asarray(built.origin)
                ext = []
                for b, blk in enumerate(scene.blocks):
                    sx, sy = block_spacing(blk, dx)
                    xb = x[built.block == b]
                    ext.append([float(xb[:, 0].min() - sx / 2), float(xb[:, 1].min() - sy / 2),
                                float(xb[:, 0].max() + sx / 2), float(xb[:, 1].max() + sy / 2)])
                per_dx[dx] = {"centres": np.asarray(centres), "angles": np.asarray(angles), "extents": np.array(ext),
                              "n_particles": int(built.particles.x.shape[0]),
                              "n_grain_nodes": int((np.asarray(built.particles.body) >= 0).sum())}
            ref = per_dx[dxs[0]]

            def most(key, ref=ref, per_dx=per_dx):
                return max(float(np.abs(v[key] - ref[key]).max()) for v in per_dx.values())

            out[run_name(layout, seed)] = {
                "max_centre_difference_m": most("centres"), "max_angle_difference_rad": most("angles"),
                "max_block_extent_difference_m": most("extents"),
                "n_grains": int(len(ref["centres"])),
                "n_particles": {f"{dx:g}": v["n_particles"] for dx, v in per_dx.items()},
                "n_grain_nodes": {f"{dx:g}": v["n_grain_nodes"] for dx, v in per_dx.items()}}
    return out


# --------------------------------------------------------------------------------------------- statistics

def t_quantile(dof: int) -> float:
    """Two-sided 95 % Student-t quantile t_{0.975}(dof): the table for dof 1-30, beyond it the Cornish-Fisher
    expansion about the normal quantile (error < 1e-4 there)."""
    if dof < 1:
        raise ValueError(f"a t interval needs dof >= 1, got {dof}")
    if dof <= len(T975):
        return T975[dof - 1]
    z = 1.959963985
    return z + (z ** 3 + z) / (4 * dof) + (5 * z ** 5 + 16 * z ** 3 + 3 * z) / (96 * dof ** 2)


def summary_stats(values) -> dict:
    """n, mean, std (n - 1), the 95 % Student-t interval of the mean [lo, hi] and CV = std / |mean| of the
    finite values (interval and std None below n = 2)."""
    v = np.asarray([x for x in values if x is not None and math.isfinite(x)], float)
    n = int(v.size)
    out = {"n": n, "mean": float(v.mean()) if n else None, "std": None, "ci95": None, "half_width": None,
           "cv": None, "t": None}
    if n >= 2:
        std = float(v.std(ddof=1))
        t = t_quantile(n - 1)
        h = t * std / math.sqrt(n)
        out.update(std=std, t=t, half_width=h, ci95=[out["mean"] - h, out["mean"] + h],
                   cv=std / abs(out["mean"]) if out["mean"] else None)
    return out


def interval_verdict(ci, margin: float) -> str:
    """'holds' if the whole interval lies above +margin, 'contradicted' if it lies below -margin, else
    'undecided' (also without an interval)."""
    if ci is None:
        return "undecided"
    lo, hi = ci
    if lo > margin:
        return "holds"
    if hi < -margin:
        return "contradicted"
    return "undecided"


def overall_verdict(verdicts) -> str:
    """A claim holds only if it holds at every resolution; contradicted if contradicted at every one."""
    verdicts = list(verdicts)
    if verdicts and all(v == "holds" for v in verdicts):
        return "holds"
    if verdicts and all(v == "contradicted" for v in verdicts):
        return "contradicted"
    return "undecided"


def claim_differences(cmp: dict) -> dict:
    """Each claim's difference from one paper_layouts.compare result, positive = the source paper's claim:
    (1) single row centre - side depth at the last level [m]; (2) taper random - uniform at the last level
    [deg]; (3) dent RMS random - uniform at the first level [m]."""
    first, last = cmp["by_level"][0], cmp["by_level"][-1]
    single = last["paper-single-row"]
    return {"claim1_m": single["centre_depth_m"] - single["side_depth_m"],
            "claim2_deg": last[RANDOM]["taper_deg"] - last["paper-uniform"]["taper_deg"],
            "claim3_m": first[RANDOM]["flatness_m"] - first["paper-uniform"]["flatness_m"]}


CLAIMS = (
    ("claim1_m", "a single row cuts a V-shaped slit: deeper at the centre than at the sides",
     "single row: centre depth - side depth at the last level [m]"),
    ("claim2_deg", "the random layout's slit has a larger taper than the uniform one's",
     "taper random - taper uniform at the last level [deg]"),
    ("claim3_m", "the uniform layout's initial dent is flatter than the random one's",
     "dent RMS under the jet, random - uniform, at the first level [m]"),
)


SHORT = {"claim1_m": ("(1) single row cuts a V", "centre - side depth, last level"),
         "claim2_deg": ("(2) random's taper > uniform's", "taper random - uniform, last level"),
         "claim3_m": ("(3) uniform's first dent flatter", "dent RMS random - uniform, first level")}


def margin_of(key: str, dx: float) -> float:
    return pl.MARGIN_DEG if key.endswith("_deg") else pl.MARGIN_DX * dx


def single_row_spread(path: Path, level: float, jet_half_width: float, dx: float) -> dict:
    """Claim 1's only uncertainty: the single row's centre - side depth over its snapshots whose dent area is
    at or beyond `level` (a spread over time, not a seed interval)."""
    from awj_jax.io import read_run
    from awj_jax.plots import read_kerf

    k = read_kerf(read_run(path))
    vals = []
    for prof in k["profiles"]:
        if pl.dent_area(prof, k["surface0"], dx) >= level * (1 - 1e-9):
            c, s = pl.centre_to_side(k["centres"], prof, k["surface0"], jet_half_width)
            vals.append(c - s)
    return {"level_m2": level, "snapshots": len(vals), "min_m": min(vals) if vals else None,
            "max_m": max(vals) if vals else None, "values_m": vals}


# --------------------------------------------------------------------------------------------- analysis

def _sidecar(work: Path, dx: float, layout: str, seed: int | None) -> dict | None:
    side = work / dx_folder(dx) / f"{run_name(layout, seed)}.json"
    if not side.is_file():
        return None
    rec = json.loads(side.read_text())
    return rec if rec.get("rc") == 0 and (work / rec["file"]).is_file() else None


def final_values(path: Path) -> dict:
    from awj_jax.io import read_run

    t = read_run(path).tables["kerf"]
    return {"depth_m": float(t["depth"][-1]), "top_width_m": float(t["top_width"][-1]),
            "taper_deg": float(t["taper_deg"][-1]), "removed_area_m2": float(t["removed_area"][-1])}


def analyse_dx(work: Path, dx: float, seeds, jet_half_width: float) -> dict:
    """Every seed's comparison at one dx, the claims' differences and their statistics."""
    det = {n: _sidecar(work, dx, n, None) for n in DETERMINISTIC}
    rnd = {s: _sidecar(work, dx, RANDOM, s) for s in seeds}
    out = {"dx_m": dx, "missing": [run_name(n, None) for n, r in det.items() if r is None]
           + [run_name(RANDOM, s) for s, r in rnd.items() if r is None], "per_seed": {}}
    if any(r is None for r in det.values()):
        return out
    done = {s: r for s, r in rnd.items() if r is not None}
    for s, r in done.items():
        runs = {n: {"path": work / det[n]["file"]} for n in DETERMINISTIC}
        runs[RANDOM] = {"path": work / r["file"]}
        cmp = pl.compare(runs, jet_half_width, dx)
        diff = claim_differences(cmp)
        first, last = cmp["by_level"][0], cmp["by_level"][-1]
        out["per_seed"][str(s)] = {**diff, "levels_m2": cmp["levels_m2"], "basis": cmp["basis"],
                                   "final_dent_area_m2": cmp["final_dent_area_m2"],
                                   "taper_random_deg": last[RANDOM]["taper_deg"],
                                   "taper_uniform_deg": last["paper-uniform"]["taper_deg"],
                                   "rms_random_m": first[RANDOM]["flatness_m"],
                                   "rms_uniform_m": first["paper-uniform"]["flatness_m"],
                                   "snapshots_last_level": {n: last[n]["snapshot"] for n in last},
                                   "final": final_values(work / r["file"])}
    stats, verdicts = {}, {}
    for key, _, _ in CLAIMS[1:]:
        stats[key] = summary_stats([v[key] for v in out["per_seed"].values()])
        verdicts[key] = interval_verdict(stats[key]["ci95"], margin_of(key, dx))
    # claim 1: one deterministic layout; its value at the last level every run of this dx reached
    level = min(min(v["final_dent_area_m2"].values()) for v in out["per_seed"].values()) if done else math.nan
    spread = single_row_spread(work / det["paper-single-row"]["file"], level, jet_half_width, dx)
    c1 = [v["claim1_m"] for v in out["per_seed"].values()]
    m1 = margin_of("claim1_m", dx)
    value = spread["values_m"][0] if spread["values_m"] else math.nan
    out["claim1"] = {"value_m": value, "note": "one deterministic layout: no seed interval. value_m is the "
                     "single row's centre - side depth at its first snapshot reaching the smallest final dent "
                     "area of every run at this dx; snapshot_spread is the range over its snapshots at or beyond "
                     "that level (a spread over time, not a confidence interval); per_comparison_m the value at "
                     "the last level of each seed's comparison",
                     "snapshot_spread": spread, "per_comparison_m": c1,
                     "verdict": "holds" if spread["min_m"] is not None and spread["min_m"] > m1 else
                     "contradicted" if spread["max_m"] is not None and spread["max_m"] < -m1 else "undecided",
                     "verdict_rule": "holds if every snapshot at or beyond the level exceeds the margin, contradicted "
                                     "if every one is below -margin, else undecided"}
    verdicts["claim1_m"] = out["claim1"]["verdict"]
    out.update(stats=stats, verdicts=verdicts,
               margins={k: margin_of(k, dx) for k, _, _ in CLAIMS},
               random_final={q: summary_stats([v["final"][q] for v in out["per_seed"].values()])
                             for q in ("depth_m", "top_width_m", "taper_deg", "removed_area_m2")},
               deterministic_final={n: final_values(work / det[n]["file"]) for n in DETERMINISTIC})
    return out


def probe_info(work: Path, rel: str) -> dict:
    """A timing run stopped early (``--probe dx7um/paper-random_s1``): its sidecar and how far it got (the last
    snapshot time of its .partial file against its t_end)."""
    import h5py

    rec = json.loads((work / f"{rel}.json").read_text())
    t_end = float(next(o for o in rec["overrides"] if o.startswith("time.t_end=")).split("=", 1)[1])
    partial = work / f"{rec['file']}.partial"
    reached = None
    if partial.is_file():
        with h5py.File(partial, "r", locking=False) as f:
            reached = max(float(g.attrs["time"]) for g in f["snapshots"].values())
    rec.pop("stderr_tail", None)
    return {**rec, "t_end_s": t_end, "simulated_s": reached,
            "fraction_done": reached / t_end if reached is not None else None}


def analyse_main(args) -> int:
    from machine import machine_info

    from awj_jax.config import load_scene

    scene = load_scene(pl.LAYOUTS[0])[0]
    jet = scene.blocks[pl.JET_BLOCK]
    half = 0.5 * (jet.upper[0] - jet.lower[0])
    runs = []
    for dx, layout, seed in jobs_for(args.dx, args.seeds):
        side = args.work / dx_folder(dx) / f"{run_name(layout, seed)}.json"
        rec = json.loads(side.read_text()) if side.is_file() else {"layout": layout, "seed": seed, "dx_m": dx,
                                                                    "overrides": run_overrides(dx, seed), "rc": None}
        runs.append({k: v for k, v in rec.items() if k != "stderr_tail" or v})
    by_dx = {f"{dx:g}": analyse_dx(args.work, dx, args.seeds, half) for dx in args.dx}
    overall = {k: overall_verdict(r.get("verdicts", {}).get(k, "undecided") for r in by_dx.values())
               for k, _, _ in CLAIMS}
    walls = [r["wall_s"] for r in runs if r.get("rc") == 0]
    out = {"speed_m_s": SPEED, "precision": scene.discretisation.precision, "dx_m": args.dx, "seeds": args.seeds,
           "note": args.note, "machine": machine_info(jax_runtime=False), "work_folder": args.work.name,
           "command": "python benchmarks/paper_claims.py run|analyse --dx " + " ".join(f"{d:g}" for d in args.dx)
           + f" --seeds {min(args.seeds)}-{max(args.seeds)} --work WORK",
           "confidence": CONFIDENCE, "claims": [{"key": k, "claim": c, "difference": d} for k, c, d in CLAIMS],
           "verdict_rule": "per dx: holds if the whole 95 % t interval of the mean difference lies above the margin "
                           "(0.1 dx for lengths, 1 deg for the taper), contradicted if below -margin, else undecided; "
                           "overall: holds only if it holds at every dx",
           "layout_check": layout_check(list(args.dx) + [d for d in args.check_dx if d not in args.dx], args.seeds),
           "runs": runs, "total_wall_s": float(sum(walls)),
           "missing_runs": [f"{dx_folder(r['dx_m'])}/{run_name(r['layout'], r['seed'])}" for r in runs
                            if r.get("rc") != 0],
           "probes": [probe_info(args.work, p) for p in args.probe],
           "by_dx": by_dx, "overall": overall}
    args.out.write_text(json.dumps(out, indent=1) + "\n")
    figure(out, args.out.with_suffix(".png"))
    print(json.dumps({"overall": overall, "verdicts": {d: r.get("verdicts") for d, r in by_dx.items()},
                      "missing": out["missing_runs"]}, indent=1))
    return 0


def figure(result: dict, path: Path) -> Path:
    """One panel per claim: each resolution's per-seed differences (claim 1: the single row's value and its
    snapshot spread, no seed interval), their mean and 95 % t interval, and the +-margin band."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(13, 4), layout="constrained")
    for ax, key in zip(axes, (c[0] for c in CLAIMS)):
        scale, unit = (1.0, "deg") if key.endswith("_deg") else (1e6, "µm")
        for i, (d, r) in enumerate(result["by_dx"].items()):
            dx = float(d)
            m = margin_of(key, dx) * scale
            ax.fill_between([i - 0.4, i + 0.4], -m, m, color="0.85", lw=0)
            if key == "claim1_m":
                c1 = r.get("claim1")
                if c1 and c1["snapshot_spread"]["values_m"]:
                    sp = np.asarray(c1["snapshot_spread"]["values_m"]) * scale
                    ax.plot(np.full(sp.size, i + 0.12), sp, ".", color="0.5",
                            label="snapshots beyond the level" if i == 0 else None)
                    ax.plot(i, c1["value_m"] * scale, "D", color="C3", label="value at the level" if i == 0 else None)
                continue
            vals = [v[key] * scale for v in r.get("per_seed", {}).values()]
            ax.plot(np.full(len(vals), i - 0.12), vals, "o", ms=4, color="C0", alpha=0.7,
                    label="per seed" if i == 0 else None)
            st = r.get("stats", {}).get(key)
            if st and st["ci95"]:
                ax.errorbar(i + 0.12, st["mean"] * scale, yerr=st["half_width"] * scale, fmt="s", color="C3",
                            capsize=5, label="mean, 95 % t interval" if i == 0 else None)
            elif st and st["mean"] is not None:
                ax.plot(i + 0.12, st["mean"] * scale, "s", color="C3")
        ax.axhline(0.0, color="k", lw=0.6)
        ax.set_xticks(range(len(result["by_dx"])),
                      [f"dx {float(d) * 1e6:g} µm\n{result['by_dx'][d].get('verdicts', {}).get(key, 'missing')}"
                       for d in result["by_dx"]])
        ax.set_xlim(-0.6, len(result["by_dx"]) - 0.4)
        ax.set_ylabel(f"{SHORT[key][1]} [{unit}]")
        ax.set_title(f"{SHORT[key][0]}\n(> 0: the source paper's claim; grey: ±margin)", fontsize="small")
        ax.legend(fontsize="x-small")
    fig.savefig(path, dpi=130)
    plt.close(fig)
    return path


# --------------------------------------------------------------------------------------------- command line

def parse_seeds(text: str) -> list[int]:
    """'1-8' or '1,3,5' -> a list of seeds."""
    out = []
    for part in text.split(","):
        a, _, b = part.partition("-")
        out += list(range(int(a), int(b) + 1)) if b else [int(a)]
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("stage", choices=("run", "analyse", "figure"), help="figure: redraw the PNG from the JSON")
    ap.add_argument("--dx", type=float, nargs="+", default=[10e-6, 7e-6], help="resolutions [m]")
    ap.add_argument("--seeds", type=parse_seeds, default=parse_seeds("1-8"), help="random seeds, e.g. 1-8")
    ap.add_argument("--layouts", nargs="+", choices=(*DETERMINISTIC, RANDOM), help="run only these layouts")
    ap.add_argument("--work", type=Path, required=True, help="folder for the run files (outside the repository)")
    ap.add_argument("--jobs", type=int, default=1, help="runs at once")
    ap.add_argument("--out", type=Path, default=RESULTS / "paper_claims.json")
    ap.add_argument("--note", default="", help="a note for the JSON (e.g. why this dx pair)")
    ap.add_argument("--check-dx", type=float, nargs="*", default=[], help="more dx for the layout check only")
    ap.add_argument("--probe", nargs="*", default=[], help="timing runs stopped early, e.g. dx7um/paper-random_s1")
    args = ap.parse_args(argv)
    if args.stage == "run":
        run_all(args.work, jobs_for(args.dx, args.seeds, args.layouts), args.jobs)
        return 0
    if args.stage == "figure":
        figure(json.loads(args.out.read_text()), args.out.with_suffix(".png"))
        return 0
    return analyse_main(args)


if __name__ == "__main__":
    raise SystemExit(main())
