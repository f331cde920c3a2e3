"""Smoke test of benchmarks/batch.py at --quick size (B = 2, plain and sharded, each a fresh process)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

SCRIPT = Path(__file__).resolve().parents[1] / "benchmarks" / "batch.py"


def p_rate(p):
    return p["particle_steps_per_s"]


@pytest.mark.slow  # ~4 min on 2 cores
def test_batch_benchmark_quick_writes_json_and_plot(tmp_path):
    out = tmp_path / "batch.json"
    args = ["--quick", "--sharded", "2", "--note", "smoke", "--out", str(out)]
    run = subprocess.run([sys.executable, str(SCRIPT), *args], capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, run.stderr[-3000:]
    report = json.loads(out.read_text())
    assert [p["batch"] for p in report["points"]] == [2]
    for p in report["points"]:
        rate = p["batch"] * p["particles_per_member"] * p["steps"] / p["wall_s"]
        assert abs(p["particle_steps_per_s"] - rate) < 1e-6 * rate
        assert p["state_bytes_per_member"] > 0
        assert p["wall_s_per_step"] == pytest.approx(p["wall_s"] / p["steps"], rel=1e-9)
        # a member's state is at least its particles' x, v (2 floats each) and rho, e, p, c, mass (4 bytes each)
        assert p["state_bytes_per_member"] >= 9 * 4 * p["particles_per_member"]
    seq = report["sequential"]
    assert seq["particle_steps_per_s"] > 0
    for speedup in (*report["speedup_over_sequential"].values(), *report["sharded_speedup_over_sequential"].values()):
        assert 0.05 < speedup < 20.0, speedup  # two members at once: neither free nor 20x slower than one by one
    assert report["speedup_over_sequential"]["2"] == p_rate(report["points"][0]) / seq["particle_steps_per_s"]
    assert out.with_suffix(".png").stat().st_size > 0
    # the sharded point ran its seed axis over two forced host devices
    (sharded,) = report["sharded"]
    assert sharded["batch"] == 2 and sharded["devices"] == 2
    assert report["sharded_speedup_over_sequential"]["2"] == p_rate(sharded) / seq["particle_steps_per_s"]
