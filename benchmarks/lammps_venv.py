"""The LAMMPS peer in its own git-ignored virtual environment ``benchmarks/.venv-lammps``; stdlib only.

``pip install "lammps[mpi]==2025.7.22.4.0"`` brings a manylinux wheel of LAMMPS (with the MACHDYN
package: ``smd/tlsph``) and, through the ``mpi`` extra, MPICH's wheel. What the wheels put where:

* the LAMMPS executable is ``site-packages/lammps/lmp`` (``bin/lmp`` is only a Python launcher that
  prepends MPICH's library folder to ``LD_LIBRARY_PATH`` and calls it);
* MPICH's ``libmpi.so.12`` is in the venv's ``lib/``, its launcher is ``bin/mpirun`` (Hydra);
* so ``LD_LIBRARY_PATH=<venv>/lib <venv>/bin/mpirun -np 2 <site-packages>/lammps/lmp -in IN`` runs
  LAMMPS on 2 MPI ranks (one OpenMP thread each: ``OMP_NUM_THREADS=1``), and the same
  ``LD_LIBRARY_PATH`` lets the venv's Python ``import lammps``.

The venv is checked, created and installed into by peer_venv.py, as PySPH's (pysph_venv.py).
"""

from __future__ import annotations

import json
import os
import subprocess
from pathlib import Path

import peer_venv
from peer_venv import venv_python

HERE = Path(__file__).resolve().parent
VENV = HERE / ".venv-lammps"
LAMMPS_SPEC = "lammps[mpi]==2025.7.22.4.0"


def log(msg: str) -> None:
    print(f"[peers_solid] {msg}", flush=True)


def site_packages(venv: Path = VENV) -> Path:
    """The venv's site-packages folder (lib/pythonX.Y/site-packages)."""
    found = sorted((venv / "lib").glob("python3*/site-packages"))
    if not found:
        raise FileNotFoundError(f"no lib/python3*/site-packages in {venv}")
    return found[0]


def lmp_executable(venv: Path = VENV) -> Path:
    return site_packages(venv) / "lammps" / "lmp"


def mpirun(venv: Path = VENV) -> Path:
    return venv / "bin" / "mpirun"


def environment(venv: Path = VENV) -> dict:
    """os.environ plus the venv's lib on LD_LIBRARY_PATH and one OpenMP thread per rank."""
    env = dict(os.environ)
    lib = str(venv / "lib")
    env["LD_LIBRARY_PATH"] = lib + (":" + env["LD_LIBRARY_PATH"] if env.get("LD_LIBRARY_PATH") else "")
    env["OMP_NUM_THREADS"] = "1"
    return env


def command(input_file: Path, log_file: Path, ranks: int = 2, venv: Path = VENV) -> list[str]:
    """mpirun -np ranks lmp -in input_file -log log_file -screen none."""
    return [str(mpirun(venv)), "-np", str(ranks), str(lmp_executable(venv)), "-in", str(input_file),
            "-log", str(log_file), "-screen", "none", "-nocite"]


def venv_ok(venv: Path = VENV) -> bool:
    """The venv runs LAMMPS and has smd/tlsph."""
    try:
        exe = lmp_executable(venv)
    except FileNotFoundError:
        return False
    if not (exe.exists() and mpirun(venv).exists()):
        return False
    r = subprocess.run([str(exe), "-h"], capture_output=True, text=True, env=environment(venv))
    return r.returncode == 0 and "smd/tlsph" in r.stdout


def ensure_venv(venv: Path = VENV) -> None:
    """Create the venv and install LAMMPS into it, unless it already works (idempotent)."""
    peer_venv.ensure(venv, "LAMMPS", venv_ok, lambda v: peer_venv.pip_install(v, LAMMPS_SPEC, log=log),
                     lambda v: f"[peers_solid] LAMMPS installed in {v} but {lmp_executable(v)} -h does not list "
                     "smd/tlsph", log)


def versions(venv: Path = VENV) -> dict:
    """Versions of the installed lammps and mpich wheels, and LAMMPS's own version line."""
    code = ("import json, importlib.metadata as md\n"
            "print(json.dumps({p: md.version(p) for p in ('lammps', 'mpich')}))")
    r = subprocess.run([str(venv_python(venv)), "-c", code], capture_output=True, text=True)
    out = json.loads(r.stdout.strip().splitlines()[-1]) if r.returncode == 0 else {"error": r.stderr[-500:]}
    h = subprocess.run([str(lmp_executable(venv)), "-h"], capture_output=True, text=True, env=environment(venv))
    lines = [line.strip() for line in h.stdout.splitlines() if line.strip()]
    out["lmp_banner"] = next((line for line in lines if line.startswith("Large-scale")), None)
    out["mpi"] = next((line for line in lines if line.startswith("MPI v")), None)
    out["compiler"] = next((line for line in lines if line.startswith("Compiler:")), None)
    return out
