"""Cost of gradients through long rollouts: value-and-gradient over forward, and memory against length.

Scene: the copper Taylor bar at 146 m/s, R0/dx = 6 (240 particles), float64, at a fixed time step so that
a rollout of n steps is exactly n steps (dt = the adaptive step of the first 80 us: 4.9e-8 s; the bar is
at rest after ~1600 steps and the later steps are steps of a bar at rest). For n in --steps (default 1000,
4000, 16000) and each checkpoint mode of :func:`awj_jax.differentiable.rollout_fn`:

* peak memory of the compiled value-and-gradient (XLA's memory analysis of the compiled program:
  arguments + outputs + temporaries, bytes), for every mode and length (compiling needs no memory);
* wall time of the forward pass and of value-and-gradient of the final length with respect to the
  Johnson-Cook A, B, n (compiled, second call), where the memory fits (--max-gb).

Writes benchmarks/results/gradients.json and gradients.png (memory against steps; the gradient/forward
time ratio). Usage: python benchmarks/gradients.py [--steps 1000 4000 16000] [--modes none step nested]
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402
from machine import machine_info  # noqa: E402

from awj_jax import observables as ob  # noqa: E402
from awj_jax.config import load_scene  # noqa: E402
from awj_jax.differentiable import RolloutPlan, rollout_fn  # noqa: E402
from awj_jax.params import get_param, set_params  # noqa: E402
from awj_jax.scene import build  # noqa: E402

RESULTS = Path(__file__).parent / "results"
DT = 4.9e-8
PATHS = ("materials.copper-ofhc.jc_a", "materials.copper-ofhc.jc_b", "materials.copper-ofhc.jc_n")


def memory_bytes(compiled) -> int:
    m = compiled.memory_analysis()
    return int(m.argument_size_in_bytes + m.output_size_in_bytes + m.temp_size_in_bytes
               - getattr(m, "alias_size_in_bytes", 0))


def case(n_steps: int, mode: str, max_gb: float, plan_width: int, plan_cells: int) -> dict:
    scene, _ = load_scene("taylor-bar-cu-146", ["discretisation.dx=6.35e-4", "discretisation.precision=float64",
                                               f"time.dt={DT}", f"time.t_end={n_steps * DT * (1 - 1e-9)}"])
    built = build(scene)
    plan = RolloutPlan(t_end=scene.time.t_end, n_steps=n_steps, width=plan_width, cell_capacity=plan_cells,
                       planned_steps=n_steps)
    f = rollout_fn(scene, {"length": ob.bar_length(scene)}, plan=plan, checkpoint=mode, built=built)
    p0 = built.params
    theta0 = jnp.asarray([float(get_param(p0, p)) for p in PATHS])

    def loss(theta):
        return f(set_params(p0, dict(zip(PATHS, theta))))["length"]

    fwd = jax.jit(loss)
    vg = jax.jit(jax.value_and_grad(loss))
    t0 = time.perf_counter()
    compiled_vg = vg.lower(theta0).compile()
    compile_s = time.perf_counter() - t0
    mem = memory_bytes(compiled_vg)
    mem_fwd = memory_bytes(fwd.lower(theta0).compile())
    row = {"steps": n_steps, "checkpoint": mode, "levels": list(f.lengths), "particles": int(built.particles.n),
           "memory_value_and_grad_bytes": mem, "memory_forward_bytes": mem_fwd, "compile_value_and_grad_s": compile_s,
           "bytes_per_particle_step": mem / (n_steps * built.particles.n)}
    if mem > max_gb * 2**30:
        row["skipped"] = f"needs {mem / 2**30:.1f} GiB > --max-gb {max_gb}"
        return row
    jax.block_until_ready(fwd(theta0))
    t0 = time.perf_counter()
    value = jax.block_until_ready(fwd(theta0))
    row["forward_s"] = time.perf_counter() - t0
    jax.block_until_ready(compiled_vg(theta0))
    t0 = time.perf_counter()
    v, g = jax.block_until_ready(compiled_vg(theta0))
    row["value_and_grad_s"] = time.perf_counter() - t0
    row["ratio"] = row["value_and_grad_s"] / row["forward_s"]
    row["length_m"] = float(value)
    row["grad"] = np.asarray(g).tolist()
    return row


def plot(rows, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a, b) = plt.subplots(1, 2, figsize=(10, 4))
    for mode in sorted({r["checkpoint"] for r in rows}):
        rs = sorted((r for r in rows if r["checkpoint"] == mode), key=lambda r: r["steps"])
        a.loglog([r["steps"] for r in rs], [r["memory_value_and_grad_bytes"] / 2**20 for r in rs], "o-", label=mode)
        timed = [r for r in rs if "ratio" in r]
        if timed:
            b.semilogx([r["steps"] for r in timed], [r["ratio"] for r in timed], "o-", label=mode)
    a.set_xlabel("rollout steps")
    a.set_ylabel("peak memory of value-and-grad [MiB]")
    a.legend(title="checkpoint")
    a.grid(True, which="both", alpha=0.3)
    b.axhline(4.0, color="k", lw=0.8, ls="--", label="goal 4x")
    b.set_xlabel("rollout steps")
    b.set_ylabel("value-and-grad time / forward time")
    b.legend()
    b.grid(True, alpha=0.3)
    fig.suptitle("Gradients through the Taylor bar (240 particles, float64)")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, nargs="+", default=[1000, 4000, 16000])
    ap.add_argument("--modes", nargs="+", default=["none", "step", "nested"])
    ap.add_argument("--max-gb", type=float, default=6.0, help="skip timing a case whose memory exceeds this")
    ap.add_argument("--out", default=str(RESULTS / "gradients.json"))
    args = ap.parse_args(argv)
    # neighbour capacity planned once (the bar at rest keeps its neighbours)
    scene, _ = load_scene("taylor-bar-cu-146", ["discretisation.dx=6.35e-4", "discretisation.precision=float64"])
    from awj_jax.differentiable import plan_rollout

    base = plan_rollout(build(scene), scene.time.t_end)
    rows = []
    load0 = os.getloadavg()
    for n in args.steps:
        for mode in args.modes:
            row = case(n, mode, args.max_gb, base.width, base.cell_capacity)
            row["load_average"] = os.getloadavg()
            rows.append(row)
            print(json.dumps({k: v for k, v in row.items() if k != "grad"}), flush=True)
    out = {"machine": machine_info(), "precision": "float64", "scene": "taylor-bar-cu-146 at R0/dx = 6", "dt": DT,
           "parameters": list(PATHS), "load_average_start": load0, "rows": rows}
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(out, indent=1))
    plot(rows, Path(args.out).with_suffix(".png"))
    print(f"wrote {args.out} and {Path(args.out).with_suffix('.png')}")


if __name__ == "__main__":
    main()
