"""Throughput of the vmapped seed axis: batch size B = 1, 2, 4, 8, 16 against B sequential runs.

Scene: ``cutting`` (600 m/s jet, 3 garnet grains at random, Ti-6Al-4V), float32, each member a
different random layout (seeds 0 .. B - 1). Each point runs in a fresh process: build the batch,
run one warm-up chunk (compilation and the neighbour lists' capacity settle), then time ``--steps``
steps of every member together. Throughput is particle-steps per second summed over the batch
(B x N x steps / wall time); memory per member is the batched state's bytes / B (device arrays:
particles, rates, bodies, neighbour lists) and the process's peak resident set size.

The sequential reference is one run through the plain Runner (the `awj run` path, particle sorting
included): B sequential runs take B times its wall time, so the speed-up of a batch is its summed
throughput over the plain runner's.

    python benchmarks/batch.py [--steps 200] [--sizes 1 2 4 8 16] [--sharded 8 16 --devices 2]
    python benchmarks/batch.py --quick          # B = 2 and 10 steps (smoke test)

``--sharded B ...`` adds points whose seed axis is sharded over ``--devices`` forced host devices
(``XLA_FLAGS=--xla_force_host_platform_device_count``, ``NamedSharding`` over a ``seeds`` mesh): on a
multi-core CPU each device runs its share of the members on its own thread, the multi-GPU path in
miniature.

Results: ``benchmarks/results/batch.json`` and ``batch.png`` (``--out``).
"""

from __future__ import annotations

import argparse
import json
import resource
import time
from pathlib import Path

from machine import machine_info
from timing import child_point

RESULTS = Path(__file__).resolve().parent / "results"
SCENE = "cutting"


def point(size: int, steps: int) -> dict:
    import jax

    from awj_jax.batch import BatchRunner, build_batch, seeds_mesh
    from awj_jax.config import load_scene

    scene = load_scene(SCENE, ["time.snapshots=0"])[0]
    batch = build_batch(scene, range(size))
    mesh = seeds_mesh() if len(jax.local_devices()) > 1 else None
    runner = BatchRunner(batch, chunk_steps=min(steps, 50), mesh=mesh)
    state, nbrs = runner.initial_state()
    overflows = []
    t0 = time.perf_counter()
    state, nbrs, _ = runner.run_chunk(state, nbrs, 1.0, overflows, 0)  # compile + warm-up
    jax.block_until_ready(state)
    compile_s = time.perf_counter() - t0
    n_chunks = max(1, steps // runner.chunk_steps)
    start, start_nbrs, reruns = state, nbrs, 0
    while True:  # a timed pass whose lists overflowed (realloc + recompile) is rerun with the grown capacity
        before = len(overflows)
        state, nbrs = start, runner.allocate(start.particles) if reruns else start_nbrs
        t0 = time.perf_counter()
        for c in range(n_chunks):
            state, nbrs, _ = runner.run_chunk(state, nbrs, 1.0, overflows, c + 1)
        jax.block_until_ready(state)
        wall = time.perf_counter() - t0
        if len(overflows) == before or reruns >= 3:
            break
        reruns += 1
    timed = n_chunks * runner.chunk_steps
    state_bytes = sum(a.nbytes for a in jax.tree_util.tree_leaves(state))
    nbr_bytes = int(nbrs.idx.nbytes)
    return {"batch": size, "particles_per_member": batch.n, "steps": timed, "wall_s": wall,
            "wall_s_per_step": wall / timed, "particle_steps_per_s": size * batch.n * timed / wall,
            "compile_and_warmup_s": compile_s, "state_bytes_per_member": state_bytes / size,
            "neighbour_list_bytes_per_member": nbr_bytes / size,
            "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
            "overflows": len(overflows), "timed_pass_reruns": reruns, "devices": len(jax.local_devices())}


def runner_point(steps: int) -> dict:
    """One run of the scene through the plain Runner (what `awj run` and B sequential runs use)."""
    from timing import warm_then_time

    from awj_jax.config import load_scene
    from awj_jax.simulate import prepare

    prep = prepare(load_scene(SCENE, ["time.snapshots=0"])[0])
    state, nbrs = prep.start()
    res, *_ = warm_then_time(prep.runner, state, nbrs, steps, min(steps, 50))
    return {"batch": 0, "particles_per_member": res.particles, "steps": res.steps, "wall_s": res.wall_s,
            "wall_s_per_step": res.wall_s / res.steps, "particle_steps_per_s": res.particle_steps_per_s}


def plot(report: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    pts = report["points"]
    b = [p["batch"] for p in pts]
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 3.8), layout="constrained")
    a1.plot(b, [p["particle_steps_per_s"] / 1e6 for p in pts], "o-", label="batched")
    seq = report["sequential"]["particle_steps_per_s"] / 1e6
    if report.get("sharded"):
        sh = report["sharded"]
        a1.plot([p["batch"] for p in sh], [p["particle_steps_per_s"] / 1e6 for p in sh], "s-",
                label=f"batched, sharded over {sh[0]['devices']} host devices")
    a1.axhline(seq, color="k", ls="--", label="sequential runs (plain runner)")
    a1.set(xscale="log", xlabel="batch size B", ylabel="M particle-steps/s (summed)", xticks=b, xticklabels=b,
           title="throughput")
    a1.legend()
    a2.plot(b, [p["state_bytes_per_member"] / 1e6 for p in pts], "o-", label="state")
    a2.plot(b, [p["neighbour_list_bytes_per_member"] / 1e6 for p in pts], "s-", label="neighbour list")
    a2.set(xscale="log", xlabel="batch size B", ylabel="MB per member", xticks=b, xticklabels=b,
           title="device memory per member")
    a2.legend()
    fig.suptitle(f"{report['scene']} scene, float32, {report['machine'].get('cpu', '?')}", fontsize="small")
    fig.savefig(path, dpi=150)
    plt.close(fig)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=200)
    ap.add_argument("--sizes", type=int, nargs="+", default=[1, 2, 4, 8, 16])
    ap.add_argument("--sharded", type=int, nargs="*", default=[], help="batch sizes also run sharded")
    ap.add_argument("--devices", type=int, default=2, help="forced host devices of the sharded points")
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--note", default="")
    ap.add_argument("--out", type=Path, default=RESULTS / "batch.json")
    ap.add_argument("--point", nargs=2, type=int, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.point:
        size, steps = args.point
        print(json.dumps(runner_point(steps) if size == 0 else point(size, steps)))
        return 0
    if args.quick:
        args.sizes, args.steps = [2], 10  # one batched point: each point is a fresh process and a compile
    points = []
    for b in args.sizes:
        p = child_point(__file__, ["--point", str(b), str(args.steps)])
        points.append(p)
        print(f"B = {b:2d}: {p['particle_steps_per_s'] / 1e6:6.3f} M particle-steps/s summed, "
              f"{1e3 * p['wall_s_per_step']:.1f} ms per batched step, "
              f"{p['state_bytes_per_member'] / 1e6:.2f} MB state per member", flush=True)
    sharded = []
    env = {"XLA_FLAGS": f"--xla_force_host_platform_device_count={args.devices}"}
    for b in args.sharded:
        p = child_point(__file__, ["--point", str(b), str(args.steps)], env=env)
        sharded.append(p)
        print(f"B = {b:2d} over {p['devices']} devices: {p['particle_steps_per_s'] / 1e6:6.3f} M particle-steps/s "
              f"summed, {1e3 * p['wall_s_per_step']:.1f} ms per batched step", flush=True)
    seq = child_point(__file__, ["--point", "0", str(args.steps)])
    print(f"plain runner: {seq['particle_steps_per_s'] / 1e6:6.3f} M particle-steps/s (B sequential runs)")
    base = seq["particle_steps_per_s"]
    report = {"machine": machine_info(), "note": args.note, "quick": args.quick, "scene": SCENE,
              "precision": "float32", "points": points, "sequential": seq,
              "speedup_over_sequential": {str(p["batch"]): p["particle_steps_per_s"] / base for p in points},
              "sharded": sharded,
              "sharded_speedup_over_sequential": {str(p["batch"]): p["particle_steps_per_s"] / base
                                                  for p in sharded}}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(report, indent=2) + "\n")
    plot(report, args.out.with_suffix(".png"))
    for b, s in report["speedup_over_sequential"].items():
        print(f"B = {b}: {s:.2f} x the throughput of sequential runs")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
