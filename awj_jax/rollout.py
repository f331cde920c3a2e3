"""Chunked rollout: compiled ``lax.scan`` chunks driven from the host.

Between chunks the host

* checks the neighbour list's overflow flag; on overflow it reallocates the
  list with more room in the buffer that overflowed (list width or cell
  capacity, sized from the chunk's start and end positions) and reruns the
  chunk from its start state, so a result is never computed with a truncated
  list;
* checks every active particle for NaN/inf and stops with a report (step,
  particle ids, fields) after writing the last good snapshot;
* writes snapshots and diagnostics, reorders particles by cell for memory
  locality, and advances a progress bar.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import math
import time as _time

import jax
import jax.numpy as jnp
import numpy as np

from awj_jax import checkpoint as ckpt
from awj_jax import integrate
from awj_jax.errors import SimulationError  # noqa: F401  (re-exported)
from awj_jax.nonfinite import nonfinite_report
from awj_jax.snapshot import snapshot_fields
from awj_jax.state import SimState


@dataclasses.dataclass(frozen=True)
class Guards:
    """Stops for a run gone wrong, checked after every chunk (scene keys ``numerics.max_outflow_fraction``
    and ``numerics.max_energy_growth``).

    max_outflow_fraction  largest fraction of the movable (non-wall) particles that may leave the box
    max_energy_growth     largest relative growth of the total energy books, (E - E0) / E0, with
                          E = kinetic + internal + contact + the energy carried out (diagnostics)
    """

    max_outflow_fraction: float = 1.0
    max_energy_growth: float = math.inf

    def check(self, rows: dict[str, np.ndarray], loop: dict) -> dict | None:
        """None, or a report with a ``message``, for one chunk's diagnostics ``rows``; ``loop`` carries
        movable0 (the movable particle count at the start) and energy0 (set here at the first call)."""
        energy = total_energy(rows)
        if energy is not None and len(energy):
            if loop.get("energy0") is None:
                loop["energy0"] = float(energy[0])
            e0 = loop["energy0"]
            growth = (float(np.max(energy)) - e0) / e0 if e0 > 0.0 else 0.0
            if growth > self.max_energy_growth:
                return {"guard": "energy", "time": float(rows["time"][-1]), "energy0": e0,
                        "energy": float(np.max(energy)),
                        "message": f"the total energy grew from {e0:.4g} to {float(np.max(energy)):.4g} J/m "
                                   f"(+{100 * growth:.3g} %, more than numerics.max_energy_growth = "
                                   f"{self.max_energy_growth:g}) by t = {float(rows['time'][-1]):.4g} s: the run "
                                   "is unstable (time step too large?)"}
        for key, what, fix in (("inflow_missing", "water particles found no free slot at the inlet", "inflow.reserve"),
                               ("inflow_missing_grains", "times a grain due found no free node slot at the inlet",
                                "inflow.grain_slots")):
            if key in rows and len(rows[key]) and int(rows[key][-1]) > 0:
                return {"guard": key, "time": float(rows["time"][-1]), "count": int(rows[key][-1]),
                        "message": f"{int(rows[key][-1])} {what} by t = {float(rows['time'][-1]):.4g} s: raise {fix}"}
        movable0 = loop.get("movable0", 0)
        if "n_active" in rows and movable0 > 0 and self.max_outflow_fraction < 1.0:
            left = movable0 - (int(rows["n_active"][-1]) - loop.get("walls", 0))
            if left > self.max_outflow_fraction * movable0:
                frac = left / movable0
                return {"guard": "outflow", "time": float(rows["time"][-1]), "left": left, "movable": movable0,
                        "message": f"{left} of {movable0} particles ({100 * frac:.3g} %) left the box by t = "
                                   f"{float(rows['time'][-1]):.4g} s, more than numerics.max_outflow_fraction = "
                                   f"{self.max_outflow_fraction:g}: the run is unstable or the box too small"}
        return None


def total_energy(rows: dict[str, np.ndarray]) -> np.ndarray | None:
    """E = kinetic + internal + contact + outflow_kinetic + outflow_internal [J/m] per row (the energy books
    of :func:`awj_jax.integrate.diagnostics`), less what an inlet fed and the work of its band
    (inflow_kinetic + inflow_internal + inlet_work), or None without those columns."""
    if "kinetic" not in rows or "internal" not in rows:
        return None
    e = np.asarray(rows["kinetic"], np.float64) + np.asarray(rows["internal"], np.float64)
    for k in ("contact", "outflow_kinetic", "outflow_internal"):
        if k in rows:
            e = e + np.asarray(rows[k], np.float64)
    for k in ("inflow_kinetic", "inflow_internal", "inlet_work"):
        if k in rows:
            e = e - np.asarray(rows[k], np.float64)
    return e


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
        """One chunk with overflow recovery. Returns (state, nbrs, diags)."""
        n_steps = self.chunk_steps if n_steps is None else n_steps
        t_end = jnp.asarray(t_end, dtype=state.time.dtype)
        while True:
            new, new_nbrs, diags = advance(self.model, self.params, state, nbrs, n_steps, t_end)
            if not bool(new_nbrs.did_buffer_overflow):
                return new, new_nbrs, diags
            # Rerun from the chunk's start state with more room in the buffer that overflowed,
            # sized from the chunk's start and end positions (each reallocation recompiles the chunk).
            self.reallocations += 1
            p0, p1 = state.particles, new.particles
            self.width, self.cell_capacity = self.search.regrown(new_nbrs, [p0.x, p1.x], [p0.active, p1.active])
            nbrs = self.allocate(state.particles.x, state.particles.active)

    def run(self, state, nbrs, t_end: float, max_steps: int | None = None, writer=None,
            snapshots: int = 0, origin=(0.0, 0.0), progress: bool = False, checkpoint_every: int = 0,
            resume: dict | None = None, guards: Guards | None = None) -> RunResult:
        """Advance to ``t_end`` (or ``max_steps``) with checks and output.

        checkpoint_every  with a writer: checkpoint every k chunks (0: at each chunk that wrote a snapshot)
        resume            the loop counters of a checkpoint (:meth:`restore`), with ``state``/``nbrs`` from it
        guards            stop with a report when too much leaves the box or the energy grows (:class:`Guards`)
        """
        n = int(state.particles.n)
        guards = guards or Guards()
        diag_rows: list[dict] = []
        snap_times = [t_end * k / snapshots for k in range(1, snapshots + 1)] if snapshots else []
        if resume is None:
            p = state.particles
            active, wall_ = np.asarray(p.active), np.asarray(p.wall)
            loop = {"chunks": 0, "next_snap": 0, "written": [], "start_steps": int(state.step), "failures": [],
                    "movable0": int(np.sum(active & ~wall_)), "walls": int(np.sum(active & wall_)), "energy0": None}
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
        # Time is carried in the run's precision: compare with a float32-sized tolerance.
        tol = 1e-6
        while float(state.time) < t_end * (1 - tol) and (
                max_steps is None or int(state.step) - start_steps < max_steps):
            n_chunk = self.chunk_steps
            if max_steps is not None:
                n_chunk = min(n_chunk, max_steps - (int(state.step) - start_steps))
            t0 = _time.perf_counter()
            new, new_nbrs, diags = self.run_chunk(state, nbrs, t_end, n_chunk)
            jax.block_until_ready(new)
            wall += _time.perf_counter() - t0
            report = nonfinite_report(new)
            if report is not None:
                report["last_good_step"] = int(state.step)
                report["last_good_time"] = float(state.time)
                stop(f"non-finite state within steps {int(state.step)}..{int(new.step)} "
                     f"(t = {float(state.time):.6g} s); last good state at step {int(state.step)}; "
                     f"particle ids by field: {report['nonfinite_particle_ids']}", report, state)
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
                guard = guards.check(diag_rows[-1], loop)
                if guard is not None:
                    stop(guard["message"], guard, state)
            crossed = loop["next_snap"]
            while (loop["next_snap"] < len(snap_times)
                   and float(state.time) >= snap_times[loop["next_snap"]] * (1 - tol)):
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
