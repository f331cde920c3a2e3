"""Smoke test of benchmarks/solid.py: the throughput part at --quick sizes, one point (~30 s)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

SCRIPT = Path(__file__).resolve().parents[1] / "benchmarks" / "solid.py"

POINT_KEYS = {"geometry", "precision", "material", "particles", "steps", "wall_s", "particle_steps_per_s",
              "compile_and_warmup_s", "reallocations_timed", "plastic_fraction_end", "eps_p_max_end"}


def test_solid_throughput_quick_writes_json(tmp_path):
    out = tmp_path / "solid.json"
    # One point only (axisymmetric, float32): each point is a fresh process that compiles the step.
    cmd = [sys.executable, str(SCRIPT), "--quick", "--only", "throughput", "--geometries", "axisymmetric",
           "--precisions", "float32", "--note", "smoke test", "--out", str(out)]
    run = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr[-3000:]
    report = json.loads(out.read_text())
    assert "taylor" not in report
    tp = report["throughput"]
    assert {"machine", "note", "load_average_before", "load_average_after", "scene", "points", "quick"} <= set(tp)
    assert {"cpu", "cores", "backend", "jax"} <= set(tp["machine"])
    assert tp["note"] == "smoke test" and tp["quick"] is True
    (p,) = tp["points"]
    assert POINT_KEYS <= set(p), POINT_KEYS - set(p)
    assert p["geometry"] == "axisymmetric" and p["precision"] == "float32" and p["material"] == "ti6al4v"
    assert p["steps"] == 20 and 200 < p["particles"] < 800
    assert p["wall_s"] > 0 and abs(p["particle_steps_per_s"] - p["particles"] * p["steps"] / p["wall_s"]) < 1e-6 * \
        p["particle_steps_per_s"]
    assert p["reallocations_timed"] == 0
    assert p["compile_and_warmup_s"] > 0 and p["particle_steps_per_s"] > 0
    # the impact made the block yield, locally: a fraction of the particles, strains of a Taylor impact's order
    assert 0 < p["plastic_fraction_end"] <= 1 and 0 < p["eps_p_max_end"] < 5.0
    t0, t1 = p["sim_time_s"]
    assert 0 <= t0 < t1 < 1e-3  # timed steps advanced the simulated time (microseconds of impact)
    for key in ("load_average_before", "load_average_after"):
        assert tp[key] is None or (len(tp[key]) == 3 and all(x >= 0 for x in tp[key]))
    md = subprocess.run([sys.executable, str(SCRIPT), "--markdown", "--out", str(out)], capture_output=True,
                        text=True, timeout=120, check=True).stdout
    assert "| axisymmetric | float32 |" in md
