"""Many random grain layouts of one scene as one batch: a leading seed axis.

Member b of a batch is the scene with every random ``[[grains]]`` layout drawn from seed
``seeds[b]`` (:func:`scene_for_seed`; ``awj run SCENE --seed K`` runs member K alone). The
layouts of all members are drawn at once, one jit-compiled ``vmap`` of
:func:`~awj_jax.abrasives.layouts.sample_layout` over the B keys per grains group
(:func:`draw_layouts`). The members' particles are then built from them on the host (their
particle counts differ by the water each layout displaces), padded to one count N with
inactive, massless particles, and stacked on axis 0: every leaf of the batched
:class:`~awj_jax.state.SimState` has shape (B, ...). One compiled chunk steps all members
(vmapped halves of the leap-frog step around one batch-wide neighbour rebuild decision,
:func:`_batched_advance`); each member keeps its own time step and stops at t_end.

Neighbour lists: every member gets the capacity the widest one needs
(:meth:`NeighbourSearch.allocate_batch`). When any member's list overflows, the whole batch
is reallocated with more room and the chunk rerun from its start state, so no member is ever
computed with a truncated list; :attr:`BatchResult.overflows` says which members overflowed.
Only the buffer that overflowed grows (:meth:`NeighbourSearch.regrown`), to what the chunk's
start and end positions need: at jet impact it is the cell list that fills (a fuller
cell), and growing the list width with it would double the cost of every later step.

Stops: after every chunk each member is checked on its own, as ``awj run`` checks a run, for a non-finite
state and by the run-time stops (:class:`~awj_jax.host_driver.RunStops`, from the scene's numerics); a member
that trips one is stopped (frozen at its last good state) and marked in :attr:`BatchResult.status`, and the
others go on (:class:`BatchRunner`). The overflow-and-rerun loop is :mod:`awj_jax.host_driver`'s, the one the
single runner uses.

Devices: with several devices (GPUs, a TPU slice, or forced CPU devices) the batch axis is
sharded over a ``Mesh`` with one axis named ``seeds`` (``NamedSharding(mesh, P("seeds"))``);
the batch is padded to a multiple of the device count with copies of its last member, which
are dropped from the results.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import time as _time

import jax
import jax.numpy as jnp
import numpy as np

from awj_jax import integrate, time_loop
from awj_jax.abrasives.layouts import Layout, sample_layouts
from awj_jax.config import Scene, scene_for_seed  # noqa: F401  (scene_for_seed re-exported)
from awj_jax.host_driver import RunStops, chunk_without_overflow, nonfinite_stop, stop_books, stops_argument
from awj_jax.pytree import replace
from awj_jax.scene import Built, build
from awj_jax.scene_grains import fed_jet, grain_layout_params
from awj_jax.schema import ConfigError

MEMBERS_AXIS = "members"  # the vmap axis of a batch's members (Model.members_axis)


def pad_particles(parts, n: int):
    """``parts`` with n - N inactive, massless padding particles appended (copies of particle 0, never
    interacting: inactive particles are parked apart in the neighbour search)."""
    extra = n - parts.n
    if extra < 0:
        raise ValueError(f"cannot pad {parts.n} particles to {n}")
    if extra == 0:
        return parts

    def pad(a):
        return jnp.concatenate([a, jnp.repeat(a[:1], extra, axis=0)])

    out = jax.tree_util.tree_map(pad, parts)
    fill = jnp.arange(parts.n, n)
    return replace(out, active=out.active.at[fill].set(False), mass=out.mass.at[fill].set(0.0),
                   pid=out.pid.at[fill].set(fill.astype(out.pid.dtype)),
                   body=out.body.at[fill].set(-1), wall=out.wall.at[fill].set(False))


def stack(trees):
    """Stack pytrees of equal structure on a new leading axis."""
    return jax.tree_util.tree_map(lambda *a: jnp.stack(a), *trees)


def member(tree, b: int):
    """Member b of a batched pytree."""
    return jax.tree_util.tree_map(lambda a: a[b], tree)


def seeds_mesh(devices=None):
    """A 1-D ``Mesh`` named ``seeds`` over ``devices`` (default: every local device)."""
    from jax.sharding import Mesh

    devices = jax.local_devices() if devices is None else devices
    return Mesh(np.asarray(devices), ("seeds",))


def shard_over_seeds(tree, mesh):
    """Place a batched pytree with its leading axis split over the mesh's ``seeds`` axis."""
    from jax.sharding import NamedSharding
    from jax.sharding import PartitionSpec as P

    sharding = NamedSharding(mesh, P("seeds"))
    return jax.tree_util.tree_map(lambda a: jax.device_put(a, sharding), tree)


@dataclasses.dataclass
class Batch:
    """B members of one scene, padded to N particles. built: the members' Built (unpadded)."""

    scene: Scene
    seeds: tuple[int, ...]
    built: list[Built]
    n: int
    model: object
    params: object  # Params shared by the members
    particles: object  # batched Particles (B, N, ...)
    bodies: object  # batched RigidBodies or None

    @property
    def size(self) -> int:
        return len(self.seeds)

    @property
    def origin(self):
        return self.built[0].origin


def seed_keys(seeds, offset: int = 0):
    """(B, 2) PRNG keys ``jax.random.PRNGKey(seed + offset)`` of every seed, in one vmapped call."""
    seeds = np.asarray(seeds, dtype=np.int64) + int(offset)
    if seeds.size and (seeds.min() < 0 or seeds.max() > np.iinfo(np.uint32).max):
        raise ConfigError(f"seeds must lie in [0, {np.iinfo(np.uint32).max}] (got {seeds.min()} .. {seeds.max()})")
    return jax.vmap(jax.random.PRNGKey)(jnp.asarray(seeds, dtype=jnp.uint32))


def draw_layouts(scene: Scene, seeds) -> dict[int, Layout]:
    """Every random ``[[grains]]`` group's layouts for all ``seeds`` at once.

    Group i of member ``seed`` is drawn from ``PRNGKey(seed + i)``, as :func:`scene_for_seed` sets it.
    Returns {group index: Layout with a leading (B,) axis}: one jit-compiled
    ``vmap(sample_layout)`` over the B keys per group.

    The draws are float32 whatever the scene's precision and JAX's x64 mode
    (:data:`awj_jax.abrasives.layouts.LAYOUT_DTYPE`), as a single run's are: a seed's member does not
    depend on the precision or on what a process built before it.
    """
    fed = fed_jet(scene)
    out = {}
    for i, g in enumerate(scene.grains):
        if g.layout != "random":
            continue
        _, params, _ = grain_layout_params(scene, i, fed)
        out[i] = sample_layouts(params, seed_keys(seeds, i))
    return out


def build_batch(scene: Scene, seeds) -> Batch:
    """Draw the members' layouts in one vmapped call per grains group (:func:`draw_layouts`), build one
    member per seed from its layout (host: each layout displaces different water), pad them to the
    largest particle count and stack them."""
    seeds = tuple(int(s) for s in seeds)
    if not seeds:
        raise ValueError("a batch needs at least one seed")
    layouts = draw_layouts(scene_for_seed(scene, seeds[0]), seeds)
    built = [build(scene_for_seed(scene, s), {i: member(lay, b) for i, lay in layouts.items()})
             for b, s in enumerate(seeds)]
    nodes = [b.model.n_nodes for b in built]  # the node count of a grain depends on its angle
    n = max(b.particles.n for b in built)
    if len(set(nodes)) > 1:
        n += 1  # every member then ends with a padding particle: the node passes' filler row
    # the compacted radial return picks its buffer for the whole batch (Model.members_axis)
    model = dataclasses.replace(built[0].model, parking=n, n_nodes=max(nodes), members_axis=MEMBERS_AXIS)
    parts = stack([pad_particles(b.particles, n) for b in built])
    bodies = stack([b.bodies for b in built]) if built[0].bodies is not None else None
    return Batch(scene=scene, seeds=seeds, built=built, n=n, model=model, params=built[0].params,
                 particles=parts, bodies=bodies)


@functools.cache
def _batched_advance(model, n_steps: int):
    """jit of ``n_steps`` batched steps: (params, SimState (B, ...), lists (B, ...), t_end) ->
    (state, lists, diags name -> (B, n_steps)); no step of a member starts at or beyond t_end
    (:func:`awj_jax.time_loop.scan_steps` with ``members``).

    Each step is ``vmap`` of :func:`integrate.drift`, the neighbour update, and ``vmap`` of
    :func:`integrate.finish`. The update is where a plain ``vmap`` of the whole step loses: jax-md
    decides per list with a ``lax.cond`` whether to rebuild, and under ``vmap`` that cond's batched
    predicate turns it into a ``select`` that rebuilds every member on every step. Here the
    decision "may any member rebuild" (:meth:`NeighbourSearch.may_rebuild`) is taken once for the
    batch, outside the vmap, in an unbatched cond; only on its true branch does the vmapped jax-md
    update run, and that keeps each member's own rebuild-or-keep choice, so every member sees the
    lists it would see alone.
    """
    search = model.search

    def update(xg, nb, run):
        return time_loop.where_members(run, jax.vmap(lambda x, n: n.update(x))(xg, nb), nb)

    def step(params, s, nb, run):
        """One batched step of the members (clipped to t_end by the time loop); ``run`` (B,): those still before it."""
        half, bodies = jax.vmap(lambda st: integrate.drift(model, st))(s)
        xg = jax.vmap(search.grid_positions)(half.x, half.active)
        may = jnp.any(jax.vmap(search.may_rebuild)(xg, nb) & run)
        nb = jax.lax.cond(may, update, lambda xg, nb, run: nb, xg, nb, run)
        finish = jax.vmap(lambda st, h, b, n: integrate.finish(model, params, st, h, b, n), axis_name=MEMBERS_AXIS)
        return finish(s, half, bodies, nb), nb

    def chunk(params, state, nbrs, t_end):
        return time_loop.scan_steps(functools.partial(step, params), integrate.diagnostics, state, nbrs, n_steps,
                                    t_end=t_end, members=True)

    return jax.jit(chunk)


@functools.cache
def _batched_init(model):
    return jax.jit(jax.vmap(lambda prm, p, nb, b: integrate.init_state(model, prm, p, nb, b),
                            in_axes=(None, 0, 0, 0)))


@dataclasses.dataclass
class BatchResult:
    """states: the batched final SimState (B, ...) (padding members dropped); diagnostics: name -> (B, steps);
    overflows: per chunk that overflowed, {"chunk", "step", "members"}; samples: what ``on_sample`` returned.

    status: per member, {"status", "message", "time", "step", "samples"}: "done" (message "") or the name of
    the stop that took it out of the batch ("nonfinite", or a :class:`~awj_jax.host_driver.RunStops` name:
    "energy", "outflow", "inflow_missing", "inflow_missing_grains") with that stop's report; the time and step
    of its final (for a stopped member: frozen) state; how many of ``samples`` were taken before it stopped
    (the later ones, and its diagnostics after the stop, show its frozen state: not results)."""

    states: object
    diagnostics: dict
    steps: int
    wall_s: float
    particles: int
    overflows: list
    samples: list
    status: list = dataclasses.field(default_factory=list)

    @property
    def stopped(self) -> list[int]:
        """The members that a stop took out of the batch."""
        return [b for b, s in enumerate(self.status) if s["status"] != "done"]

    @property
    def particle_steps_per_s(self) -> float:
        """Summed over the members: B x N x steps / wall time."""
        b = int(self.states.time.shape[0])
        return b * self.particles * self.steps / max(self.wall_s, 1e-12)


class BatchRunner:
    """Steps a :class:`Batch` with one compiled, vmapped chunk, sharded over ``mesh`` if given.

    After every chunk each member is checked on its own as a single run is (:mod:`awj_jax.host_driver`): its
    state for NaN/inf, and the run-time :class:`~awj_jax.host_driver.RunStops` on its own diagnostics and books
    (its movable particle count and energy at the start). A member that trips one is stopped and marked
    (:attr:`BatchResult.status`) and the others go on: it is frozen by its own end time, set to its current
    time (the time loop leaves a member at or past its t_end as it is). The state it keeps is its last good
    one: after a non-finite chunk the chunk's start state (the non-finite state is dropped); after a guard on
    the diagnostics the chunk's end state (finite: the state the guard judged, the one a single run writes as
    its last snapshot). A frozen member touches no other member's steps: the batch-wide neighbour rebuild
    decision counts running members only and its own list is never updated (so it never overflows); what it
    still shares is what a member that reached t_end shares (the capacity of a reallocation made for another
    member's overflow, and the compacted Johnson-Cook return's buffer, chosen for the largest member's count:
    the same results to round-off).
    """

    def __init__(self, batch: Batch, chunk_steps: int | None = None, mesh=None, extra_capacity: int = 0,
                 pad_to: int = 0):
        self.batch = batch
        self.search = batch.model.search
        self.chunk_steps = int(chunk_steps or batch.scene.time.chunk_steps)
        self.mesh = mesh
        self.extra_capacity = int(extra_capacity)
        self.width, self.cell_capacity = 0, 0  # lower bounds, raised by overflows
        self.reallocations = 0
        self.members: list[dict] = []  # per member: its stop status and guard books (run); JSON, for checkpoints
        n_dev = 1 if mesh is None else mesh.devices.size
        # members incl. copies of the last one: a multiple of the device count, at least pad_to (a short
        # last batch of a Monte Carlo run then reuses the compiled step)
        self.padded = -(-max(batch.size, pad_to) // n_dev) * n_dev

    def _pad_batch(self, tree):
        extra = self.padded - self.batch.size
        if extra == 0:
            return tree
        return jax.tree_util.tree_map(lambda a: jnp.concatenate([a, jnp.repeat(a[-1:], extra, axis=0)]), tree)

    def _place(self, tree):
        return tree if self.mesh is None else shard_over_seeds(tree, self.mesh)

    def allocate(self, parts):
        """Neighbour lists (B, ...) for batched particles, each with the capacity the widest member needs."""
        search = self.batch.model.search
        xs = [parts.x[b] for b in range(parts.x.shape[0])]
        actives = [parts.active[b] for b in range(parts.x.shape[0])]
        return self._place(search.allocate_batch(xs, self.extra_capacity, actives=actives, width=self.width,
                                                 cell_capacity=self.cell_capacity))

    def initial_state(self, nbrs=None):
        """(batched SimState, batched neighbour lists) at t = 0 (``nbrs``: lists to start from instead)."""
        parts = self._place(self._pad_batch(self.batch.particles))
        bodies = None if self.batch.bodies is None else self._place(self._pad_batch(self.batch.bodies))
        nbrs = self.allocate(parts) if nbrs is None else self._place(nbrs)
        state = _batched_init(self.batch.model)(self.batch.params, parts, nbrs, bodies)
        return state, nbrs

    def run_chunk(self, state, nbrs, t_end, overflows: list, chunk: int):
        """One chunk for every member; on any member's overflow, reallocate the batch and rerun it
        (:func:`~awj_jax.host_driver.chunk_without_overflow`). ``t_end``: one end time, or one per member (B,)."""
        t_end = self._place(jnp.broadcast_to(jnp.asarray(t_end, dtype=state.time.dtype), state.time.shape))
        step = int(np.max(np.asarray(state.step)))
        advance = _batched_advance(self.batch.model, self.chunk_steps)

        def overflowed(ids):
            overflows.append({"chunk": chunk, "step": step, "members": ids})

        return chunk_without_overflow(lambda s, nb: advance(self.batch.params, s, nb, t_end), self, self.allocate,
                                      state, nbrs, members=self.batch.size, on_overflow=overflowed)

    def _copies(self, b: int) -> list[int]:
        """Member b and, for the last member, its device-padding copies (stopped with it)."""
        return [b] + (list(range(self.batch.size, self.padded)) if b == self.batch.size - 1 else [])

    def _fresh_members(self) -> list[dict]:
        """Every member running, with its guard books from its particles at t = 0."""
        return [{"status": None, "message": "", "samples": 0, "books": stop_books(member(self.batch.particles, b))}
                for b in range(self.batch.size)]

    def _ends(self, state, t_end: float) -> np.ndarray:
        """(padded,) end times: t_end, and a stopped member's own time (it is frozen)."""
        time = np.asarray(state.time)
        ends = np.full(self.padded, t_end, dtype=time.dtype)
        for b, m in enumerate(self.members):
            if m["status"] is not None:
                for c in self._copies(b):
                    ends[c] = time[c]
        return ends

    def _running(self) -> list[int]:
        """The members no stop has taken out of the batch."""
        return [b for b, m in enumerate(self.members) if m["status"] is None]

    def _check(self, state, new, diags, stops: RunStops, samples: int):
        """Stop and mark each running member that this chunk (``state`` -> ``new``, diags (padded, steps)) took
        to a non-finite state or past a guard. Returns the batched state to go on from: ``new`` with the chunk's
        start state put back for the members that went non-finite."""
        steps0, steps1, times0 = np.asarray(state.step), np.asarray(new.step), np.asarray(state.time)
        back = np.zeros(self.padded, bool)
        for b in self._running():
            stop = nonfinite_stop(member(new, b), int(steps0[b]), float(times0[b]))
            if stop is not None:
                back[self._copies(b)] = True
            else:
                taken = int(steps1[b]) - int(steps0[b])
                rows = {k: v[b, :taken] for k, v in diags.items()}
                stop = stops.check(rows, self.members[b]["books"]) if taken else None
            if stop is not None:
                self.members[b].update(status=stop["guard"], message=stop["message"], samples=samples)
        if back.any():
            new = self._place(time_loop.where_members(jnp.asarray(back), state, new))
        return new

    def run(self, t_end: float, sample_times=(), on_sample=None, progress=None, nbrs=None, checkpoint=None,
            resume=None, stops: RunStops | None = None, guards: RunStops | None = None) -> BatchResult:
        """Advance every member to ``t_end``, stopping (and marking) the members that trip a guard.

        sample_times  times [s] at which ``on_sample(states, t)`` is called (at the first chunk end at or
                      after each at which every running member has reached it; t is the sample time) with
                      the batched states, padding dropped (a stopped member's frozen state included)
        progress      optional callable(fraction done) after each chunk
        nbrs          neighbour lists to start from (default: allocated for the batch)
        checkpoint    optional callable(state, nbrs, samples, chunk) at each chunk end that took a sample
                      (the padded batched state and lists; for :func:`awj_jax.montecarlo` restarts), with
                      :attr:`members` (JSON) to store along
        resume        {"state", "nbrs", "samples", "chunk"} of such a checkpoint to go on from, and its
                      "members" (None: every member running, its energy at the start taken afresh)
        stops         the run-time stops (default: the scene's numerics, as ``awj run`` takes them;
                      ``guards``: its deprecated name, kept for one release)
        """
        stops = stops_argument(stops, guards)
        stops = RunStops.from_numerics(self.batch.scene.numerics) if stops is None else stops
        size = self.batch.size
        overflows, rows = [], []
        pending = sorted(float(t) for t in sample_times)
        if resume is None:
            state, nbrs = self.initial_state(nbrs)
            self.members = self._fresh_members()
            samples, chunk = [], 0
            if pending and pending[0] <= 0.0 and on_sample is not None:
                samples.append(on_sample(member_slice(state, size), pending.pop(0)))
        else:
            state, nbrs = self._place(resume["state"]), self._place(resume["nbrs"])
            samples, chunk = list(resume["samples"]), int(resume["chunk"])
            pending = pending[len(samples):]
            members = resume.get("members")
            self.members = [dict(m) for m in members] if members else self._fresh_members()
        wall = 0.0

        def short_of_end(s):
            time = np.asarray(s.time)
            return [b for b in self._running() if time_loop.short_of_end(float(time[b]), t_end)]

        while short_of_end(state):
            t0 = _time.perf_counter()
            new, nbrs, diags = self.run_chunk(state, nbrs, self._ends(state, t_end), overflows, chunk)
            jax.block_until_ready(new)
            wall += _time.perf_counter() - t0
            diags = {k: np.asarray(v) for k, v in diags.items()}
            new = self._check(state, new, diags, stops, len(samples))
            rows.append({k: v[:size] for k, v in diags.items()})
            state = new
            chunk += 1
            running = self._running()
            # the batch's time: its slowest running member's (every member stopped: the samples left are taken)
            t_now = float(np.min(np.asarray(state.time)[running])) if running else math.inf
            taken = len(samples)
            while pending and time_loop.reached(t_now, pending[0]):
                t = pending.pop(0)
                if on_sample is not None:
                    samples.append(on_sample(member_slice(state, size), t))
            if checkpoint is not None and len(samples) > taken:
                checkpoint(state, nbrs, samples, chunk)
            if progress is not None:
                progress(min(t_now / t_end, 1.0))
        diags = {k: np.concatenate([r[k] for r in rows], axis=1) for k in rows[0]} if rows else {}
        steps = int(np.max(np.asarray(state.step)))
        time, step = np.asarray(state.time), np.asarray(state.step)
        status = [{"status": m["status"] or "done", "message": m["message"], "time": float(time[b]),
                   "step": int(step[b]), "samples": m["samples"] if m["status"] else len(samples)}
                  for b, m in enumerate(self.members)]
        return BatchResult(states=member_slice(state, size), diagnostics=diags, steps=steps, wall_s=wall,
                           particles=self.batch.n, overflows=overflows, samples=samples, status=status)


def member_slice(tree, size: int):
    """The first ``size`` members of a batched pytree (drops the device-padding copies)."""
    return jax.tree_util.tree_map(lambda a: a[:size], tree)
