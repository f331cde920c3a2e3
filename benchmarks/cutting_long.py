"""The fed cut end to end: ``awj run cutting-long`` and its water-only control, depth against time, the books.

Runs, each as a user runs it (``awj run``, in this process, files in ``--work``):

* ``cutting-long``: the 600 m/s jet fed for 10 us with its grains arriving layer after layer;
* ``cutting-long-water``: the same jet without grains (``--set grains=[]``), the control that must not cut.

From their run files: the kerf depth and removed target mass against time (the kerf of the connected
target, kerf_history), the depth rate (least squares after the first arrival, and over the first and second
half of the run separately: a rate that falls means the cut slows), the removal rate and the erosion ratio
(awj_jax/erosion.py), the grains fed and dropped at the inlet, and the closure of the energy books
(E_box + E_out - E_0 - E_fed - W_inlet over E_fed). Writes ``results/cutting_long/summary.json`` and
``depth.png`` (both runs), and copies the run's own figures beside them.

    python benchmarks/cutting_long.py [--work runs/cutting_long] [--reuse]
    python benchmarks/cutting_long.py --set time.t_end=1e-6     # a shorter run (smoke test)
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from machine import machine_info  # noqa: E402

RESULTS = Path(__file__).resolve().parent / "results" / "cutting_long"
SCENE = "cutting-long"
FIGURES = ("depth", "kerf_profiles", "snapshot_material")


def run(path: Path, overrides: list[str], reuse: bool, before: dict) -> dict:
    """``awj run cutting-long`` to ``path`` (unless ``reuse`` and it exists: then the timing ``before`` of the
    previous summary): wall time and load."""
    from awj_jax.cli import main

    if reuse and path.exists():
        return {k: v for k, v in before.items() if k in ("wall_s_total", "load_before", "load_after")} | {
            "reused": True}
    load = os.getloadavg()
    args = ["run", SCENE, "--out", str(path), "--overwrite", "--quiet"]
    for o in overrides:
        args += ["--set", o]
    t0 = time.perf_counter()
    rc = main(args)
    if rc != 0:
        raise SystemExit(f"awj {' '.join(args)} returned {rc}")
    return {"wall_s_total": time.perf_counter() - t0, "load_before": load, "load_after": os.getloadavg()}


def facts(path: Path, grains: bool) -> dict:
    """The kerf table, rates and books of one run file."""
    from awj_jax.config import parse_scene
    from awj_jax.erosion import REMOVED, run_rates, slopes
    from awj_jax.io import read_run
    from awj_jax.rollout import total_energy

    r = read_run(path)
    scene = parse_scene(r.scene_toml)
    k = {c: np.asarray(v, float) for c, v in r.tables["kerf"].items()}
    d = {c: np.asarray(v, float) for c, v in r.diagnostics.items()}
    removed = sum(k[c] for c in REMOVED)
    books = total_energy(d)  # E_box + E_out - E_fed - W_inlet, per step: constant up to the integration error
    fed = d["inflow_kinetic"][-1] + d["inflow_internal"][-1] + d["inlet_work"][-1]
    out = {"file": str(path), "particles": int(r.meta["particles"]), "steps": int(len(d["time"])),
           "t_end_s": float(d["time"][-1]), "time_s": k["time"].tolist(), "depth_m": k["depth"].tolist(),
           "top_width_m": k["top_width"].tolist(), "removed_mass_kg_m": removed.tolist(),
           "final": {c: float(k[c][-1]) for c in ("depth", "top_width", "taper_deg", "removed_area")}
           | {"removed_mass_kg_m": float(removed[-1])},
           "energy_books": {"fed_J_m": float(fed), "miss_J_m": float(books[-1] - books[0]),
                            "miss_over_fed": float((books[-1] - books[0]) / fed)},
           "grains_fed": int(d.get("inflow_grains", [0])[-1]),
           "grains_dropped_at_inlet": int(d.get("inflow_blocked_grains", [0])[-1])}
    if grains:
        rates = run_rates(scene, r.tables["kerf"])
        t, t0 = k["time"], rates["t0"]
        mid = 0.5 * (t0 + t[-1])
        early = slopes(t[t <= mid], k["depth"][t <= mid], t0)[0]
        late = slopes(t[t >= mid], k["depth"][t >= mid], mid)[0]
        out["rates"] = rates | {"depth_rate_first_half_m_s": float(early), "depth_rate_second_half_m_s": float(late),
                                "halves_split_s": float(mid)}
    return out


def plot(runs: dict, path: Path) -> None:
    from matplotlib.figure import Figure

    fig = Figure(figsize=(9.0, 3.8), layout="constrained")
    ax1, ax2 = fig.subplots(1, 2)
    for (name, r), c in zip(runs.items(), ("C0", "C1")):
        t = 1e6 * np.asarray(r["time_s"])
        ax1.plot(t, 1e6 * np.asarray(r["depth_m"]), "o-", ms=3, color=c, label=name)
        ax2.plot(t, 1e6 * np.asarray(r["removed_mass_kg_m"]), "o-", ms=3, color=c, label=name)
    ax1.set(xlabel="t [us]", ylabel="kerf depth [um]", title="depth of the connected target")
    ax2.set(xlabel="t [us]", ylabel="removed target mass [mg/m]", title="detached + eroded + outflow")
    ax1.legend(fontsize="small")
    fig.savefig(path, dpi=150)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--work", type=Path, default=Path("runs/cutting_long"))
    ap.add_argument("--out", type=Path, default=RESULTS)
    ap.add_argument("--set", dest="overrides", action="append", default=[], help="scene override for both runs")
    ap.add_argument("--reuse", action="store_true", help="take existing run files in --work instead of running")
    ap.add_argument("--note", default="")
    args = ap.parse_args(argv)
    args.work.mkdir(parents=True, exist_ok=True)
    args.out.mkdir(parents=True, exist_ok=True)
    previous = args.out / "summary.json"
    before = json.loads(previous.read_text())["runs"] if previous.exists() else {}
    result = {"machine": machine_info(), "note": args.note, "overrides": args.overrides, "runs": {}}
    for name, extra, grains in ((SCENE, [], True), (f"{SCENE}-water", ["grains=[]", f"name={SCENE}-water"], False)):
        path = args.work / f"{name}.h5"
        timing = run(path, args.overrides + extra, args.reuse, before.get(name, {}))
        result["runs"][name] = facts(path, grains) | timing
        f = result["runs"][name]
        print(f"{name}: depth {1e6 * f['final']['depth']:.1f} um, removed {f['final']['removed_mass_kg_m']:.3g} kg/m, "
              f"energy books {100 * f['energy_books']['miss_over_fed']:.3f} % of the energy fed, "
              f"{f['grains_fed']} grains fed, {f['grains_dropped_at_inlet']} dropped", flush=True)
    plot(result["runs"], args.out / "depth.png")
    for fig in FIGURES:
        src = args.work / f"{SCENE}_{fig}.png"
        if src.exists():
            shutil.copyfile(src, args.out / f"{SCENE}_{fig}.png")
    csv = args.work / f"{SCENE}_kerf.csv"
    if csv.exists():
        shutil.copyfile(csv, args.out / csv.name)
    tmp = args.out / ".summary.json.tmp"
    tmp.write_text(json.dumps(result, indent=1))
    os.replace(tmp, args.out / "summary.json")
    print(f"wrote {args.out / 'summary.json'} and {args.out / 'depth.png'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
