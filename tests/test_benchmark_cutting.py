"""Smoke test of benchmarks/cutting.py at --quick size (three points, each a fresh process)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

SCRIPT = Path(__file__).resolve().parents[1] / "benchmarks" / "cutting.py"


@pytest.mark.slow  # a smoke test of a benchmark script: fresh processes, each a compile; -m slow
def test_cutting_benchmark_quick_writes_json(tmp_path):
    out = tmp_path / "cutting.json"
    run = subprocess.run([sys.executable, str(SCRIPT), "--quick", "--note", "smoke", "--out", str(out)],
                         capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, run.stderr[-3000:]
    report = json.loads(out.read_text())
    assert {"machine", "note", "quick", "scene", "points", "step_time_relative_to_cutting"} <= set(report)
    by = {p["variant"]: p for p in report["points"]}
    assert set(by) == {"cutting", "water-only", "large"}
    assert by["cutting"]["compiled"]["rigid"] and not by["cutting"]["compiled"]["viscosity"]
    water = by["water-only"]["compiled"]
    assert not (water["solids"] or water["rigid"] or water["contact"]) and water["walls"]
    assert 8_000 < by["large"]["particles"] < 12_000
    for p in report["points"]:
        rate = p["particles"] * p["steps"] / p["wall_s"]
        assert abs(p["particle_steps_per_s"] - rate) < 1e-6 * rate
