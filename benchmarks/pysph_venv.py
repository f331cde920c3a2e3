"""The PySPH peer in its own git-ignored virtual environment ``benchmarks/.venv-pysph``; stdlib only.

PySPH is built from its PyPI sdist with gcc (a few minutes). The recipe that works (Python 3.11, gcc 12):

    python3 -m venv benchmarks/.venv-pysph
    benchmarks/.venv-pysph/bin/pip install numpy==1.26.4 Cython==3.3.2 mako \\
        setuptools wheel cyarray==1.2 compyle==0.9.1 matplotlib
    benchmarks/.venv-pysph/bin/pip install --no-build-isolation numpy==1.26.4 Cython==3.3.2 pysph==1.0b2

Notes: PySPH's setup.py imports Cython and cimports cyarray, so it has to be built with
``--no-build-isolation`` after those are installed; with Cython 0.29 its ``gpu_nnps_base`` extension does
not compile (``ndarray.data`` under ``NPY_NO_DEPRECATED_API``), Cython 3 is fine; NumPy is kept below 2 so
that no PySPH source needs patching. matplotlib is only used by the example's post-processing. gcc's
OpenMP is picked up automatically ("Using OpenMP." in the build log); the generated Cython of an example
is compiled on its first run and cached in ``~/.pysph/source``.
"""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import peer_venv
from peer_venv import venv_python

HERE = Path(__file__).resolve().parent
VENV = HERE / ".venv-pysph"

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


def pysph_executable(venv: Path = VENV) -> Path:
    """The venv's ``pysph`` command (``pysph run <example> ...``)."""
    return venv / "bin" / "pysph"


def venv_ok(venv: Path = VENV) -> bool:
    """The venv has its python and pysph command, and imports PySPH's compiled neighbour search."""
    if not (venv_python(venv).exists() and pysph_executable(venv).exists()):
        return False
    r = subprocess.run([str(venv_python(venv)), "-c", "import pysph, pysph.base.nnps"], capture_output=True)
    return r.returncode == 0


def _install(venv: Path) -> None:
    """The build dependencies, then PySPH built against them without build isolation."""
    log("installing PySPH build dependencies")
    peer_venv.pip_install(venv, *PYSPH_BUILD_DEPS, log=log)
    log(f"building {PYSPH_SPEC} from source with gcc (about 2-4 minutes on 2 cores)")
    peer_venv.pip_install(venv, "--no-build-isolation", *PYSPH_BUILD_DEPS[:2], PYSPH_SPEC, log=log)


def ensure_venv(venv: Path = VENV) -> None:
    """Create the venv and build PySPH into it, unless it already works (idempotent)."""
    peer_venv.ensure(venv, "PySPH", venv_ok, _install,
                     lambda _: "[peers] PySPH installed but does not import; see the pip output above", log)


def versions(venv: Path = VENV) -> dict:
    """Versions of PySPH and its build dependencies in the venv ({'error': ...} if they do not import)."""
    code = (
        "import json, numpy, Cython, pysph, compyle, cyarray\n"
        "print(json.dumps({'pysph': pysph.__version__, 'numpy': numpy.__version__,"
        " 'cython': Cython.__version__, 'compyle': getattr(compyle, '__version__', '?'),"
        " 'cyarray': getattr(cyarray, '__version__', '?')}))"
    )
    r = subprocess.run([str(venv_python(venv)), "-c", code], capture_output=True, text=True)
    if r.returncode != 0:
        return {"error": r.stderr.strip()[-500:]}
    return json.loads(r.stdout.strip().splitlines()[-1])
