"""One simulation from a scene: build, initialise, run, write.

``prepare`` gives the pieces (for validation cases that adjust the initial
particles), ``run_scene`` is what ``awj run`` does.
"""

from __future__ import annotations

import dataclasses
import platform
from pathlib import Path

import jax

from awj_jax import __version__
from awj_jax.config import Scene, resolved_toml
from awj_jax.io import RunWriter, checkpoint_path
from awj_jax.material_record import scene_record
from awj_jax.rollout import Runner, RunResult, RunStops
from awj_jax.scene import Built, build, material_names
from awj_jax.schema import ConfigError

UNITS = {"x": "m", "v": "m/s", "rho": "kg/m^3", "e": "J/kg", "p": "Pa", "c": "m/s",
         "mass": "kg/m", "time": "s", "dt": "s", "kinetic": "J/m", "internal": "J/m",
         "px": "kg/s", "py": "kg/s", "p_max": "Pa", "stress": "Pa", "von_mises": "Pa", "eps_p": "1",
         "eps_dot_p": "1/s", "T": "K", "damage": "1", "eps_p_max": "1", "mass_eroded": "kg/m", "mass_outflow": "kg/m",
         "outflow_kinetic": "J/m", "outflow_internal": "J/m", "outflow_px": "kg/s", "outflow_py": "kg/s",
         "clamp_fx": "N/m", "clamp_fy": "N/m", "contact": "J/m", "inflow_mass": "kg/m", "inflow_px": "kg/s",
         "inflow_py": "kg/s", "inflow_kinetic": "J/m", "inflow_internal": "J/m", "inflow_grains": "1",
         "inflow_grain_mass": "kg/m", "inflow_rows": "1", "inflow_missing": "1", "inflow_missing_grains": "1",
         "inflow_blocked_grains": "1",
         "inlet_fx": "N/m", "inlet_fy": "N/m", "inlet_impulse_x": "N s/m", "inlet_impulse_y": "N s/m",
         "inlet_work": "J/m"}


@dataclasses.dataclass
class Prepared:
    scene: Scene
    built: Built
    runner: Runner

    def start(self, particles=None, bodies=None):
        """(SimState, nbrs) at t = 0, from the scene's particles and bodies or ``particles``/``bodies``."""
        parts = self.built.particles if particles is None else particles
        bodies = self.built.bodies if bodies is None else bodies
        return self.runner.initial_state(parts, bodies)

    def run(self, state, nbrs, writer=None, progress=False, resume=None) -> RunResult:
        t, n = self.scene.time, self.scene.numerics
        return self.runner.run(state, nbrs, t.t_end, max_steps=t.max_steps, writer=writer,
                               snapshots=t.snapshots if writer is not None else 0,
                               origin=self.built.origin, progress=progress, checkpoint_every=t.checkpoint_chunks,
                               resume=resume, stops=RunStops.from_numerics(n))


def prepare(scene: Scene) -> Prepared:
    built = build(scene)
    runner = Runner(built.model, built.params, chunk_steps=scene.time.chunk_steps,
                    sort_every=scene.numerics.sort_every_chunks)
    return Prepared(scene=scene, built=built, runner=runner)


def run_meta(scene: Scene, prepared: Prepared, overrides=()) -> dict:
    """The /meta attrs of a run file: versions, machine, scene name, precision, particles, the
    material rows ('materials', comma-separated) and their record (:mod:`awj_jax.material_record`:
    material_names, material_kinds, material_failure), the overrides and the resolved scene TOML (which
    holds dx, the file's one copy of it: :meth:`awj_jax.io.RunData.spacing` reads it)."""
    names = material_names(scene)
    return {
        "awj_jax_version": __version__,
        "jax_version": jax.__version__,
        "backend": jax.default_backend(),
        "machine": platform.platform(),
        "scene_name": scene.name,
        "precision": scene.discretisation.precision,
        "particles": int(prepared.built.particles.n),
        "materials": ",".join(names),
        **scene_record(scene, names).attrs(),
        "overrides": "\n".join(overrides),
        "resolved_toml": resolved_toml(scene),
    }


def run_scene(scene: Scene, scene_toml: str, out: str | Path | None, overrides=(), progress=True,
              overwrite=False, particles=None, resume: bool = False, before_commit=None) -> RunResult:
    """Run ``scene`` to its end time, writing HDF5 (+XDMF) to ``out`` if given.

    ``particles``: initial Particles to use instead of the scene's (a custom initial condition).
    ``resume``: go on from the checkpoint of a run of ``out`` that stopped early (``<out>.partial`` and
    ``<out>.ckpt``, :class:`~awj_jax.io.RunWriter`); the result is bitwise that of an uninterrupted run.
    ``before_commit(partial_path)``: called with the finished run file before it is renamed onto ``out``
    (e.g. to add the kerf history to it).
    """
    if scene.numerics.solid_formulation == "total-lagrangian":
        raise ConfigError("numerics.solid_formulation = 'total-lagrangian': awj run drives the updated-Lagrangian "
                          "solver only; the total-Lagrangian solid runs through awj_jax.total_lagrangian "
                          "(from_scene, run) and `awj validate`; for awj run pass "
                          "--set numerics.solid_formulation=updated-lagrangian")
    prepared = prepare(scene)
    if out is None:
        state, nbrs = prepared.start(particles)
        return prepared.run(state, nbrs, progress=progress)
    loop = None
    if resume:
        parts = prepared.built.particles if particles is None else particles
        state, nbrs, loop, attrs = prepared.runner.restore(checkpoint_path(out), parts, prepared.built.bodies)
        writer = RunWriter.resume(out, diag_rows=attrs["diag_rows"], last_step=attrs["step"], units=UNITS)
    else:
        state, nbrs = prepared.start(particles)
        writer = RunWriter(out, scene_toml, meta=run_meta(scene, prepared, overrides), units=UNITS,
                           overwrite=overwrite)
    with writer:
        result = prepared.run(state, nbrs, writer=writer, progress=progress, resume=loop)
        if before_commit is not None:
            partial = writer.finish()
            try:
                before_commit(partial)
            finally:
                writer.commit()
    return result
