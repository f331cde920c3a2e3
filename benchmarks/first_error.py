"""Time from starting `awj` to its first error message, for bad input a user may type (no JAX import needed).

Each case runs `awj ...` in a fresh process, 5 times; the time until the one-line error has been printed and the
process has exited is recorded (median, min, max) with the machine load. Writes benchmarks/results/first_error.json.

    python benchmarks/first_error.py
"""

from __future__ import annotations

import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
from machine import machine_info  # noqa: E402

CASES = {
    "bad dx": ["run", "water-hammer", "--set", "discretisation.dx=-1"],
    "unknown key": ["run", "water-hammer", "--set", "time.tend=1e-7"],
    "missing scene file": ["run", "missing.toml"],
    "unwritable --out": ["run", "water-hammer", "--out", "/proc/x.h5"],
    "dt above the CFL limit": ["run", "water-hammer", "--set", "time.dt=1.4e-8", "--out", "/tmp/awj-first-error.h5"],
    "tiny grains (memory)": ["run", "cutting", "--set", "grains[0].size=1e-7", "--out", "/tmp/awj-first-error.h5"],
}


def main() -> None:
    exe = [sys.executable, "-m", "awj_jax.cli"]
    results = {}
    for name, args in CASES.items():
        times, rc, line = [], None, ""
        for _ in range(5):
            t0 = time.perf_counter()
            p = subprocess.run(exe + args, capture_output=True, text=True)
            times.append(time.perf_counter() - t0)
            rc, line = p.returncode, p.stderr.strip()
        results[name] = {"argv": args, "exit_code": rc, "message": line, "median_s": statistics.median(times),
                         "min_s": min(times), "max_s": max(times)}
        print(f"{name:26s} rc {rc}  median {statistics.median(times):.2f} s  (min {min(times):.2f}, max "
              f"{max(times):.2f})  {line[:90]}")
    out = Path(__file__).parent / "results" / "first_error.json"
    doc = {"machine": machine_info(jax_runtime=False), "load_avg": os.getloadavg(), "cases": results}
    out.write_text(json.dumps(doc, indent=1))
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
