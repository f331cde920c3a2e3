"""A peer code's own git-ignored virtual environment: checking, creating and pip-installing into it; stdlib only.

Used by pysph_venv.py (PySPH, built from its sdist) and lammps_venv.py (LAMMPS, a wheel), whose
``ensure_venv`` is :func:`ensure` with the peer's own check and install steps. The venv is made with the
base interpreter of the running Python (not the venv running the benchmark), so that the peer's packages
(e.g. NumPy < 2 for PySPH) never meet ours.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path


def venv_python(venv: Path) -> Path:
    return venv / "bin" / "python"


def create(venv: Path, log=print) -> None:
    """``python3 -m venv venv`` with the base interpreter, unless the venv already has its python."""
    if venv_python(venv).exists():
        return
    base = getattr(sys, "_base_executable", None) or shutil.which("python3") or sys.executable
    log(f"creating venv {venv} with {base}")
    subprocess.run([base, "-m", "venv", str(venv)], check=True)


def pip_install(venv: Path, *args: str, log=print) -> None:
    """``<venv>/bin/python -m pip install *args``; on failure exits with the last 4000 characters of pip's
    output (without its 'is ignored' noise)."""
    cmd = [str(venv_python(venv)), "-m", "pip", "install", *args]
    log("$ " + " ".join(cmd))
    t0 = time.perf_counter()
    r = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    if r.returncode != 0:
        tail = "\n".join(line for line in r.stdout.splitlines() if "is ignored" not in line)[-4000:]
        raise SystemExit(f"pip install {' '.join(args)} into {venv} failed ({r.returncode}):\n{tail}")
    log(f"  done in {time.perf_counter() - t0:.0f} s")


def ensure(venv: Path, name: str, ok: Callable[[Path], bool], install: Callable[[Path], None],
           broken: Callable[[Path], str], log=print) -> None:
    """Make the venv of peer ``name`` work, unless it already does (idempotent): check, create, install,
    check again.

    ok(venv): the venv works; install(venv): pip-installs the peer into the created venv; broken(venv): the
    message of the SystemExit raised when the venv still does not work after the install.
    """
    if ok(venv):
        log(f"{name} venv present: {venv}")
        return
    t0 = time.perf_counter()
    create(venv, log)
    install(venv)
    if not ok(venv):
        raise SystemExit(broken(venv))
    log(f"{name} venv ready in {time.perf_counter() - t0:.0f} s")
