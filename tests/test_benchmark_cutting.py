"""Smoke test of benchmarks/cutting.py at --quick size (three points, each a fresh process)."""

from __future__ import annotations

import json
import math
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
        assert p["steps"] > 0 and p["wall_s"] > 0 and p["particle_steps_per_s"] > 0
        rate = p["particles"] * p["steps"] / p["wall_s"]
        assert abs(p["particle_steps_per_s"] - rate) < 1e-6 * rate
        assert p["wall_s_per_step"] == pytest.approx(p["wall_s"] / p["steps"], rel=1e-9)
        assert math.isfinite(p["compile_and_warmup_s"]) and p["compile_and_warmup_s"] > 0
    # every ratio is its point's step time over the cutting one's; the same scene without grains or solids
    # (water-only) and a scene ~4x as large cost in plausible proportions, even on a busy machine
    rel = report["step_time_relative_to_cutting"]
    assert rel["cutting"] == 1.0 and set(rel) == set(by)
    for name, ratio in rel.items():
        assert ratio == pytest.approx(by[name]["wall_s_per_step"] / by["cutting"]["wall_s_per_step"], rel=1e-12)
        assert 0.02 < ratio < 50.0, (name, ratio)
