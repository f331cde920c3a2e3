"""The machine a benchmark ran on: one description for every benchmark, and how busy its cores are now.

:func:`machine_info` is the ``"machine"`` entry of every result file in ``benchmarks/results/``. Its keys
are the ones most result files already had (``platform``, ``cpu``, ``cores``, ``python``, ``jax``,
``backend``, ``devices``) plus what the peer benchmarks recorded besides (the CPUs this process may use,
``OMP_NUM_THREADS``, the versions of jaxlib, jax-md, numpy and awj_jax, gcc). A peer benchmark adds its
peer's versions under one more key (``pysph_env``, ``lammps``).

Stdlib only; jax is imported only for the backend and devices (``jax_runtime=True``).
"""

from __future__ import annotations

import os
import platform
import subprocess
import sys
import time
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path

VERSIONED = ("jax", "jaxlib", "jax-md", "numpy", "awj_jax")  # distributions whose versions are recorded


def cpu_model() -> str:
    """CPU model name from /proc/cpuinfo ('?' where unavailable)."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return "?"


def _version(dist: str) -> str | None:
    try:
        return version(dist)
    except PackageNotFoundError:
        return None


def _gcc() -> str | None:
    """First line of ``gcc --version`` (None without gcc)."""
    try:
        return subprocess.run(["gcc", "--version"], capture_output=True, text=True).stdout.splitlines()[0]
    except (OSError, IndexError):
        return None


def machine_info(jax_runtime: bool = True) -> dict:
    """This machine and the software on it, as one flat dict of JSON values.

    Keys: platform, cpu (model name), cores (os.cpu_count), affinity_cpus (the cores this process may run
    on), omp_num_threads_env (OMP_NUM_THREADS or None), python, one key per :data:`VERSIONED` distribution
    (its version, None if not installed), gcc (``gcc --version``'s first line or None), backend and
    devices (jax's default backend and its devices; None unless ``jax_runtime``, which imports jax).
    """
    info = {"platform": platform.platform(), "cpu": cpu_model(), "cores": os.cpu_count(),
            "affinity_cpus": len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else None,
            "omp_num_threads_env": os.environ.get("OMP_NUM_THREADS"), "python": sys.version.split()[0],
            **{dist: _version(dist) for dist in VERSIONED}, "gcc": _gcc(), "backend": None, "devices": None}
    if jax_runtime:
        import jax

        info.update(backend=jax.default_backend(), devices=[str(d) for d in jax.devices()])
    return info


def load_average() -> list[float] | None:
    """1, 5 and 15-minute load averages, to two decimals as /proc/loadavg has them (None where unavailable)."""
    try:
        return [round(v, 2) for v in os.getloadavg()]
    except OSError:
        return None


def cpu_busy(interval: float = 1.5) -> float | None:
    """Fraction of all cores busy over the next ``interval`` seconds: 1 - idle / total jiffies of /proc/stat
    (idle counting iowait); None where /proc/stat is unreadable."""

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


def wait_quiet(max_wait: float, threshold: float = 0.15, log=print) -> float | None:
    """Wait (up to ``max_wait`` s) until other processes leave the cores idle (:func:`cpu_busy` at most
    ``threshold``); ``log`` gets a warning if they never do.

    Returns the last busy fraction measured. Timings taken while another process is busy are badly
    distorted, OpenMP ones especially (PySPH's threads wait for each other at every parallel loop: 10x
    slower steps were seen on 2 cores).
    """
    t_end = time.monotonic() + max_wait
    busy = cpu_busy()
    while busy is not None and busy > threshold and time.monotonic() < t_end:
        time.sleep(5.0)
        busy = cpu_busy()
    if busy is not None and busy > threshold:
        log(f"WARNING: cores {100 * busy:.0f}% busy before this run: timing will be distorted")
    return busy
