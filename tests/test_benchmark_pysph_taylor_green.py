"""benchmarks/pysph_taylor_green.py without PySPH: what :func:`parse_log` and :func:`parse_stdout` read from a
``taylor_green.log`` and the example's stdout (a synthetic log of the shape PySPH's Application writes), and
the keys they leave out of a log that lacks their lines."""

from __future__ import annotations

import sys
from pathlib import Path

BENCH = Path(__file__).resolve().parents[1] / "benchmarks"
sys.path.insert(0, str(BENCH))

import pysph_taylor_green as ptg  # noqa: E402

SEP = "-" * 70
# Two runs appended to one log (the file is opened in append mode): the parser keeps the last timings. The
# solver's summary comes in the shape of Application._log_solver_info (a logging prefix on each message's
# first line, the body between 70-dash rules); numbers as benchmarks/results/peers.json holds them.
WARMUP = """INFO|2026-01-05 10:00:00,001|pysph.solver.application|Setup took: 0.05594 secs
INFO|2026-01-05 10:00:00,100|pysph.solver.application|Run took: 0.00605 secs
"""
TIMED = f"""INFO|2026-01-05 10:01:00,000|pysph.solver.application|Using OpenMP
INFO|2026-01-05 10:01:00,001|pysph.solver.application|Using OpenMP schedule dynamic,64
INFO|2026-01-05 10:01:00,200|pysph.solver.application|{SEP}
No of particles:
  fluid: 44944
{SEP}
INFO|2026-01-05 10:01:00,201|pysph.solver.application|Using kernel:
{SEP}
  QuinticSpline(dim=2)
{SEP}
INFO|2026-01-05 10:01:00,202|pysph.solver.application|Using nnps:
{SEP}
  LinkedListNNPS(dim=2)
{SEP}
INFO|2026-01-05 10:01:00,203|pysph.solver.application|Using integrator:
{SEP}
  PECIntegrator(fluid=TransportVelocityStep())
{SEP}
INFO|2026-01-05 10:01:00,204|pysph.solver.application|Using equations:
{SEP}
[
Group(equations=[
    SummationDensity(dest='fluid', sources=['fluid'])
  ],
  real=False, update_nnps=False, iterate=False, max_iterations=1, min_iterations=0, pre=None, post=None
),
Group(equations=[
    StateEquation(dest='fluid', sources=None, pb=100.0, rho0=1.0),
    MomentumEquationPressureGradient(dest='fluid', sources=['fluid'], pb=100.0, gx=0.0, gy=0.0, gz=0.0),
    MomentumEquationViscosity(dest='fluid', sources=['fluid'], nu=0.01)
  ],
  real=True, update_nnps=False, iterate=False, max_iterations=1, min_iterations=0, pre=None, post=None
)
]
{SEP}
INFO|2026-01-05 10:01:00,205|pysph.solver.application|Callbacks:
{SEP}
INFO|2026-01-05 10:01:00,300|pysph.solver.application|Setup took: 0.06424 secs
INFO|2026-01-05 10:01:30,100|pysph.solver.application|Run took: 29.78054 secs
"""
LOG = WARMUP + TIMED


def test_a_log_gives_the_last_timings_and_the_solver_summary():
    assert ptg.parse_log(LOG) == {
        "setup_s": 0.06424,
        "run_s": 29.78054,
        "kernel": "QuinticSpline(dim=2)",
        "nnps": "LinkedListNNPS(dim=2)",
        "integrator": "PECIntegrator(fluid=TransportVelocityStep())",
        "particles_incl_periodic_ghosts": 44944,
        "equations": ["SummationDensity", "StateEquation", "MomentumEquationPressureGradient",
                      "MomentumEquationViscosity"],
        "omp_schedule": "dynamic,64",
    }


def test_a_log_without_its_lines_leaves_their_keys_out():
    """A run that died in its setup, at the kernel line (cut off before its rule and name): no kernel, nnps,
    integrator, equations, and no timings (no 'run_s': benchmarks/pysph_taylor_green.run reports the run as
    failed); what came before the crash is read."""
    died = TIMED[:TIMED.index("Using kernel:")] + "Using kernel:\nTraceback (most recent call last):\n"
    assert ptg.parse_log(died) == {"omp_schedule": "dynamic,64", "particles_incl_periodic_ghosts": 44944}
    setup_only = "INFO|x|pysph.solver.application|Setup took: 0.1 secs\nERROR|x|pysph|segmentation fault\n"
    assert ptg.parse_log(setup_only) == {"setup_s": 0.1}
    assert ptg.parse_log("") == {}


def test_stdout_gives_the_particles_and_dt():
    assert ptg.parse_stdout("nfluid = 40000, dt = 0.000113636\n") == {"particles": 40000, "dt_printed": 0.000113636}
    assert ptg.parse_stdout("Generating output in /tmp/x\n") == {}
