"""A differentiable rollout: ``f(params) -> observables`` for ``jax.grad``, ``jax.jacfwd``, ``jax.jvp``, ``vmap``.

:func:`rollout_fn` turns a scene into a pure function of its traced :class:`~awj_jax.params.Params`. One
forward pass on the host (:func:`plan_rollout`, the ordinary chunked runner) fixes what must be static
under ``jit``: the number of scan steps and the neighbour-list capacities. The function then

1. makes the initial particles from the parameters (:func:`awj_jax.scene.initial_particles`: masses,
   densities, temperatures and velocities follow the table and the initial velocities),
2. rebuilds the neighbour list at the initial positions into buffers of the planned size,
3. steps the leap-frog scheme ``plan.n_steps`` times under the t_end rule of :mod:`awj_jax.time_loop` (a
   step at or after t_end does nothing; the last one ends on t_end exactly), and
4. evaluates the observables (:mod:`awj_jax.observables`) on the final state.

Time steps and neighbour rebuilds are choices of the integrator, not physics: the adaptive dt carries no
gradient (``integrate.stable_dt``) and neighbour indices are integers, so a gradient is that of the
trajectory with the steps and lists the forward pass chose, replayed. ``f(params, dts)`` replays a given
step sequence exactly (``out["dt"]`` of an earlier call): finite differences of that map are what the
gradient is checked against (tests/test_differentiable.py).

Memory. Reverse mode stores what the backward pass needs. ``checkpoint``:

* ``"none"``: the whole trajectory's intermediates (fastest, O(n_steps x intermediates));
* ``"step"``: each step rematerialised, its input carry stored, O(n_steps x (state + neighbour index));
* ``"nested"`` (default): ``levels`` nested scans of lengths L_1 x L_2 x ... >= n_steps, each level
  checkpointed; the outermost level carries the state alone and rebuilds the neighbour list at the start
  of each of its segments, so the int32 neighbour index is stored only inside one segment. Memory grows
  as O(levels n^(1/levels)) states, for about one extra forward pass per level.

Errors never hide in a gradient: a neighbour-list overflow inside the rollout (the planned capacity was
too small for these parameters) or a rollout that does not reach t_end in the planned steps sets
``out["overflow"]`` / ``out["incomplete"]`` and makes every observable NaN; :func:`checked` raises a
:class:`RolloutError` naming the cause on the host.
"""

from __future__ import annotations

import dataclasses
import functools
import math

import jax
import jax.numpy as jnp
import numpy as np

from awj_jax import integrate, time_loop
from awj_jax.errors import SimulationError
from awj_jax.params import Params
from awj_jax.rollout import Runner
from awj_jax.scene import Built, build, initial_particles

CHECKPOINT_MODES = ("none", "step", "nested")


class RolloutError(SimulationError):
    """A differentiated rollout overflowed its neighbour list or did not reach its end time."""


@dataclasses.dataclass(frozen=True)
class RolloutPlan:
    """What the forward pass fixed for a differentiable rollout (all static).

    t_end          end time [s]
    n_steps        scan length: at least the steps the planning run took, with margin
    width          neighbour-list width (neighbours per particle)
    cell_capacity  cell-list capacity (particles per cell)
    planned_steps  steps the planning run took to t_end
    """

    t_end: float
    n_steps: int
    width: int
    cell_capacity: int
    planned_steps: int

    def lengths(self, checkpoint: str, levels: int) -> tuple[int, ...]:
        """Scan lengths of the nested levels (outermost first); their product is >= n_steps."""
        if checkpoint != "nested" or levels <= 1:
            return (self.n_steps,)
        inner = max(1, math.ceil(self.n_steps ** (1.0 / levels)))
        out = [inner] * (levels - 1)
        out.insert(0, max(1, math.ceil(self.n_steps / inner ** (levels - 1))))
        return tuple(out)


def plan_rollout(built: Built, t_end: float, params: Params | None = None, margin: float = 1.2,
                 capacity_margin: float = 1.25, chunk_steps: int = 200) -> RolloutPlan:
    """Run ``built`` to ``t_end`` once with the host runner (at ``params``, default the scene's) and plan.

    margin           scan length = ceil(margin x steps taken), so that parameters that shorten the time step
                     a little still reach t_end
    capacity_margin  neighbour width and cell capacity = ceil(capacity_margin x the largest the run needed)
    """
    if not t_end > 0.0:
        raise ValueError(f"t_end = {t_end} must be > 0")
    params = built.params if params is None else params
    parts, bodies = initial_particles(built, params)
    runner = Runner(built.model, params, chunk_steps=chunk_steps, sort_every=0)
    state, nbrs = runner.initial_state(parts, bodies)
    res = runner.run(state, nbrs, t_end)
    width = max(runner.width, int(res.nbrs.idx.shape[1]), int(nbrs.idx.shape[1]))
    cells = max(runner.cell_capacity, int(res.nbrs.cell_list_capacity or 0), int(nbrs.cell_list_capacity or 0))
    n = int(built.particles.n)
    return RolloutPlan(t_end=float(t_end), n_steps=max(1, math.ceil(margin * res.steps)),
                       width=min(n, math.ceil(capacity_margin * width)),
                       cell_capacity=math.ceil(capacity_margin * cells), planned_steps=int(res.steps))


def _rollout(model, plan: RolloutPlan, observables: dict, checkpoint: str, levels: int, dtype):
    """``run(params, built, template, dts) -> out``: the rollout of one member (module docstring).

    ``built`` (a :class:`~awj_jax.scene.Built`, whose arrays may be traced: a vmapped ensemble passes its
    members') gives the start, ``template`` the neighbour list whose buffers are rebuilt.
    """
    search = model.search
    lengths = plan.lengths(checkpoint, levels)
    total = int(np.prod(lengths))
    t_stop = float(plan.t_end)

    def make_step(params):
        def one(carry, dt_given):
            """One leap-frog step under the t_end rule (:func:`awj_jax.time_loop.step_before_end`: none at or
            after t_end): dt_given, or the adaptive dt clipped to t_end where dt_given <= 0."""
            state, nbrs, overflow = carry
            s, nb, dt = time_loop.step_before_end(functools.partial(integrate.step, model, params), state, nbrs,
                                                  t_stop, dt=dt_given)
            return (s, nb, overflow | nb.did_buffer_overflow), dt

        return one

    def run(params: Params, built: Built, template, dts=None):
        def outer(carry, xs, segment):
            """An outermost segment: the neighbour list is rebuilt from the positions, not carried."""
            state, overflow = carry
            nb = search.rebuild(state.particles.x, template, active=state.particles.active)
            (state, _, overflow), ys = segment((state, nb, overflow | nb.did_buffer_overflow), xs)
            return (state, overflow), ys

        parts, bodies = initial_particles(built, params)
        nb = search.rebuild(parts.x, template, active=parts.active)
        state = integrate.init_state(model, params, parts, nb, bodies)
        xs = jnp.full((total,), -1.0, dtype)  # (not NaN: jax_debug_nans stays usable)
        if dts is not None:
            dts = jnp.asarray(dts, dtype)
            xs = xs.at[: dts.shape[0]].set(dts)
        overflow = nb.did_buffer_overflow
        one = make_step(params)
        if checkpoint == "none":
            (state, _, overflow), dt = jax.lax.scan(one, (state, nb, overflow), xs)
        elif checkpoint == "step" or len(lengths) == 1:
            (state, _, overflow), dt = time_loop.nested_scan(one, (state, nb, overflow), xs, (total,))
        else:
            (state, overflow), dt = time_loop.nested_scan(one, (state, overflow), xs, lengths, outer)
        overflow = overflow.astype(bool)
        incomplete = time_loop.short_of_end(state.time, t_stop)
        bad = overflow | incomplete
        out = {name: jnp.where(bad, jnp.nan, jnp.asarray(obs(built, state))) for name, obs in observables.items()}
        out.update(time=state.time, steps=jnp.sum((dt > 0).astype(jnp.int32)), dt=dt, overflow=overflow,
                   incomplete=incomplete)
        return out

    return run, lengths


def rollout_fn(scene, observables: dict, t_end: float | None = None, plan: RolloutPlan | None = None,
               checkpoint: str = "nested", levels: int = 2, built: Built | None = None):
    """``f(params, dts=None) -> {name: value}``: a scene's rollout as a pure, differentiable function.

    scene        a validated :class:`~awj_jax.config.Scene` (or None with ``built``)
    observables  {name: obs(built, state) -> array} (:mod:`awj_jax.observables`), evaluated at the end
    t_end        end time [s] (default: the scene's time.t_end)
    plan         a :class:`RolloutPlan` (default: :func:`plan_rollout` runs the scene once now)
    checkpoint   'nested' (default), 'step' or 'none' (module docstring); levels: nesting depth

    The returned ``f`` is jit-able, vmap-able over parameter sets (batched leaves), and differentiable
    with ``jax.grad`` / ``jax.jacfwd`` / ``jax.jvp`` in every leaf of Params. Besides the observables
    its output holds ``time`` (reached, s), ``steps`` (taken), ``dt`` (plan.n_steps,) the step sequence
    (0 after t_end), ``overflow`` and ``incomplete`` (bools; when either is true every observable is NaN).
    ``dts``: a step sequence to replay instead of choosing steps (``out["dt"]`` of an earlier call).
    ``f.plan`` and ``f.built`` hold the plan and the built scene.
    """
    if checkpoint not in CHECKPOINT_MODES:
        raise ValueError(f"checkpoint = {checkpoint!r} must be one of {CHECKPOINT_MODES}")
    if built is None:
        built = build(scene)
    if plan is None:
        plan = plan_rollout(built, float(scene.time.t_end) if t_end is None else t_end)
    search = built.model.search
    # the plan's capacities exactly (not raised to what the start needs: a plan too small must overflow)
    x0, a0 = built.particles.x, built.particles.active
    template = search.rebuild(x0, search.allocate(x0, 0, a0), max_occupancy=plan.width,
                              cell_capacity=plan.cell_capacity, active=a0)
    run, lengths = _rollout(built.model, plan, observables, checkpoint, levels, built.particles.x.dtype)

    def f(params: Params, dts=None):
        return run(params, built, template, dts)

    f.plan = plan
    f.built = built
    f.lengths = lengths
    return f


def ensemble_rollout_fn(scene, seeds, observables: dict, t_end: float | None = None,
                        checkpoint: str = "step", levels: int = 2, margin: float = 1.2,
                        plan: RolloutPlan | None = None):
    """``f(params) -> {name: (B, ...)}``: the rollouts of the scene's random grain layouts of ``seeds`` (B,),
    vmapped over the members, as one differentiable function of the shared Params.

    The members are :func:`awj_jax.batch.build_batch`'s (one vmapped layout draw, padded to one particle
    count). ``jax.grad`` of a mean over the members is the mean of the members' gradients (Monte Carlo
    gradients). Each member keeps its own time steps; under ``vmap`` jax-md's rebuild-or-keep choice
    becomes a select, so every member's list is rebuilt every step (correct, slower than the batch runner).
    ``f.members``: the members' Built; ``f.plan``: one plan for all (the largest step count and buffers);
    ``f.member(params, b)``: member b alone, without the vmap (to compare a member's gradient with its share).
    ``plan``: the plan to use (an earlier ``f.plan`` of the same scene, seeds and t_end) instead of planning
    each member now (a host run each).
    """
    from awj_jax.batch import MEMBERS_AXIS, build_batch

    if checkpoint not in CHECKPOINT_MODES:
        raise ValueError(f"checkpoint = {checkpoint!r} must be one of {CHECKPOINT_MODES}")
    batch = build_batch(scene, seeds)
    t_end = float(scene.time.t_end) if t_end is None else float(t_end)
    model, n = batch.model, batch.n
    alone = dataclasses.replace(model, members_axis=None)  # a member run on its own binds no members axis
    members = []
    for b, built in enumerate(batch.built):
        pad = n - built.particles.n
        members.append(dataclasses.replace(
            built, model=alone, particles=jax.tree_util.tree_map(lambda a, b=b: a[b], batch.particles),
            area=np.concatenate([built.area, np.zeros(pad)]), block=np.concatenate([built.block, np.full(pad, -1)])))
    if plan is None:
        plans = [plan_rollout(m, t_end, margin=margin) for m in members]
        plan = RolloutPlan(t_end=t_end, n_steps=max(p.n_steps for p in plans), width=max(p.width for p in plans),
                           cell_capacity=max(p.cell_capacity for p in plans),
                           planned_steps=max(p.planned_steps for p in plans))
    search = model.search
    templates = search.allocate_batch([m.particles.x for m in members], actives=[m.particles.active for m in members],
                                      width=plan.width, cell_capacity=plan.cell_capacity)
    run, lengths = _rollout(model, plan, observables, checkpoint, levels, members[0].particles.x.dtype)
    stacked = {"particles": batch.particles, "bodies": batch.bodies,
               "area": jnp.asarray(np.stack([m.area for m in members]), members[0].particles.x.dtype),
               "block": jnp.asarray(np.stack([m.block for m in members]), jnp.int32),
               "group": None if members[0].group is None else jnp.asarray(np.stack([m.group for m in members]))}
    base = members[0]

    run_alone, _ = _rollout(alone, plan, observables, checkpoint, levels, members[0].particles.x.dtype)

    def one(params, data, template, rollout=run):
        built = dataclasses.replace(base, particles=data["particles"], bodies=data["bodies"], area=data["area"],
                                    block=data["block"], group=data["group"])
        return rollout(params, built, template)

    def f(params: Params):
        return jax.vmap(one, in_axes=(None, 0, 0), axis_name=MEMBERS_AXIS)(params, stacked, templates)

    def member(params: Params, b):
        """Member ``b`` (an index, may be traced) rolled out on its own, without the vmap: one compiled
        program serves every member."""
        pick = functools.partial(jax.tree_util.tree_map, lambda a: a[b])
        return one(params, pick(stacked), pick(templates), rollout=run_alone)

    f.plan = plan
    f.member = member
    f.members = members
    f.lengths = lengths
    f.seeds = tuple(batch.seeds)
    return f


def checked(out: dict) -> dict:
    """``out`` of a rollout function, on the host, after checking it: RolloutError on overflow or a short run."""
    if bool(np.any(np.asarray(out["overflow"]))):
        raise RolloutError("the neighbour list overflowed inside the differentiable rollout (its capacity was "
                           "planned at other parameters); plan again at these parameters (plan_rollout) or "
                           "raise capacity_margin")
    if bool(np.any(np.asarray(out["incomplete"]))):
        raise RolloutError(f"the rollout stopped at t = {np.min(np.asarray(out['time'])):.6g} s, short of its end "
                           "time: these parameters need more steps than planned; plan again or raise margin")
    return out
