"""Chunked rollout: compiled ``lax.scan`` chunks driven from the host.

Between chunks the host

* checks the neighbour list's overflow flag; on overflow it reallocates the
  list with more room in the buffer that overflowed (list width or cell
  capacity, sized from the chunk's start and end positions) and reruns the
  chunk from its start state, so a result is never computed with a truncated
  list (:func:`awj_jax.host_driver.chunk_without_overflow`, the loop a batch
  runs too);
* checks every active particle for NaN/inf and stops with a report (step,
  particle ids, fields) after writing the last good snapshot, and stops with a
  report when a :class:`~awj_jax.host_driver.RunStops` stop trips (energy growth,
  outflow, a starved inlet);
* writes snapshots and diagnostics, reorders particles by cell for memory
  locality, and advances a progress bar.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import time as _time

import jax
import jax.numpy as jnp
import numpy as np

from awj_jax import checkpoint as ckpt
from awj_jax import integrate, time_loop
from awj_jax.errors import SimulationError  # noqa: F401  (re-exported)
from awj_jax.host_driver import (
    RunStops,
    chunk_without_overflow,
    deprecated_name,
    nonfinite_stop,
    stop_books,
    stops_argument,
    total_energy,  # noqa: F401  (re-exported)
)
from awj_jax.snapshot import snapshot_fields
from awj_jax.state import SimState


@functools.partial(jax.jit, static_argnums=(0, 4))
def advance(model, params, state, nbrs, n_steps: int, t_end):
    """``n_steps`` steps (no step starts at or beyond ``t_end``; the last one ends on it).

    Returns (state, nbrs, diags) with diags arrays of shape (n_steps,).
    """
    return integrate.scan_steps(model, params, state, nbrs, n_steps, t_end=t_end)


@functools.partial(jax.jit, static_argnums=(0,))
def _sort(search, state, nbrs):
    order = search.cell_order(state.particles.x)
    state = state.permute(order)
    return state, search.rebuild(state.particles.x, nbrs, active=state.particles.active)


@dataclasses.dataclass
class RunResult:
    state: SimState
    nbrs: object
    diagnostics: dict[str, np.ndarray]
    wall_s: float
    steps: int
    reallocations: int
    particles: int
    failures: list = dataclasses.field(default_factory=list)  # failure events, see Runner.run

    @property
    def n_failed(self) -> int:
        """Failed (eroded) particles at the end of the run (0 without solids)."""
        sol = self.state.particles.solid
        return 0 if sol is None else int(np.asarray(sol.failed).sum())

    @property
    def particle_steps_per_s(self) -> float:
        return self.particles * self.steps / max(self.wall_s, 1e-12)


class Runner:
    """Host-side driver of one simulation.

    model, params     from :func:`awj_jax.scene.build` (static Model, traced Params)
    chunk_steps       steps per compiled chunk
    sort_every        reorder by cell every k accepted chunks (0: never)
    """

    def __init__(self, model, params, chunk_steps: int = 200, sort_every: int = 4):
        self.model = model
        self.params = params
        self.search = model.search
        self.chunk_steps = int(chunk_steps)
        self.sort_every = int(sort_every)
        self.width, self.cell_capacity = 0, 0  # lower bounds of the list's buffers, raised by overflows
        self.reallocations = 0

    def allocate(self, x, active=None):
        return self.search.sized(x, self.width, self.cell_capacity, active=active)

    def initial_state(self, parts, bodies=None):
        """(SimState, nbrs) at t = 0 for particles ``parts`` (and rigid ``bodies``, if any)."""
        nbrs = self.allocate(parts.x, parts.active)
        state = jax.jit(integrate.init_state, static_argnums=0)(self.model, self.params, parts, nbrs, bodies)
        return state, nbrs

    def run_chunk(self, state, nbrs, t_end, n_steps=None):
        """One chunk with overflow recovery (:func:`~awj_jax.host_driver.chunk_without_overflow`: on an
        overflow, the chunk is rerun from its start state with more room in the buffer that overflowed, each
        reallocation compiling the chunk again). Returns (state, nbrs, diags)."""
        n_steps = self.chunk_steps if n_steps is None else n_steps
        t_end = jnp.asarray(t_end, dtype=state.time.dtype)
        return chunk_without_overflow(lambda s, nb: advance(self.model, self.params, s, nb, n_steps, t_end), self,
                                      lambda p: self.allocate(p.x, p.active), state, nbrs)

    def run(self, state, nbrs, t_end: float, max_steps: int | None = None, writer=None,
            snapshots: int = 0, origin=(0.0, 0.0), progress: bool = False, checkpoint_every: int = 0,
            resume: dict | None = None, stops: RunStops | None = None, guards: RunStops | None = None
            ) -> RunResult:
        """Advance to ``t_end`` (or ``max_steps``) with checks and output.

        checkpoint_every  with a writer: checkpoint every k chunks (0: at each chunk that wrote a snapshot)
        resume            the loop counters of a checkpoint (:meth:`restore`), with ``state``/``nbrs`` from it
        stops             stop with a report when too much leaves the box or the energy grows (:class:`RunStops`;
                          ``guards``: its deprecated name, kept for one release)
        """
        n = int(state.particles.n)
        stops = stops_argument(stops, guards) or RunStops()
        diag_rows: list[dict] = []
        snap_times = [t_end * k / snapshots for k in range(1, snapshots + 1)] if snapshots else []
        if resume is None:
            loop = {"chunks": 0, "next_snap": 0, "written": [], "start_steps": int(state.step), "failures": [],
                    **stop_books(state.particles)}
        else:
            loop = dict(resume)
        failures = loop["failures"]
        written = set(loop["written"])

        def write(s):
            if writer is not None and int(s.step) not in written:
                writer.write_snapshot(int(s.step), float(s.time), snapshot_fields(s, origin))
                written.add(int(s.step))

        def stop(message, report, s):
            if writer is not None:
                write(s)
                writer.close(status=message)
            raise SimulationError(message, report)

        if snapshots and resume is None:
            write(state)
        bar = _progress(t_end, progress)
        start_steps = loop["start_steps"]
        first_step = int(state.step)
        wall = 0.0
        # the host's stop rule: :func:`awj_jax.time_loop.short_of_end` (a float32-sized tolerance)
        while time_loop.short_of_end(float(state.time), t_end) and (
                max_steps is None or int(state.step) - start_steps < max_steps):
            n_chunk = self.chunk_steps
            if max_steps is not None:
                n_chunk = min(n_chunk, max_steps - (int(state.step) - start_steps))
            t0 = _time.perf_counter()
            new, new_nbrs, diags = self.run_chunk(state, nbrs, t_end, n_chunk)
            jax.block_until_ready(new)
            wall += _time.perf_counter() - t0
            report = nonfinite_stop(new, int(state.step), float(state.time))
            if report is not None:
                stop(report["message"], report, state)
            nbrs = new_nbrs
            diags = {k: np.asarray(v) for k, v in diags.items()}
            taken = int(new.step) - int(state.step)
            if taken:
                diag_rows.append({k: v[:taken] for k, v in diags.items()})
                if writer is not None:
                    writer.append_diagnostics(diag_rows[-1])
            self._record_failures(state, new, failures)
            state = new
            loop["chunks"] += 1
            if taken:
                guard = stops.check(diag_rows[-1], loop)
                if guard is not None:
                    stop(guard["message"], guard, state)
            crossed = loop["next_snap"]
            while (loop["next_snap"] < len(snap_times)
                   and time_loop.reached(float(state.time), snap_times[loop["next_snap"]])):
                loop["next_snap"] += 1
            snapped = loop["next_snap"] > crossed
            if snapped:
                write(state)  # one per chunk at most: snapshots fall on chunk ends
            if self.sort_every and loop["chunks"] % self.sort_every == 0:
                state, nbrs = _sort(self.search, state, nbrs)
            due = loop["chunks"] % checkpoint_every == 0 if checkpoint_every > 0 else snapped
            if writer is not None and due and taken:
                loop["written"] = sorted(written)
                self.checkpoint(writer, state, nbrs, loop)
            if bar is not None:
                post = {"step": int(state.step), "dt": f"{float(state.dt):.3g}"}
                if failures:
                    post["failed"] = failures[-1]["total"]
                bar.update(float(state.time), **post)
            if taken == 0:
                break
        if snapshots:
            write(state)  # the final state, if the last chunk did not end on a snapshot time
        if bar is not None:
            bar.close()
        all_diags = {k: np.concatenate([r[k] for r in diag_rows]) for k in diag_rows[0]} if diag_rows else {}
        return RunResult(state=state, nbrs=nbrs, diagnostics=all_diags, wall_s=wall,
                         steps=int(state.step) - first_step, reallocations=self.reallocations,
                         particles=n, failures=failures)

    def checkpoint(self, writer, state, nbrs, loop: dict) -> None:
        """Write a checkpoint of the run at this chunk end (see :mod:`awj_jax.checkpoint`)."""
        attrs = {"format": ckpt.FORMAT, "step": int(state.step), "time": float(state.time),
                 "width": self.width, "cell_capacity": self.cell_capacity, "reallocations": self.reallocations,
                 "loop": json.dumps(loop)} | ckpt.neighbour_attrs(nbrs)
        writer.write_checkpoint(ckpt.content(state, nbrs, self.params), attrs)

    def restore(self, path, parts, bodies=None):
        """(state, nbrs, loop counters, checkpoint attrs) from the checkpoint file ``path`` of a run of this
        runner's scene (``parts``/``bodies``: the scene's initial particles and bodies, for the structure)."""
        data, attrs = ckpt.read(path)
        nbrs0 = self.allocate(parts.x, parts.active)
        template = jax.eval_shape(functools.partial(integrate.init_state, self.model), self.params, parts, nbrs0,
                                  bodies)
        state = ckpt.restore("state", data, template, path)
        cap = attrs["nbrs_cell_capacity"]
        nbrs = ckpt.restore("nbrs", data, ckpt.neighbour_template(nbrs0, attrs["nbrs_width"], None if cap < 0 else cap),
                            path)
        self.params = ckpt.restore("params", data, self.params, path)
        self.width, self.cell_capacity = int(attrs["width"]), int(attrs["cell_capacity"])
        self.reallocations = int(attrs["reallocations"])
        return state, nbrs, attrs["loop"], attrs

    @staticmethod
    def _record_failures(old, new, failures):
        """Append {step, time, total, new_ids} when particles failed within the chunk (ids: first 20)."""
        if new.particles.solid is None:
            return
        before = np.asarray(old.particles.solid.failed)
        after = np.asarray(new.particles.solid.failed)
        fresh = np.nonzero(after & ~before)[0]  # one chunk: same particle order in old and new
        if len(fresh):
            ids = np.asarray(new.particles.pid)[fresh].tolist()
            failures.append({"step": int(new.step), "time": float(new.time), "total": int(after.sum()),
                             "new_ids": ids[:20], "new": len(ids)})


_TIME_UNITS = ((1.0, "s"), (1e-3, "ms"), (1e-6, "us"), (1e-9, "ns"))


def time_unit(t: float) -> tuple[float, str]:
    """(scale [s], name) of the largest of s, ms, us, ns in which ``t`` [s] is at least 1."""
    for scale, name in _TIME_UNITS:
        if t >= scale:
            return scale, name
    return _TIME_UNITS[-1]


class _Progress:
    """tqdm bar of simulated time, shown in the unit that suits the run (us for a cutting run)."""

    def __init__(self, t_end: float):
        from tqdm.auto import tqdm

        self.scale, unit = time_unit(t_end)
        self.bar = tqdm(total=round(t_end / self.scale, 6), unit=unit, desc="sim time", leave=True,
                        bar_format="{desc}: {percentage:3.0f}%|{bar}| {n:.3g}/{total:.3g} {unit} "
                                   "[{elapsed}<{remaining}{postfix}]")

    def update(self, t: float, **post):
        self.bar.update(min(t / self.scale, self.bar.total) - self.bar.n)
        self.bar.set_postfix(**post)

    def close(self):
        self.bar.close()


def _progress(total, enabled):
    return _Progress(total) if enabled else None


def __getattr__(name: str):  # Guards: the deprecated name of RunStops, re-exported here before
    return deprecated_name(__name__, name, {"RunStops": RunStops, "stop_books": stop_books})
