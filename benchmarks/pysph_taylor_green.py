"""PySPH's ``taylor_green`` example as the peer of benchmarks/peers.py: its command line, its log, its output.

PySPH runs from its venv (pysph_venv.py) through ``subprocess``, one folder per run under
``benchmarks/results/pysph_runs/<label>`` (git-ignored; its log is ``taylor_green.log``). A timed run has
output disabled and its wall time is the log's ``Run took: X secs`` (``Solver.solve``: one initial
acceleration evaluation plus the PEC steps); an accuracy run writes output only at step 0 and at the last
step and reads the last file back with ``pysph.solver.utils.load`` in the venv.

Stdlib only.
"""

from __future__ import annotations

import json
import os
import re
import resource
import shutil
import subprocess
import time
from pathlib import Path

from machine import load_average, wait_quiet
from peer_venv import venv_python
from pysph_venv import VENV, log, pysph_executable

HERE = Path(__file__).resolve().parent
RUNS = HERE / "results" / "pysph_runs"

RE_NUMBER = 100.0  # PySPH's taylor_green default (--re)


def command(nx: int, steps: int | None, outdir: Path, with_output: bool, tf: float | None = None,
            venv: Path = VENV) -> list[str]:
    """``pysph run taylor_green`` on nx x nx particles with OpenMP, for ``steps`` steps or to time ``tf``,
    into ``outdir``; output disabled, or (``with_output``) written at step 0 and at the last step only."""
    cmd = [str(pysph_executable(venv)), "run", "taylor_green", "--nx", str(nx), "--openmp"]
    cmd += ["--tf", str(tf)] if tf is not None else ["--max-steps", str(steps)]
    if with_output:
        # dumps only at step 0 and at the final step (the solver always writes those two)
        cmd += ["--pfreq", str(10**9)]
    else:
        cmd += ["--disable-output"]
    return cmd + ["-q", "-d", str(outdir)]


def parse_log(text: str) -> dict:
    """What a ``taylor_green.log`` says: setup_s and run_s (the last 'Setup took' / 'Run took'), kernel,
    nnps, integrator, the equation class names, omp_schedule and particles_incl_periodic_ghosts; a key is
    absent where its line is."""
    out: dict = {}
    for key, pat in [
        ("setup_s", r"Setup took: ([0-9.eE+-]+) secs"),
        ("run_s", r"Run took: ([0-9.eE+-]+) secs"),
    ]:
        m = re.findall(pat, text)
        if m:
            out[key] = float(m[-1])
    for key, pat in [
        ("kernel", r"Using kernel:\n-+\n\s*(.+)\n"),
        ("nnps", r"Using nnps:\n-+\n\s*(.+)\n"),
        ("integrator", r"Using integrator:\n-+\n\s*(.+)\n"),
    ]:
        m = re.search(pat, text)
        if m:
            out[key] = m.group(1).strip()
    m = re.search(r"No of particles:\n\s*fluid: (\d+)", text)
    if m:
        out["particles_incl_periodic_ghosts"] = int(m.group(1))
    m = re.search(r"Using equations:\n-+\n(.*?)\n-{20,}", text, re.S)
    if m:
        out["equations"] = re.findall(r"(\w+)\(dest=", m.group(1))
    m = re.search(r"Using OpenMP schedule (\S+)", text)
    if m:
        out["omp_schedule"] = m.group(1)
    return out


def parse_stdout(text: str) -> dict:
    """The example's own ``nfluid = N, dt = DT`` line: particles and dt_printed (absent without it)."""
    m = re.search(r"nfluid = (\d+), dt = ([0-9.eE+-]+)", text)
    return {"particles": int(m.group(1)), "dt_printed": float(m.group(2))} if m else {}


def run(
    nx: int,
    steps: int,
    label: str,
    with_output: bool = False,
    threads: int | None = None,
    quiet_wait: float = 0.0,
    tf: float | None = None,
) -> dict:
    """One PySPH run in RUNS/label (emptied first): the command, OMP threads, return code, process wall
    and CPU/wall, the load before, and :func:`parse_log` / :func:`parse_stdout`; ``error`` if it failed."""
    outdir = RUNS / label
    if outdir.exists():
        shutil.rmtree(outdir)  # its log is opened in append mode
    outdir.mkdir(parents=True)
    cmd = command(nx, steps, outdir, with_output, tf)
    log(f"PySPH {label}: " + " ".join(cmd))
    env = dict(os.environ)
    if threads:
        env["OMP_NUM_THREADS"] = str(threads)
    busy = wait_quiet(quiet_wait, log=log)
    load = (load_average() or [None])[0]
    ru0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    r = subprocess.run(cmd, capture_output=True, text=True, cwd=outdir, env=env)
    wall = time.perf_counter() - t0
    ru1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (ru1.ru_utime - ru0.ru_utime) + (ru1.ru_stime - ru0.ru_stime)
    logf = outdir / "taylor_green.log"
    text = logf.read_text() if logf.exists() else ""
    res = {
        "label": label,
        "command": " ".join(cmd),
        "omp_num_threads": env.get("OMP_NUM_THREADS", f"unset ({os.cpu_count()} cores)"),
        "returncode": r.returncode,
        "process_wall_s": wall,
        # CPU seconds the PySPH process got per wall second: close to the thread
        # count on a quiet machine, lower when something else competes for the cores.
        "process_cpu_over_wall": cpu / wall if wall > 0 else None,
        "loadavg1_before": load,
        "cpu_busy_before": busy,
    }
    res.update(parse_log(text))
    res.update(parse_stdout(r.stdout))
    if r.returncode != 0 or "run_s" not in res:
        res["error"] = (r.stderr or r.stdout)[-2000:]
        log(f"  PySPH run failed (rc={r.returncode}): {res['error'][-400:]}")
    else:
        log(
            f"  run {res['run_s']:.2f} s, setup {res.get('setup_s', float('nan')):.2f} s, "
            f"process {wall:.1f} s"
        )
    return res


# Run in the PySPH venv with argv = [outdir, Re]: prints one JSON line about the last output file.
READ_BACK_CODE = r"""
import glob, json, math, os, sys
import numpy as np
from pysph.solver.utils import load
outdir, re_number = sys.argv[1], float(sys.argv[2])
files = sorted(glob.glob(os.path.join(outdir, "taylor_green_*.npz")),
               key=lambda f: int(f.rsplit("_", 1)[1].split(".")[0]))
d = load(files[-1])
f, sd = d["arrays"]["fluid"], d["solver_data"]
vmax = float(np.sqrt(f.u**2 + f.v**2).max())
t = float(sd["t"])
ex = math.exp(-8 * math.pi**2 * t / re_number)
out = {"file": os.path.basename(files[-1]), "t_end": t, "count": int(sd["count"]),
       "dt": float(sd["dt"]), "particles": int(f.get_number_of_particles()),
       "max_speed": vmax, "max_speed_exact": ex, "decay_rel_error": abs(vmax - ex) / ex,
       "h": float(f.h[0]), "dx": 1.0 / math.sqrt(f.get_number_of_particles())}
rp = os.path.join(outdir, "results.npz")
if os.path.exists(rp):
    r = np.load(rp)
    out["pysph_postprocess_linf_end"] = float(r["linf"][-1])
    out["pysph_postprocess_l1_end"] = float(r["l1"][-1])
print(json.dumps(out))
"""


def accuracy(nx: int, steps: int | None, threads: int | None = None, quiet_wait: float = 0.0,
             tf: float | None = None) -> dict:
    """A :func:`run` with output, for ``steps`` steps or to time ``tf``, plus what its last output file
    says (:data:`READ_BACK_CODE`): t_end, count, dt, max_speed against U exp(-8 pi^2 t / Re) as
    decay_rel_error, and PySPH's own post-processed L_inf / L_1 at the end; ``accuracy_error`` if the file
    cannot be read."""
    label = f"nx{nx}_tf{tf}_accuracy" if tf is not None else f"nx{nx}_s{steps}_accuracy"
    res = run(nx, steps, label, with_output=True, threads=threads, quiet_wait=quiet_wait, tf=tf)
    outdir = RUNS / res["label"]
    r = subprocess.run(
        [str(venv_python(VENV)), "-c", READ_BACK_CODE, str(outdir), str(RE_NUMBER)], capture_output=True,
        text=True
    )
    if r.returncode != 0:
        res["accuracy_error"] = r.stderr[-2000:]
        log(f"  could not read PySPH output: {r.stderr[-400:]}")
        return res
    res.update(json.loads(r.stdout.strip().splitlines()[-1]))
    log(
        f"  PySPH t_end={res['t_end']:.6g}, max|v|={res['max_speed']:.6f}, "
        f"decay error {res['decay_rel_error']:.3e}"
    )
    return res


def details(nx: int) -> dict:
    """Parameters of PySPH's examples/taylor_green.py at its defaults, for nx x nx particles:
    dx = L / nx, h = hdx dx, nu = U L / Re, dt = min(0.25 h / (c0 + U), 0.125 h^2 / nu, 0.25)."""
    c0, U, L, hdx = 10.0, 1.0, 1.0, 1.0
    dx = L / nx
    h = hdx * dx
    nu = U * L / RE_NUMBER
    dt = min(0.25 * h / (c0 + U), 0.125 * h * h / nu, 0.25)
    return {
        "example": "pysph.examples.taylor_green",
        "scheme": "tvf (TVFScheme: transport velocity formulation, Adami et al. 2013)",
        "kernel": "QuinticSpline(dim=2), support radius 3h",
        "hdx": hdx,
        "h": h,
        "dx": dx,
        "c0": c0,
        "p0": c0 * c0,
        "pb": c0 * c0,
        "re": RE_NUMBER,
        "nu": nu,
        "dt": dt,
        "dt_rule": "min(0.25 h/(c0+U), 0.125 h^2/nu, 0.25), fixed (no adaptive stepping)",
        "tf_default": 2.0,
        "precision": "float64",
        "periodic": "DomainManager periodic in x and y (ghost copies)",
    }
