"""Smoke test of benchmarks/grains.py at --quick size (two points, each a fresh process)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

SCRIPT = Path(__file__).resolve().parents[1] / "benchmarks" / "grains.py"


@pytest.mark.slow  # a smoke test of a benchmark script: fresh processes, each a compile; -m slow
def test_grains_benchmark_quick_writes_json(tmp_path):
    out = tmp_path / "grains.json"
    run = subprocess.run([sys.executable, str(SCRIPT), "--quick", "--note", "smoke", "--out", str(out)],
                         capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, run.stderr[-3000:]
    report = json.loads(out.read_text())
    assert {"machine", "note", "quick", "scene", "points", "step_time_ratio_with_grains"} <= set(report)
    without, with_grains = report["points"]
    assert without["grains"] == 0 and with_grains["grains"] == 8
    assert with_grains["grain_nodes"] >= 8 * 4 and without["grain_nodes"] == 0
    for p in report["points"]:
        assert p["steps"] == 20 and p["wall_s"] > 0
        rate = p["particles"] * p["steps"] / p["wall_s"]
        assert abs(p["particle_steps_per_s"] - rate) < 1e-6 * rate
    # the ratio is the two points' step times; 8 grains' nodes and contact do not make a step 20x dearer or free
    ratio = report["step_time_ratio_with_grains"]["float32"]
    assert ratio == pytest.approx(with_grains["wall_s_per_step"] / without["wall_s_per_step"], rel=1e-12)
    assert 0.2 < ratio < 20.0, ratio
