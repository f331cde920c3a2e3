"""Side-by-side Taylor-Green vortex benchmark: awj_jax against PySPH.

What it measures
----------------
Both codes run the 2-D periodic Taylor-Green vortex (L = U = rho0 = 1, Re = 100,
``nx * nx`` particles on a lattice, no perturbation) for the same number of time
steps.  For each code we record

* ``wall_s``: the wall time of the time stepping only, one entry per repeat.
  For PySPH it is the ``Run took: X secs`` line of its log, i.e. ``Solver.solve``:
  one initial acceleration evaluation plus ``steps`` PEC steps, with output
  disabled.  Start-up (Python imports, Cython code generation + gcc compile,
  particle creation) is reported separately as ``setup_s`` / ``process_wall_s``.
  For awj_jax it is the ``wall_s`` that ``run_taylor_green`` returns.
* ``particle_steps_per_s``: ``particles * steps / min(wall_s)`` (best repeat).
* ``decay_rel_error``: ``|max|v|(t_end) - U exp(-8 pi^2 t_end / Re)| / U exp(...)``.
  For PySPH it comes from one extra run with output written only at step 0 and
  at the last step (``--pfreq`` larger than ``steps``), read back with
  ``pysph.solver.utils.load``; PySPH's own post-processing (``results.npz``,
  ``linf``) gives the same number and is recorded as a cross-check.

The two codes are alternated (PySPH, ours, PySPH, ours, ...) for ``--repeats``
rounds and the best of each is kept, so that a background load on the machine
hits both about equally.  ``ratio_awj_over_pysph`` is the ratio of the best
throughputs.

PySPH runs in its own git-ignored virtual environment ``benchmarks/.venv-pysph``,
which this script creates the first time (a few minutes: PySPH is built from its
PyPI sdist with gcc).  The recipe that works (Python 3.11, gcc 12):

    python3 -m venv benchmarks/.venv-pysph
    benchmarks/.venv-pysph/bin/pip install numpy==1.26.4 Cython==3.3.2 mako \\
        setuptools wheel cyarray==1.2 compyle==0.9.1 matplotlib
    benchmarks/.venv-pysph/bin/pip install --no-build-isolation pysph==1.0b2

Notes: PySPH's setup.py imports Cython and cimports cyarray, so it has to be built
with ``--no-build-isolation`` after those are installed; with Cython 0.29 its
``gpu_nnps_base`` extension does not compile (``ndarray.data`` under
``NPY_NO_DEPRECATED_API``), Cython 3 is fine; NumPy is kept below 2 so that no
PySPH source needs patching.  matplotlib is only used by the example's
post-processing.  gcc's OpenMP is picked up automatically ("Using OpenMP." in the
build log); the generated Cython for the example is compiled on the first run and
cached in ``~/.pysph/source``.

Reproduce
---------
    /work/venv/bin/python benchmarks/peers.py --setup-only     # build the PySPH venv
    /work/venv/bin/python benchmarks/peers.py --nx 200 --steps 500 --repeats 2

Results go to ``benchmarks/results/peers.json``; PySPH's run directories (logs,
output files) to ``benchmarks/results/pysph_runs/`` (git-ignored).

Fairness notes
--------------
* PySPH's example uses a fixed time step ``dt = min(0.25 h / (c0 + U),
  0.125 h^2 / nu)`` with ``h = hdx * dx``, ``hdx = 1``, ``c0 = 10 U``; at nx = 200
  that is 1.13636e-4, so ``steps`` steps end at ``t = steps * dt``.  The JSON
  records both codes' ``t_end``; the comparison is only like-for-like when they
  match (``same_t_end``).
* PySPH's default scheme here is TVF (transport-velocity formulation) with the
  quintic spline kernel (radius 3h), summation density, ``p = p0 (rho/rho0 - 1)``
  with background pressure ``pb = p0 = c0^2 rho0``, Morris viscosity and the
  TVF artificial stress, integrated with a PEC kick-drift-kick scheme: one
  neighbour search and one force evaluation per step.  It runs in float64.
* PySPH uses OpenMP over all cores (``OMP_NUM_THREADS`` if set, or
  ``--pysph-threads``); JAX on CPU uses its own thread pool.  The two never run at
  the same time.
* Run it on an otherwise idle machine.  With another process busy on one of the
  2 cores, PySPH's OpenMP steps were seen to become up to 10x slower (its threads
  wait for each other at every parallel loop), far more than a fair share would
  explain.  ``--quiet-wait S`` waits up to S seconds before each timed run for the
  cores to be idle; every run records ``cpu_busy_before``, ``loadavg1_before`` and,
  for PySPH, ``process_cpu_over_wall`` (about 2 on a quiet 2-core machine).

Standard library + numpy only; PySPH is driven through ``subprocess``.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import re
import resource
import shutil
import subprocess
import sys
import time
from pathlib import Path

from machine import cpu_model

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
VENV = HERE / ".venv-pysph"
VENV_PY = VENV / "bin" / "python"
VENV_PYSPH = VENV / "bin" / "pysph"
RESULTS = HERE / "results"
RUNS = RESULTS / "pysph_runs"
OUT_JSON = RESULTS / "peers.json"

RE_NUMBER = 100.0  # PySPH's taylor_green default (--re)

# Exact versions this recipe was checked with.  Cython>=3 is needed (0.29 fails on
# gpu_nnps_base.pyx); NumPy<2 keeps PySPH's sources unpatched.
PYSPH_BUILD_DEPS = [
    "numpy==1.26.4",
    "Cython==3.3.2",
    "mako",
    "setuptools",
    "wheel",
    "cyarray==1.2",
    "compyle==0.9.1",
    "matplotlib",  # only for the example's post_process(); installed alongside numpy==1.26.4
]
PYSPH_SPEC = "pysph==1.0b2"


def log(msg: str) -> None:
    print(f"[peers] {msg}", flush=True)


def _cpu_busy(interval: float = 1.5) -> float | None:
    """Fraction of all cores busy over ``interval`` seconds (from /proc/stat)."""

    def sample() -> tuple[int, int]:
        vals = [int(v) for v in Path("/proc/stat").read_text().splitlines()[0].split()[1:]]
        idle = vals[3] + (vals[4] if len(vals) > 4 else 0)
        return sum(vals), idle

    try:
        t0, i0 = sample()
        time.sleep(interval)
        t1, i1 = sample()
    except (OSError, ValueError, IndexError):
        return None
    return 1.0 - (i1 - i0) / max(t1 - t0, 1)


def wait_quiet(max_wait: float, threshold: float = 0.15) -> float | None:
    """Wait (up to ``max_wait`` s) until other processes leave the cores idle.

    Returns the last busy fraction measured.  Timings taken while another process
    is busy are badly distorted, PySPH's OpenMP ones especially (its threads wait
    for each other at every parallel loop: 10x slower steps were seen here).
    """
    t_end = time.monotonic() + max_wait
    busy = _cpu_busy()
    while busy is not None and busy > threshold and time.monotonic() < t_end:
        time.sleep(5.0)
        busy = _cpu_busy()
    if busy is not None and busy > threshold:
        log(f"WARNING: cores {100 * busy:.0f}% busy before this run: timing will be distorted")
    return busy


def _loadavg1() -> float | None:
    try:
        return float(Path("/proc/loadavg").read_text().split()[0])
    except (OSError, ValueError, IndexError):
        return None


# --------------------------------------------------------------------------- setup


def _venv_ok() -> bool:
    if not (VENV_PY.exists() and VENV_PYSPH.exists()):
        return False
    r = subprocess.run([str(VENV_PY), "-c", "import pysph, pysph.base.nnps"], capture_output=True)
    return r.returncode == 0


def _pip(*args: str) -> None:
    cmd = [str(VENV_PY), "-m", "pip", "install", *args]
    log("$ " + " ".join(cmd))
    t0 = time.perf_counter()
    r = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    if r.returncode != 0:
        tail = "\n".join(line for line in r.stdout.splitlines() if "is ignored" not in line)[-4000:]
        raise SystemExit(f"[peers] pip failed ({r.returncode}):\n{tail}")
    log(f"  done in {time.perf_counter() - t0:.0f} s")


def patch_pysph() -> list[str]:
    """Idempotent fixes to the installed PySPH copy (in the ignored venv).

    None are needed with the pinned NumPy<2 / Cython 3 recipe; this is the place
    to add one (documented, applied by text substitution, re-runnable) if a
    future NumPy/Cython breaks an example.  Returns the list of patches applied.
    """
    return []


def setup_pysph_venv() -> None:
    """Create ``benchmarks/.venv-pysph`` with PySPH built from PyPI (idempotent)."""
    if _venv_ok():
        log(f"PySPH venv present: {VENV}")
        patch_pysph()
        return
    t0 = time.perf_counter()
    if not VENV_PY.exists():
        base = getattr(sys, "_base_executable", None) or shutil.which("python3") or sys.executable
        log(f"creating venv {VENV} with {base}")
        subprocess.run([base, "-m", "venv", str(VENV)], check=True)
    log("installing PySPH build dependencies")
    _pip(*PYSPH_BUILD_DEPS)
    log(f"building {PYSPH_SPEC} from source with gcc (about 2-4 minutes on 2 cores)")
    _pip("--no-build-isolation", *PYSPH_BUILD_DEPS[:2], PYSPH_SPEC)
    if not _venv_ok():
        raise SystemExit("[peers] PySPH installed but does not import; see the pip output above")
    patch_pysph()
    log(f"PySPH venv ready in {time.perf_counter() - t0:.0f} s")


def pysph_versions() -> dict:
    code = (
        "import json, numpy, Cython, pysph, compyle, cyarray\n"
        "print(json.dumps({'pysph': pysph.__version__, 'numpy': numpy.__version__,"
        " 'cython': Cython.__version__, 'compyle': getattr(compyle, '__version__', '?'),"
        " 'cyarray': getattr(cyarray, '__version__', '?')}))"
    )
    r = subprocess.run([str(VENV_PY), "-c", code], capture_output=True, text=True)
    if r.returncode != 0:
        return {"error": r.stderr.strip()[-500:]}
    return json.loads(r.stdout.strip().splitlines()[-1])


# --------------------------------------------------------------------------- PySPH


def _pysph_cmd(nx: int, steps: int | None, outdir: Path, with_output: bool, tf: float | None = None) -> list[str]:
    cmd = [str(VENV_PYSPH), "run", "taylor_green", "--nx", str(nx), "--openmp"]
    cmd += ["--tf", str(tf)] if tf is not None else ["--max-steps", str(steps)]
    if with_output:
        # dumps only at step 0 and at the final step (the solver always writes those two)
        cmd += ["--pfreq", str(10**9)]
    else:
        cmd += ["--disable-output"]
    return cmd + ["-q", "-d", str(outdir)]


def _parse_pysph_log(text: str) -> dict:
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


def run_pysph(
    nx: int,
    steps: int,
    label: str,
    with_output: bool = False,
    threads: int | None = None,
    quiet_wait: float = 0.0,
    tf: float | None = None,
) -> dict:
    outdir = RUNS / label
    if outdir.exists():
        shutil.rmtree(outdir)  # its log is opened in append mode
    outdir.mkdir(parents=True)
    cmd = _pysph_cmd(nx, steps, outdir, with_output, tf)
    log(f"PySPH {label}: " + " ".join(cmd))
    env = dict(os.environ)
    if threads:
        env["OMP_NUM_THREADS"] = str(threads)
    busy = wait_quiet(quiet_wait)
    load = _loadavg1()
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
    res.update(_parse_pysph_log(text))
    m = re.search(r"nfluid = (\d+), dt = ([0-9.eE+-]+)", r.stdout)
    if m:
        res["particles"] = int(m.group(1))
        res["dt_printed"] = float(m.group(2))
    if r.returncode != 0 or "run_s" not in res:
        res["error"] = (r.stderr or r.stdout)[-2000:]
        log(f"  PySPH run failed (rc={r.returncode}): {res['error'][-400:]}")
    else:
        log(
            f"  run {res['run_s']:.2f} s, setup {res.get('setup_s', float('nan')):.2f} s, "
            f"process {wall:.1f} s"
        )
    return res


_ACCURACY_CODE = r"""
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


def pysph_accuracy(nx: int, steps: int | None, threads: int | None = None, quiet_wait: float = 0.0,
                   tf: float | None = None) -> dict:
    label = f"nx{nx}_tf{tf}_accuracy" if tf is not None else f"nx{nx}_s{steps}_accuracy"
    res = run_pysph(nx, steps, label, with_output=True, threads=threads, quiet_wait=quiet_wait, tf=tf)
    outdir = RUNS / res["label"]
    r = subprocess.run(
        [str(VENV_PY), "-c", _ACCURACY_CODE, str(outdir), str(RE_NUMBER)], capture_output=True, text=True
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


# --------------------------------------------------------------------------- ours


def run_ours(nx: int, steps: int | None, dtype: str, quiet_wait: float = 0.0, t_end: float = 2.0) -> dict:
    """Our Taylor-Green via awj_jax.validation.taylor_green.run_taylor_green."""
    cmd = (f"awj_jax.validation.taylor_green.run_taylor_green(nx={nx}, steps={steps}, dtype={dtype!r}, "
           f"t_end={t_end})")
    if str(REPO) not in sys.path:
        sys.path.insert(0, str(REPO))
    try:
        from awj_jax.validation.taylor_green import run_taylor_green
    except Exception as exc:  # not written yet, or broken
        msg = f"cannot import awj_jax.validation.taylor_green.run_taylor_green: {type(exc).__name__}: {exc}"
        log(msg)
        return {"command": cmd, "error": msg}
    log(f"ours: {cmd}")
    busy = wait_quiet(quiet_wait)
    load = _loadavg1()
    t0 = time.perf_counter()
    try:
        out = run_taylor_green(nx=nx, steps=steps, dtype=dtype, t_end=t_end)
    except Exception as exc:
        msg = f"run_taylor_green raised {type(exc).__name__}: {exc}"
        log(msg)
        return {"command": cmd, "error": msg}
    res = {k: (v.item() if hasattr(v, "item") else v) for k, v in dict(out).items()}
    res = {k: v for k, v in res.items() if isinstance(v, (int, float, str, bool, list, dict, type(None)))}
    res["command"] = cmd
    res["call_wall_s"] = time.perf_counter() - t0
    res["loadavg1_before"] = load
    res["cpu_busy_before"] = busy
    log(
        f"  wall {res.get('wall_s', float('nan')):.2f} s (call {res['call_wall_s']:.1f} s), "
        f"decay error {res.get('decay_rel_error', float('nan')):.3e}"
    )
    return res


# --------------------------------------------------------------------------- report


def machine_info() -> dict:
    cpu = cpu_model()
    info = {
        "platform": platform.platform(),
        "cpu_model": cpu,
        "cpu_count": os.cpu_count(),
        "affinity_cpus": len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else None,
        "omp_num_threads_env": os.environ.get("OMP_NUM_THREADS"),
        "python": platform.python_version(),
        "loadavg_at_start": Path("/proc/loadavg").read_text().split()[:3]
        if Path("/proc/loadavg").exists()
        else None,
    }
    try:
        from importlib.metadata import version

        for pkg in ("jax", "jaxlib", "numpy"):
            try:
                info[f"{pkg}_version"] = version(pkg)
            except Exception:
                info[f"{pkg}_version"] = None
    except ImportError:
        pass
    try:
        info["gcc"] = subprocess.run(
            ["gcc", "--version"], capture_output=True, text=True
        ).stdout.splitlines()[0]
    except (OSError, IndexError):
        info["gcc"] = None
    return info


def pysph_details(nx: int) -> dict:
    """Parameters of PySPH's examples/taylor_green.py at its defaults."""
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


def _best(walls: list[float]) -> float | None:
    walls = [w for w in walls if w is not None and math.isfinite(w)]
    return min(walls) if walls else None


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--nx", type=int, default=200, help="particles per side (N = nx^2), default 200")
    ap.add_argument("--steps", type=int, default=500, help="time steps, default 500")
    ap.add_argument("--repeats", type=int, default=2, help="alternating rounds, default 2")
    ap.add_argument("--dtype", default="float32", help="dtype for awj_jax (default float32)")
    ap.add_argument("--setup-only", action="store_true", help="only create the PySPH venv and warm its cache")
    ap.add_argument(
        "--pysph-threads", type=int, default=None, help="OMP_NUM_THREADS for PySPH (default: all cores)"
    )
    ap.add_argument(
        "--quiet-wait",
        type=float,
        default=0.0,
        help="before each timed run wait up to this many seconds for the cores to be idle (default 0)",
    )
    ap.add_argument("--skip-ours", action="store_true", help="run the PySPH side only")
    ap.add_argument("--skip-accuracy", action="store_true", help="skip PySPH's extra run with output")
    ap.add_argument("--out", type=Path, default=OUT_JSON, help=f"JSON output (default {OUT_JSON})")
    ap.add_argument("--accuracy-nx", type=int, nargs="*", default=[50, 100],
                    help="also run both codes to t = --accuracy-tf at these nx and compare decay errors "
                    "and time to solution (default 50 100; none to skip)")
    ap.add_argument("--accuracy-tf", type=float, default=2.0)
    args = ap.parse_args(argv)

    setup_pysph_venv()
    load = _loadavg1()
    if load is not None and load > 0.5 and not args.setup_only:
        log(
            f"WARNING: load average {load:.2f} before the benchmark: other processes compete for the "
            f"{os.cpu_count()} cores and will distort the timings (see process_cpu_over_wall)"
        )
    versions = pysph_versions()
    log(f"PySPH side: {versions}")
    # Warm-up: generates and compiles the example's Cython (cached in ~/.pysph) so
    # that compile time stays out of the timed runs; also reports start-up cost.
    warm = run_pysph(20, 2, "warmup")
    if args.setup_only:
        return 0 if "error" not in warm else 1

    RESULTS.mkdir(parents=True, exist_ok=True)
    machine = machine_info()
    machine["pysph_env"] = versions

    pysph_runs: list[dict] = []
    ours_runs: list[dict] = []
    for i in range(args.repeats):
        pysph_runs.append(
            run_pysph(
                args.nx,
                args.steps,
                f"nx{args.nx}_s{args.steps}_r{i}",
                threads=args.pysph_threads,
                quiet_wait=args.quiet_wait,
            )
        )
        if not args.skip_ours:
            ours_runs.append(run_ours(args.nx, args.steps, args.dtype, quiet_wait=args.quiet_wait))
    acc = (
        {} if args.skip_accuracy else pysph_accuracy(args.nx, args.steps, args.pysph_threads, args.quiet_wait)
    )

    n = args.nx * args.nx
    p_walls = [r.get("run_s") for r in pysph_runs if "error" not in r]
    p_best = _best(p_walls)
    pysph_parts = next((r["particles"] for r in pysph_runs if "particles" in r), n)
    details = pysph_details(args.nx)
    dt = next((r["dt_printed"] for r in pysph_runs if "dt_printed" in r), details["dt"])
    parsed = next((r for r in pysph_runs if "kernel" in r), {})
    pysph = {
        "particles": pysph_parts,
        "steps": args.steps,
        "wall_s": p_walls,
        "particle_steps_per_s": pysph_parts * args.steps / p_best if p_best else None,
        "decay_rel_error": acc.get("decay_rel_error"),
        "t_end": acc.get("t_end", args.steps * dt),
        "dt": dt,
        "setup_s": [r.get("setup_s") for r in pysph_runs],
        "process_wall_s": [r.get("process_wall_s") for r in pysph_runs],
        "warmup": {
            k: warm.get(k) for k in ("setup_s", "run_s", "process_wall_s", "returncode", "error") if k in warm
        },
        "wall_s_definition": "'Run took' from PySPH's log: Solver.solve = 1 initial force evaluation + steps "
        "PEC steps (1 NNPS update + 1 force evaluation each), output disabled",
        "details": {
            **details,
            **{
                k: parsed[k]
                for k in (
                    "kernel",
                    "nnps",
                    "integrator",
                    "equations",
                    "omp_schedule",
                    "particles_incl_periodic_ghosts",
                )
                if k in parsed
            },
        },
        "command": pysph_runs[0]["command"] if pysph_runs else None,
        "accuracy_run": acc,
        "runs": pysph_runs,
    }

    ours: dict = {"skipped": True} if args.skip_ours else {}
    if ours_runs:
        ok = [r for r in ours_runs if "error" not in r]
        if ok:
            o_walls = [r.get("wall_s") for r in ok]
            o_best = _best(o_walls)
            best_run = min(ok, key=lambda r: r.get("wall_s", math.inf))
            parts = best_run.get("particles", n)
            ours = {
                "particles": parts,
                "steps": best_run.get("steps", args.steps),
                "wall_s": o_walls,
                "particle_steps_per_s": parts * best_run.get("steps", args.steps) / o_best
                if o_best
                else None,
                "particle_steps_per_s_reported": [r.get("particle_steps_per_s") for r in ok],
                "decay_rel_error": best_run.get("decay_rel_error"),
                "t_end": best_run.get("t_end"),
                "dtype": args.dtype,
                "details": {k: v for k, v in best_run.items() if k not in ("wall_s", "command")},
                "command": best_run["command"],
                "runs": ours_runs,
            }
        else:
            ours = {
                "error": ours_runs[0].get("error"),
                "command": ours_runs[0].get("command"),
                "runs": ours_runs,
            }

    ratio = None
    if ours.get("particle_steps_per_s") and pysph.get("particle_steps_per_s"):
        ratio = ours["particle_steps_per_s"] / pysph["particle_steps_per_s"]
    same_t = None
    if ours.get("t_end") is not None and pysph.get("t_end"):
        same_t = abs(ours["t_end"] - pysph["t_end"]) <= 0.01 * pysph["t_end"]

    # Accuracy at equal physical time: both codes to t = tf, each with its own dt.
    accuracy = []
    for anx in args.accuracy_nx:
        pa = pysph_accuracy(anx, None, args.pysph_threads, args.quiet_wait, tf=args.accuracy_tf)
        oa = {} if args.skip_ours else run_ours(anx, None, args.dtype, args.quiet_wait, t_end=args.accuracy_tf)
        entry = {
            "nx": anx, "particles": anx * anx, "t_end": args.accuracy_tf,
            "pysph": {k: pa.get(k) for k in ("decay_rel_error", "t_end", "count", "dt", "run_s", "max_speed",
                                             "max_speed_exact", "command")},
            "awj_jax": {k: oa.get(k) for k in ("decay_rel_error", "t_end", "steps", "wall_s",
                                               "particle_steps_per_s", "command")},
        }
        if pa.get("run_s") and oa.get("wall_s"):
            entry["time_to_solution_ratio_pysph_over_awj"] = pa["run_s"] / oa["wall_s"]
        accuracy.append(entry)
        log(f"accuracy nx={anx}: PySPH decay error {pa.get('decay_rel_error')}, {pa.get('run_s')} s; "
            f"awj_jax {oa.get('decay_rel_error')}, {oa.get('wall_s')} s")

    report = {
        "benchmark": "taylor_green_2d",
        "created": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
        "args": {k: (str(v) if isinstance(v, Path) else v) for k, v in vars(args).items()},
        "machine": machine,
        "pysph": pysph,
        "awj_jax": ours,
        "ratio_awj_over_pysph": ratio,
        "same_t_end": same_t,
        "accuracy_at_equal_time": accuracy,
        "reproduce": "/work/venv/bin/python benchmarks/peers.py "
        f"--nx {args.nx} --steps {args.steps} --repeats {args.repeats}",
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(report, indent=2) + "\n")
    log(f"wrote {args.out}")
    p = pysph["particle_steps_per_s"]
    log(f"PySPH : {p:.4g} particle-steps/s" if p else "PySPH : no result")
    o = ours.get("particle_steps_per_s")
    log(f"awj_jax: {o:.4g} particle-steps/s" if o else f"awj_jax: no result ({ours.get('error', 'skipped')})")
    if ratio:
        log(f"ratio awj/pysph = {ratio:.3g}" + ("" if same_t else "  (WARNING: t_end differs)"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
