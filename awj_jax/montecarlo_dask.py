"""A Monte Carlo run (:mod:`awj_jax.montecarlo`) spread over a dask.distributed cluster: one task per batch.

``awj montecarlo SCENE --seeds N --scheduler local:K`` starts a ``LocalCluster`` of K worker processes (one
thread each) on this machine; ``--scheduler tcp://HOST:PORT`` uses a running cluster (a dask-jobqueue
``SLURMCluster``, a ``dask scheduler`` with its workers). Each planned group of seeds with its pad
(:func:`awj_jax.montecarlo.prepare`) is one task, :func:`run_task`: a worker rebuilds the scene from its
resolved TOML (parsed once per worker process), runs the group (:func:`awj_jax.montecarlo.run_group`, no
checkpoint) and returns its samples and status. Workers never write the run file: the client stores each
finished task's seeds and rewrites the file atomically, as the in-process run does after each batch.

Faults:

* a worker that dies mid-task (killed, out of memory) costs only that task: the scheduler runs it again on
  another worker, up to :data:`ALLOWED_FAILURES` worker deaths per task (``distributed.scheduler.allowed-
  failures``, set for a ``local:K`` cluster; a running cluster's scheduler keeps its own setting). A task
  that raises is retried :data:`RETRIES` times (``retries``). A task that still fails is recorded as its
  seeds' failure: status ``"task_error"`` (it raised) or ``"worker_lost"`` (its workers kept dying), the
  reason in ``status_message``; they are finished (not run again on a resume) and left out of the summary.
* a client that dies loses only the tasks that had not been stored: a resume (the same command) runs the
  unfinished groups again from their start. The result is bitwise the same, since a group's result
  depends only on the scene, its seeds, its pad and the devices of the process that runs it (one worker:
  its local devices, as the in-process run uses this process's).

:func:`parse_scheduler` and :func:`check_installed` import neither JAX nor dask (the command line checks
``--scheduler`` before JAX loads).
"""

from __future__ import annotations

import contextlib
import functools
import importlib.util
import math
import time as _time
from pathlib import Path

from awj_jax.output_policy import GuardError

ALLOWED_FAILURES = 3  # worker deaths a task may be part of before it is failed (distributed's KilledWorker)
RETRIES = 1  # reruns of a task that raised
CONNECT_TIMEOUT_S = 5.0  # how long to wait for a tcp:// scheduler to answer
INSTALL = "pip install 'awj_jax[distributed]'"
USAGE = "local:K (K worker processes on this machine) or tcp://HOST:PORT (a running dask scheduler)"


def parse_scheduler(text: str) -> tuple[str, int | str]:
    """("local", K) or ("tcp", "tcp://HOST:PORT") of a ``--scheduler`` value; a one-line error otherwise. K
    lies in [1, the CPU count of this machine] (more processes than cores only share them)."""
    import os

    if text.startswith("local:"):
        k, top = text[len("local:"):], os.cpu_count() or 1
        if not k.isdigit() or not 1 <= int(k) <= top:
            raise GuardError(f"--scheduler {text}: K = {k!r} is out of range: local:K needs an integer K of worker "
                             f"processes in [1, {top}] (the CPU count of this machine)")
        return "local", int(k)
    if text.startswith("tcp://"):
        host, _, port = text[len("tcp://"):].rpartition(":")
        if not host or not port.isdigit() or not 1 <= int(port) <= 65535:
            raise GuardError(f"--scheduler {text}: a running scheduler is tcp://HOST:PORT with a PORT in "
                             "[1, 65535]")
        return "tcp", text
    raise GuardError(f"--scheduler {text!r}: must be {USAGE}")


def check_installed() -> None:
    """A one-line error saying what to install unless dask's distributed can be imported."""
    if importlib.util.find_spec("distributed") is None:
        raise GuardError(f"--scheduler needs dask's distributed, which is not installed: {INSTALL}")


@contextlib.contextmanager
def open_client(spec: tuple[str, int | str], timeout_s: float = CONNECT_TIMEOUT_S):
    """A ``distributed.Client`` of a :func:`parse_scheduler` spec, closed (with the cluster it started) on exit:
    a ``LocalCluster`` of K single-threaded worker processes (its dashboard on a free port), its scheduler
    failing a task after :data:`ALLOWED_FAILURES` worker deaths; or the scheduler at a tcp:// address, a
    one-line error when none answers within ``timeout_s``."""
    import dask
    from distributed import Client, LocalCluster

    kind, where = spec
    if kind == "local":
        with dask.config.set({"distributed.scheduler.allowed-failures": ALLOWED_FAILURES}), \
                LocalCluster(n_workers=where, threads_per_worker=1, processes=True, dashboard_address=":0") as c, \
                Client(c) as client:
            yield client
        return
    try:
        client = Client(where, timeout=f"{timeout_s}s")
    except (OSError, TimeoutError) as exc:
        raise GuardError(f"--scheduler {where}: no dask scheduler answered within {timeout_s:g} s "
                         f"({type(exc).__name__}); start one (dask scheduler) or check HOST:PORT") from None
    with client:
        yield client


def check_workers(client) -> None:
    """A one-line error unless every worker of ``client``'s cluster has the awj_jax of this process (the same
    version): a worker without it would fail every task, and each failure is recorded as its seeds'. Workers
    that join later are not checked."""
    mine = _version()
    for address, theirs in sorted(client.run(_version, on_error="return").items()):
        if theirs != mine:
            has = f"awj_jax {theirs}" if isinstance(theirs, str) else f"no awj_jax ({type(theirs).__name__})"
            raise GuardError(f"--scheduler: worker {address} has {has}, this client awj_jax {mine}: install the "
                             "same awj_jax in the workers' environment")


def _version() -> str:
    """This process's awj_jax version (run on a worker, it fails there without awj_jax)."""
    import awj_jax

    return awj_jax.__version__


@functools.lru_cache(maxsize=4)
def _scene(text: str):
    """The scene of a resolved scene TOML, parsed once per worker process (its compiled steps are reused)."""
    from awj_jax.config import parse_scene

    return parse_scene(text)


def run_task(scene_toml: str, group: list[int], pad: int, compile_cache: bool = False) -> dict:
    """One task: the group of seeds ``group`` (``pad``: its pad_to) of the scene of ``scene_toml`` (resolved
    TOML), run in this process, sharded over its local devices when it has several (as the in-process run).
    Returns {"samples", "status", "wall_s", "particle_steps", "devices"} (plain numbers and numpy arrays)."""
    import jax
    import numpy as np

    from awj_jax.batch import seeds_mesh
    from awj_jax.montecarlo import run_group

    if compile_cache:
        from awj_jax import compile_cache as cache

        cache.enable()
    from awj_jax import precision

    scene = _scene(scene_toml)
    mesh = seeds_mesh() if len(jax.local_devices()) > 1 else None
    with precision.scope(scene.discretisation.precision):  # the task's arrays made and read inside it
        res = run_group(scene, group, pad, mesh=mesh)
        samples = jax.tree.map(lambda v: np.asarray(v) if isinstance(v, jax.Array) else v, res.samples)
    return {"samples": samples, "status": res.status, "wall_s": res.wall_s, "particle_steps": res.particle_steps,
            "devices": ", ".join(str(d) for d in jax.local_devices())}


def _failure(exc: BaseException) -> tuple[str, str]:
    """(status, one-line message) of a task that failed for good."""
    from distributed import KilledWorker

    status = "worker_lost" if isinstance(exc, KilledWorker) else "task_error"
    text = " ".join(str(exc).split())
    return status, f"{type(exc).__name__}: {text}"[:500]


def monte_carlo_dask(scene, seeds, out, client, batch_size: int = 8, resume: bool = True, progress: bool = False,
                     retries: int = RETRIES, compile_cache: bool = False, task=run_task, target=None, report=print):
    """:func:`awj_jax.montecarlo.monte_carlo` with every planned group a task on ``client``'s cluster.

    Every group is submitted at once; each finished task's seeds are stored and the file rewritten atomically
    as it completes (in completion order). The file equals, dataset for dataset and attribute for attribute,
    the in-process run's on a process with the workers' devices (its ``devices`` attribute: those of the
    workers that ran the tasks). With a ``target`` (:mod:`awj_jax.ensemble_ci`) the groups go out in seed
    order, as many at a time as the cluster has worker threads, and this client decides after each stored
    task (:func:`~awj_jax.ensemble_ci.should_stop`, as the in-process run; its line handed to ``report``):
    once the target is met, the tasks still queued or running are cancelled (their seeds stay to run). No
    batch checkpoint is written; a checkpoint ``<out>.ckpt`` left by an in-process run is removed once the
    plan is done. ``task``: the function each task runs, with the
    signature and result of :func:`run_task` (``compile_cache``: whether it enables the persistent
    compilation cache of :mod:`awj_jax.compile_cache`)."""
    from distributed import as_completed

    from awj_jax.config import resolved_toml
    from awj_jax.ensemble_ci import should_stop
    from awj_jax.montecarlo import MonteCarloResult, _store, _write, prepare, progress_bar, sample_times, store_failure

    out = Path(out)
    data, plan, ckpt_path = prepare(scene, seeds, out, batch_size, resume)
    times = sample_times(scene)
    todo = [s for g, _ in plan for s in g]
    text = resolved_toml(scene)
    t0 = _time.perf_counter()
    met = should_stop(data, target, report)  # (a resume may have met it already)
    queue = [] if met else list(plan)
    futures, running, finished = {}, as_completed(), set()
    devices, psteps, computed = set(), 0.0, []

    def top_up():
        """Submit the next groups in seed order: all of them without a target, else until as many are out as
        the cluster has worker threads now (workers that join later get theirs as tasks finish)."""
        out_now = len(futures) - len(finished)
        room = len(queue) if target is None else max(1, sum(client.nthreads().values())) - out_now
        for _ in range(min(room, len(queue))):
            group, pad = queue.pop(0)
            fut = client.submit(task, text, group, pad, compile_cache, retries=retries, pure=False)
            futures[fut] = group
            running.add(fut)

    bar = progress_bar(len(todo)) if progress and queue else None
    top_up()
    try:
        for fut in running:
            group = futures[fut]
            try:
                res = fut.result()
            except Exception as exc:  # the task raised RETRIES + 1 times, or its workers kept dying
                status, message = _failure(exc)
                for seed in group:
                    store_failure(data, seed, times, status, message)
            else:
                devices.add(res["devices"])
                data["attrs"]["devices"] = "; ".join(sorted(devices))
                psteps += res["particle_steps"]
                for b, seed in enumerate(group):
                    _store(data, seed, res["samples"], b, times, res["status"][b])
            computed += group
            finished.add(fut)
            met = should_stop(data, target, report)
            _write(out, data)
            fut.release()
            if bar is not None:
                bar.update(len(group))
            if met:
                break
            top_up()
    finally:
        if bar is not None:
            bar.close()
        for fut in futures:  # (a client stopped part-way, or the target met: its tasks are not left running)
            fut.cancel()
    if plan and len(computed) == len(todo):  # (the plan done)
        ckpt_path.unlink(missing_ok=True)
    elif (not computed and target is not None) or (not plan and not out.exists()):
        _write(out, data)  # (nothing ran: the target's decision recorded all the same)
    wall = _time.perf_counter() - t0
    return MonteCarloResult(path=out, seeds=[int(s) for s in data["seeds"]], computed=computed, wall_s=wall,
                            particle_steps_per_s=psteps / wall if computed and wall > 0 else math.nan)
