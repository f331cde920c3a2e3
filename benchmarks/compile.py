"""Compilation on ``awj run``'s path: scene building, the cutting chunk, and a second run with the cache warm.

Points (each in a fresh process, the persistent compile cache of :mod:`awj_jax.compile_cache` off unless
said):

* ``build``: the XLA compilations while the run's modules are imported (``awj_jax.simulate`` and what it
  pulls in), then while ``awj_jax.scene.build`` builds the scene (count, the seconds XLA spent, the
  programs by name);
* ``chunk``: the chunk's compilation (``rollout.advance``: tracing, lowering to MLIR and the XLA backend
  compile, from JAX's own duration events), with the first chunk's wall time beside it, and what its
  program holds (StableHLO lines, functions, while loops, op counts);
* ``run-cold`` and ``run-warm``: ``awj run SCENE`` itself (``awj_jax.cli.main``), stopped after its first
  chunk, twice, in two fresh processes, on one fresh cache folder: the cache's own counters
  (``/jax/compilation_cache/cache_hits`` and ``cache_misses``, the latter counting programs written),
  the XLA compilations with neither a hit nor a write (``compiled_uncached``: compiled before the cache was
  set), whether the chunk itself was compiled, and the seconds from the process's
  start to the chunk's executable being ready (compiled or loaded from the cache: stepping starts) and to
  the first chunk's end.

Every point records the load average. Counts are steadier than seconds on a shared machine.

    python benchmarks/compile.py [--scene cutting] [--precision float32]

Results: ``benchmarks/results/compile.json`` (``--out``).
"""

from __future__ import annotations

import argparse
import collections
import json
import os
import sys
import tempfile
import time
from pathlib import Path

RESULTS = Path(__file__).resolve().parent / "results"
COMPILE = "/jax/core/compile/backend_compile_duration"
TRACE = "/jax/core/compile/jaxpr_trace_duration"
LOWER = "/jax/core/compile/jaxpr_to_mlir_module_duration"
HITS = "/jax/compilation_cache/cache_hits"
MISSES = "/jax/compilation_cache/cache_misses"
CHUNK = ("advance", "jit(advance)")  # the jitted chunk's names in JAX's events (awj_jax.rollout.advance)


class Recorder:
    """JAX's monitoring events from now on: counts, summed durations, and per-program backend compiles."""

    def __init__(self):
        from jax import monitoring

        self.events = collections.Counter()
        self.seconds = collections.defaultdict(float)
        self.programs = collections.Counter()
        self.by_program = collections.defaultdict(lambda: collections.defaultdict(float))
        self.chunk_ready = None  # time.time() when the chunk's executable was ready (compiled or loaded)
        self.pending = []  # cache events since the last compile ended: a program's come before its compile ends
        self.uncached = collections.Counter()  # programs compiled with the cache set but neither loaded nor written
        monitoring.register_event_listener(self._event)
        monitoring.register_event_duration_secs_listener(self._duration)

    def _event(self, event, **kw):
        self.events[event] += 1
        if event in (HITS, MISSES):
            self.pending.append(event)

    def _duration(self, event, seconds, **kw):
        self.events[event] += 1
        self.seconds[event] += seconds
        name = kw.get("fun_name")
        if name is not None:
            self.by_program[name][event] += seconds
            if event == COMPILE:
                self.programs[name] += 1
                if not self.pending:
                    self.uncached[name] += 1
                self.pending = []
                if name in CHUNK and self.chunk_ready is None:
                    self.chunk_ready = time.time()

    def chunk_seconds(self) -> dict:
        """{event: seconds} spent on the chunk so far."""
        return {k: sum(self.by_program.get(n, {}).get(k, 0.0) for n in CHUNK) for k in (TRACE, LOWER, COMPILE)}

    def snapshot(self) -> dict:
        return {"events": dict(self.events), "seconds": dict(self.seconds), "programs": dict(self.programs)}

    def since(self, before: dict) -> dict:
        """Counts and seconds since ``before`` (a :meth:`snapshot`)."""
        ev = {k: v - before["events"].get(k, 0) for k, v in self.events.items()}
        sec = {k: v - before["seconds"].get(k, 0.0) for k, v in self.seconds.items()}
        prog = {k: v - before["programs"].get(k, 0) for k, v in self.programs.items()}
        return {"backend_compiles": ev.get(COMPILE, 0), "backend_compile_s": round(sec.get(COMPILE, 0.0), 3),
                "traces": ev.get(TRACE, 0), "trace_s": round(sec.get(TRACE, 0.0), 3),
                "lowerings": ev.get(LOWER, 0), "lower_s": round(sec.get(LOWER, 0.0), 3),
                "cache_hits": ev.get(HITS, 0), "cache_misses": ev.get(MISSES, 0),
                "programs": dict(collections.Counter({k: v for k, v in prog.items() if v}).most_common(12))}


def _scene(args):
    from awj_jax.config import load_scene

    return load_scene(args.scene, [f"discretisation.precision={args.precision!r}"])[0]


class _FirstChunk(BaseException):
    """Stops ``awj run`` after its first chunk (no handler of the command line catches it)."""


def _awj_run(args, rec: Recorder, out: dict, t_start: float) -> None:
    """``awj run SCENE`` as the command line runs it, stopped after the first chunk. The cache is set before
    ``rollout`` is imported here (to stop the run), as ``awj run`` sets it before its own imports."""
    from awj_jax import compile_cache

    compile_cache.enable()
    import jax

    from awj_jax import rollout
    from awj_jax.cli import main as awj

    inner = rollout.Runner.run_chunk

    def first_chunk(self, state, nbrs, t_end, n_steps=None):
        before = rec.chunk_seconds()
        t0, s0 = time.perf_counter(), rec.snapshot()
        new, new_nbrs, diags = inner(self, state, nbrs, t_end, n_steps)
        jax.block_until_ready(new)
        chunk = {k: v - before[k] for k, v in rec.chunk_seconds().items()}
        out["first_chunk"] = {"wall_s": round(time.perf_counter() - t0, 3), "steps": int(new.step) - int(state.step),
                              **rec.since(s0),
                              "chunk_trace_s": round(chunk[TRACE], 3), "chunk_lower_s": round(chunk[LOWER], 3),
                              "chunk_backend_compile_s": round(chunk[COMPILE], 3)}
        out["particles"] = int(state.particles.n)
        out["to_first_step_s"] = None if rec.chunk_ready is None else round(rec.chunk_ready - t_start, 3)
        out["to_first_chunk_end_s"] = round(time.time() - t_start, 3)
        raise _FirstChunk()

    rollout.Runner.run_chunk = first_chunk
    with tempfile.TemporaryDirectory(prefix="awj-compile-run-") as tmp:
        try:
            awj(["run", args.scene, "--out", str(Path(tmp) / "run.h5"), "--quiet", "--no-plots",
                 "--set", f"discretisation.precision={args.precision!r}"])
        except _FirstChunk:
            pass
    if "first_chunk" not in out:
        raise SystemExit("compile.py: awj run ended before its first chunk")


def child(args) -> dict:
    """One point, in this (fresh) process."""
    t_start = args.t_parent
    run = args.point in ("run-cold", "run-warm")
    os.environ["AWJ_COMPILE_CACHE"] = args.cache if run else "off"
    rec = Recorder()
    out: dict = {"point": args.point}
    if run:
        _awj_run(args, rec, out, t_start)
        out["process"] = rec.since({"events": {}, "seconds": {}, "programs": {}})
        out["process"]["compiled_uncached"] = dict(rec.uncached.most_common(12))
        out["process"]["written"] = out["process"]["cache_misses"]
        return out
    import jax

    t0, s0 = time.perf_counter(), rec.snapshot()
    from awj_jax.rollout import Runner
    from awj_jax.scene import build
    from awj_jax.simulate import Prepared

    out["import"] = {"wall_s": round(time.perf_counter() - t0, 3), **rec.since(s0)}
    scene = _scene(args)
    t0, s0 = time.perf_counter(), rec.snapshot()
    built = build(scene)
    jax.block_until_ready(built.particles)
    out["build"] = {"wall_s": round(time.perf_counter() - t0, 3), **rec.since(s0)}
    out["particles"] = int(built.particles.n)
    if args.point == "build":
        return out
    runner = Runner(built.model, built.params, chunk_steps=scene.time.chunk_steps,
                    sort_every=scene.numerics.sort_every_chunks)
    prepared = Prepared(scene=scene, built=built, runner=runner)
    t0, s0 = time.perf_counter(), rec.snapshot()
    state, nbrs = prepared.start()
    jax.block_until_ready(state)
    out["initial_state"] = {"wall_s": round(time.perf_counter() - t0, 3), **rec.since(s0)}
    before = rec.chunk_seconds()
    t0, s0 = time.perf_counter(), rec.snapshot()
    new, _, _ = runner.run_chunk(state, nbrs, scene.time.t_end)
    jax.block_until_ready(new)
    chunk = {k: v - before[k] for k, v in rec.chunk_seconds().items()}
    out["first_chunk"] = {"wall_s": round(time.perf_counter() - t0, 3), "steps": int(new.step) - int(state.step),
                          **rec.since(s0), "chunk_trace_s": round(chunk[TRACE], 3),
                          "chunk_lower_s": round(chunk[LOWER], 3), "chunk_backend_compile_s": round(chunk[COMPILE], 3),
                          "chunk_backend_compiles": sum(rec.programs.get(n, 0) for n in CHUNK)}
    out["chunk_program"] = _anatomy(runner, state, nbrs, scene)
    return out


def _anatomy(runner, state, nbrs, scene) -> dict:
    """What the chunk's program holds: its StableHLO's size, loops, functions and the commonest ops."""
    import re

    import jax.numpy as jnp

    from awj_jax.rollout import advance

    text = advance.lower(runner.model, runner.params, state, nbrs, runner.chunk_steps,
                         jnp.asarray(scene.time.t_end, state.time.dtype)).as_text()
    ops = collections.Counter(re.findall(r"= (?:\"?)([a-z_]+\.[a-z_]+)", text))
    return {"stablehlo_lines": text.count("\n"), "functions": text.count("func.func"),
            "while_loops": ops.get("stablehlo.while", 0), "ops": sum(ops.values()),
            "commonest_ops": dict(ops.most_common(12))}


def point(script: str, args, name: str, cache: str) -> dict:
    import subprocess

    argv = [sys.executable, script, "--child", name, "--scene", args.scene, "--precision", args.precision,
            "--cache", cache, "--t-parent", repr(time.time())]
    run = subprocess.run(argv, capture_output=True, text=True, check=False)
    if run.returncode != 0:
        raise SystemExit(f"compile.py: point {name} failed (exit {run.returncode}): {run.stderr[-2000:]}")
    res = json.loads(run.stdout.strip().splitlines()[-1])
    res["load_average"] = [round(v, 2) for v in os.getloadavg()]
    print(f"{name}: {json.dumps({k: v for k, v in res.items() if k != 'process'})[:900]}", flush=True)
    return res


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scene", default="cutting")
    ap.add_argument("--precision", default="float32", choices=("float32", "float64"))
    ap.add_argument("--out", default=str(RESULTS / "compile.json"))
    ap.add_argument("--points", default="build,chunk,run", help="comma-separated: build, chunk, run")
    ap.add_argument("--child", default=None, help=argparse.SUPPRESS)
    ap.add_argument("--cache", default="off", help=argparse.SUPPRESS)
    ap.add_argument("--t-parent", type=float, default=0.0, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.child:
        args.point = args.child
        print(json.dumps(child(args)))
        return 0
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from machine import load_average, machine_info

    wanted = [p.strip() for p in args.points.split(",") if p.strip()]
    bad = sorted(set(wanted) - {"build", "chunk", "run"})
    if bad:
        raise SystemExit(f"compile.py: unknown point(s) {', '.join(bad)}; choose from build, chunk, run")
    script = str(Path(__file__).resolve())
    result = {"machine": machine_info(), "scene": args.scene, "precision": args.precision,
              "load_average_start": load_average(), "points": {}}
    for name in ("build", "chunk"):
        if name in wanted:
            result["points"][name] = point(script, args, name, "off")
    if "run" in wanted:
        with tempfile.TemporaryDirectory(prefix="awj-compile-cache-") as cache:
            for name in ("run-cold", "run-warm"):
                result["points"][name] = point(script, args, name, cache)
            files = list(Path(cache).rglob("*"))
            result["cache_files"] = sum(1 for f in files if f.is_file())
            result["cache_bytes"] = sum(f.stat().st_size for f in files if f.is_file())
    pts = result["points"]
    result["particles"] = next((p["particles"] for p in pts.values() if "particles" in p), None)
    result["load_average_end"] = load_average()
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(result, indent=1) + "\n")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
