"""benchmarks/speed_vs_error.py: the --quick Taylor-Green sweep (two fresh processes) and the peers read
from the saved results."""

from __future__ import annotations

import importlib.util
import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

BENCHMARKS = Path(__file__).resolve().parents[1] / "benchmarks"
SCRIPT = BENCHMARKS / "speed_vs_error.py"


def _module():
    sys.path.insert(0, str(BENCHMARKS))  # the script imports machine and timing as top-level modules
    try:
        spec = importlib.util.spec_from_file_location("speed_vs_error", SCRIPT)
        mod = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(mod)
    finally:
        sys.path.remove(str(BENCHMARKS))
    return mod


def test_pareto_front_and_labels():
    mod = _module()
    pts = [{"label": "a", "stepping_s": 1.0, "error": 0.5}, {"label": "b", "stepping_s": 2.0, "error": 0.6},
           {"label": "c", "stepping_s": 3.0, "error": 0.1}, {"label": "d", "stepping_s": 0.5, "error": 0.9}]
    assert mod.pareto(pts) == ["d", "a", "c"]  # b is slower and worse than a
    assert mod.label({"precision": "float64", "dx": 1e-5, "kernel": "wendland"}) == "dx 10 um f64 wendland"
    assert mod.label({"precision": "float32", "dx": 2.54e-4}) == "dx 0.254 mm f32"
    assert mod.label({"precision": "float32", "nx": 35, "h_factor": 2.0}) == "nx 35 f32 h2"
    assert mod.overrides({"precision": "float32", "nx": 50, "h_factor": 2.0}) == [
        "discretisation.precision=float32", "time.snapshots=0", "discretisation.dx=0.02",
        "discretisation.h_factor=2.0"]
    assert mod.rel_error(0.0, 0.0) == math.inf


def test_pick_for_error_budget_is_the_least_work_within_it():
    mod = _module()

    def pt(label, precision, particles, steps, error):
        return {"label": label, "setting": {"precision": precision}, "particles": particles, "steps": steps,
                "stepping_s": 1.0, "error": error}

    pts = [pt("coarse f64", "float64", 100, 100, 0.05), pt("coarse f32", "float32", 100, 102, 0.06),
           pt("mid", "float32", 400, 200, 0.02), pt("fine", "float32", 1600, 400, 0.004),
           {"label": "broken", "setting": {"precision": "float32"}, "failed": "exit 1"}]
    rows = {r["budget"]: r for r in mod.picks(pts, budgets=(0.1, 0.055, 0.03, 0.005, 0.001))}
    assert rows[0.1]["label"] == "coarse f32"  # within 5 % of the least work: float32 first
    assert rows[0.055]["label"] == "coarse f64" and rows[0.055]["particle_steps"] == 10_000
    assert rows[0.03]["label"] == "mid" and rows[0.005]["label"] == "fine"
    assert rows[0.001]["label"] is None


def test_peers_read_from_saved_results():
    mod = _module()
    peers = json.loads((BENCHMARKS / "results" / "peers.json").read_text())
    pysph = mod.peers_taylor_green(2.0)
    rows = [r for r in peers["accuracy_at_equal_time"] if r["pysph"]["t_end"] == 2.0]
    assert [p["stepping_s"] for p in pysph] == [r["pysph"]["run_s"] for r in rows] and pysph
    assert [p["error"] for p in pysph] == [r["pysph"]["decay_rel_error"] for r in rows]
    assert all(p["source"].startswith("measured 20") and "benchmarks/peers.py" in p["source"] for p in pysph)
    assert mod.peers_taylor_green(1.0) == []  # other end times are not on the same axes
    solid = json.loads((BENCHMARKS / "results" / "peers_solid.json").read_text())["taylor_bar"]
    fem = solid["awj_fem"][0]
    lammps = mod.peers_taylor_bar()
    assert len(lammps) == len(solid["lammps"]) > 0
    for p, row in zip(lammps, solid["lammps"]):
        assert p["stepping_s"] == row["loop_s"]
        assert p["errors"]["length_mm"] == pytest.approx(abs(row["length_mm"] / fem["length_mm"] - 1), rel=1e-12)
        assert p["errors"]["diameter_mm"] == pytest.approx(abs(row["face_mm"] / fem["face_mm"] - 1), rel=1e-12)
        assert "benchmarks/peers_solid.py" in p["source"]


@pytest.mark.slow  # a smoke test of a benchmark script: two fresh processes, each a compile; -m slow
def test_quick_taylor_green_sweep(tmp_path):
    out = tmp_path / "sve.json"
    run = subprocess.run([sys.executable, str(SCRIPT), "--quick", "--cases", "taylor-green", "--note", "smoke",
                          "--out", str(out)], capture_output=True, text=True, timeout=900)
    assert run.returncode == 0, run.stderr[-3000:]
    report = json.loads(out.read_text())
    assert report["quick"] and report["note"] == "smoke" and report["machine"]["cores"] >= 1
    assert len(report["load_average_at_start"]) == 3 and len(report["load_average_at_end"]) == 3
    case = report["cases"]["taylor-green"]
    pts = case["points"]
    assert [p["setting"]["nx"] for p in pts] == [12, 24]
    for p in pts:
        assert "failed" not in p
        assert p["particles"] == p["setting"]["nx"] ** 2 and p["steps"] > 100
        assert 0.0 < p["stepping_s"] <= p["run_s"] and 0.0 <= p["compile_in_run_s"] <= p["compile_s"]
        rate = p["particles"] * p["steps"] / p["stepping_s"]
        assert p["particle_steps_per_s"] == pytest.approx(rate, rel=1e-12)
        # the reference is the closed-form decay at the time reached, Re 100
        assert p["t_end"] == pytest.approx(1.0, rel=1e-5) and p["reynolds"] == pytest.approx(100.0)
        assert p["reference"] == pytest.approx(math.exp(-8 * math.pi**2 * p["t_end"] / 100.0), rel=1e-9)
        assert math.isfinite(p["error"]) and p["error"] > 0
        assert p["error"] == pytest.approx(abs(p["measured"] / p["reference"] - 1.0), rel=1e-12)
    coarse, fine = pts
    assert fine["error"] < coarse["error"]  # resolution pays: 0.032 at nx 12, 0.013 at nx 24 when written
    assert fine["stepping_s"] > coarse["stepping_s"]
    assert case["pareto"] == ["nx 12 f32", "nx 24 f32"]
    assert case["peers"] == []  # PySPH ran to t = 2, the quick sweep to t = 1
    assert (tmp_path / "sve_taylor-green.png").stat().st_size > 10_000
