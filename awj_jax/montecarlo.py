"""Monte Carlo over random grain layouts: kerf statistics of many seeds of one scene.

Seeds run in batches (:mod:`awj_jax.batch`: one compiled, vmapped step, sharded over the local
devices). At S + 1 sample times t_k = k t_end / S (S = the scene's ``time.snapshots``, 10 if 0)
each member's kerf is measured as :mod:`awj_jax.kerf_history` does for one run (the profile of the
target connected to the held body; detached pieces count as ejected mass), and written to one HDF5
file:

* ``seeds`` (N,) and ``keys`` (N, 2) (``jax.random.PRNGKey(seed)``; member ``seed`` alone is
  ``awj run SCENE --seed SEED``), ``done`` (N,) bool, ``time`` (S + 1,) [s];
* ``metrics/<name>`` (N, S + 1) for depth, top_width, bottom_width, taper_deg, removed_area,
  wall_roughness, mass_detached, mass_eroded, mass_outflow (SI), ``profiles`` (N, S + 1, C) [m] on
  ``centres``;
* ``status`` (N,) str: "done", the name of the stop that took the seed's member out of its batch
  (:attr:`awj_jax.batch.BatchResult.status`: "nonfinite", "energy", "outflow", "inflow_missing",
  "inflow_missing_grains"), or "" (not run yet); ``status_message`` (N,) str, the stop's report ("" else). A
  stopped seed is finished (``done``: not run again on a resume) but failed: its metrics after the stop are
  NaN (the samples of its frozen state), and it is left out of the summary;
* ``summary/<stat>/<name>`` (S + 1,) over the finished seeds that were not stopped: mean, std (n - 1), and
  the 95 % confidence interval of the mean, mean -+ t_{0.975, n-1} std / sqrt(n) (ci95_low, ci95_high);
  ``summary`` attrs ``excluded`` (how many finished seeds were left out) and ``excluded_seeds`` (JSON
  {seed: status});
* attrs: the resolved scene TOML, t_end, the machine's devices, ``kerf_rule`` (KERF_RULE), and the material
  record (:mod:`awj_jax.material_record`): ``material_names``, ``material_kinds``, ``material_failure``,
  (M,) str, one entry per material row of the scene; after a ``--target-ci`` run ``target_ci`` (JSON: the
  target and its last decision, :func:`awj_jax.ensemble_ci.record`).

A file that already holds some finished seeds of the same scene, measured by the same kerf rule, is
resumed: those seeds are not run again, the batches it planned keep their seeds together (``batches``
(G, B), -1 for none, and ``batch_pad`` (G,)), and a batch stopped part-way goes on from its checkpoint
``<out>.ckpt``. The file is rewritten atomically after each batch. Figures: ``<stem>_mean_profile.png``
(the mean final profile with its min-max and +-1 std envelope) and ``<stem>_depth.png`` (mean depth over
time with its 95 % interval).
"""

from __future__ import annotations

import dataclasses
import functools
import json
import math
import time as _time
from pathlib import Path

import h5py
import jax
import numpy as np

from awj_jax import atomic
from awj_jax import checkpoint as ckpt
from awj_jax.batch import BatchRunner, build_batch, member, seeds_mesh
from awj_jax.config import Scene, resolved_toml, same_scene
from awj_jax.connected import CONNECT_RADIUS_DX
from awj_jax.convergence import t975
from awj_jax.ensemble_ci import METRICS, CiTarget, should_stop
from awj_jax.io import attr_value, read_attr
from awj_jax.kerf_history import snapshot_kerf, target_grid, target_mask
from awj_jax.material_record import scene_record
from awj_jax.scene import material_names
from awj_jax.schema import ConfigError
from awj_jax.snapshot import snapshot_fields

# how the kerf was measured: files measured otherwise (before the connected-target rule: no such attr) are
# not resumed, so that one file never mixes two rules
KERF_RULE = f"connected target, neighbour radius {CONNECT_RADIUS_DX:g} dx"


@dataclasses.dataclass
class MonteCarloResult:
    path: Path
    seeds: list[int]  # every seed in the file
    computed: list[int]  # the seeds this call ran (a --target-ci run that met its target: fewer than planned)
    wall_s: float
    particle_steps_per_s: float


def sample_times(scene: Scene) -> np.ndarray:
    s = scene.time.snapshots or 10
    return scene.time.t_end * np.arange(s + 1) / s


class _KerfSampler:
    """on_sample callback: the kerf of every member at a sample time."""

    def __init__(self, batch):
        self.solid = np.asarray(batch.model.kinds.solid, bool)
        self.origin = batch.origin
        self.dx = float(batch.scene.discretisation.dx)
        self.grid = {}  # member -> (edges, surface0)

    def __call__(self, states, t):
        rows = []
        for b in range(int(states.time.shape[0])):
            snap = snapshot_fields(member(states, b), self.origin)
            if b not in self.grid:
                self.grid[b] = target_grid(snap, target_mask(snap, self.solid), self.dx)
            edges, s0 = self.grid[b]
            kerf, centres, top, (_, detached, eroded, outflow) = snapshot_kerf(snap, self.solid, edges, s0,
                                                                               self.dx, 0.5 * self.dx)
            k = dataclasses.asdict(kerf)
            k.update(mass_detached=detached, mass_eroded=eroded, mass_outflow=outflow, profile=top, centres=centres,
                     surface0=s0)
            rows.append(k)
        return rows


def _keys(seeds) -> np.ndarray:
    return np.asarray([np.asarray(jax.random.key_data(jax.random.PRNGKey(s))) for s in seeds], np.uint32).reshape(-1, 2)


def _new_data(scene: Scene, n_times: int) -> dict:
    """An empty Monte Carlo file's content (see the module docstring), held in memory."""
    return {"attrs": {"scene_toml": resolved_toml(scene), "scene_name": scene.name, "t_end": scene.time.t_end,
                      "devices": ", ".join(str(d) for d in jax.local_devices()), "kerf_rule": KERF_RULE,
                      **scene_record(scene, material_names(scene)).attrs()},
            "seeds": np.zeros(0, np.int64), "keys": np.zeros((0, 2), np.uint32), "done": np.zeros(0, bool),
            "status": np.zeros(0, object), "status_message": np.zeros(0, object),
            "time": np.zeros(n_times), "metrics": {m: np.zeros((0, n_times)) for m in METRICS},
            "batches": np.zeros((0, 1), np.int64), "batch_pad": np.zeros(0, np.int64)}


def _read(path: Path, scene: Scene, n_times: int) -> dict:
    """The content of an existing Monte Carlo file of ``scene`` (ValueError for another scene or time grid)."""
    with h5py.File(path, "r") as f:
        if not same_scene(str(f.attrs.get("scene_toml", "")), scene) or f["time"].shape[0] != n_times:
            raise ConfigError(f"{path} holds a Monte Carlo run of another scene or time grid; use another --out "
                              "or --no-resume")
        if f.attrs.get("kerf_rule") != KERF_RULE:
            rule = f.attrs.get("kerf_rule", "every intact target particle (the rule before the connected target)")
            raise ConfigError(f"{path} was measured by another kerf rule ({rule}; now: {KERF_RULE}); use another "
                              "--out or --no-resume")
        # a file written before the material record gains it, and one written under old scene key names the
        # scene's text of now (config.same_scene: the scene is the same)
        record = scene_record(scene, material_names(scene)).attrs()
        data = {"attrs": {k: read_attr(v) for k, v in f.attrs.items()} | record | {"scene_toml": resolved_toml(scene)},
                "seeds": f["seeds"][()], "keys": f["keys"][()], "done": f["done"][()].astype(bool),
                "time": f["time"][()], "metrics": {m: f[f"metrics/{m}"][()] for m in METRICS}}
        data["status"], data["status_message"] = _status(f, data["done"])
        data["batches"] = f["batches"][()] if "batches" in f else np.zeros((0, 1), np.int64)
        data["batch_pad"] = f["batch_pad"][()] if "batch_pad" in f else np.zeros(0, np.int64)
        if "profiles" in f:
            data["profiles"], data["centres"] = f["profiles"][()], f["centres"][()]
            data["surface0"] = float(f["profiles"].attrs["surface0"])
    return data


def _status(f, done: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(status, status_message) (N,) object arrays of str of an open Monte Carlo file; a file written before
    them: "done" for every finished seed ("" for the others), no message."""
    if "status" in f:
        return (np.asarray(f["status"].asstr()[()], object).reshape(-1),
                np.asarray(f["status_message"].asstr()[()], object).reshape(-1))
    return np.asarray(["done" if d else "" for d in done], object), np.asarray(["" for _ in done], object)


def summarised(mc: dict) -> np.ndarray:
    """(N,) bool of a Monte Carlo file's content (:func:`read_monte_carlo`): the finished seeds that its summary
    holds, those that no stop took out of their batch (status "done")."""
    return np.asarray(mc["done"], bool) & (np.asarray(mc["status"], object) == "done")


def _excluded(data: dict) -> dict[str, str]:
    """{seed: status} of the finished seeds left out of the summary."""
    out = data["done"] & ~summarised(data)
    return {str(int(s)): str(st) for s, st in zip(data["seeds"][out], data["status"][out])}


def _write(path: Path, data: dict) -> None:
    """Write the whole Monte Carlo file atomically (a temporary file renamed onto ``path``)."""
    with atomic.replacing(path) as tmp, h5py.File(tmp, "w") as f:
        f.attrs.update({k: attr_value(k, v) for k, v in data["attrs"].items()})
        f.create_dataset("seeds", data=data["seeds"], maxshape=(None,))
        f.create_dataset("keys", data=data["keys"], maxshape=(None, 2))
        f.create_dataset("done", data=data["done"], maxshape=(None,))
        for name in ("status", "status_message"):
            f.create_dataset(name, data=np.asarray(data[name], object), dtype=h5py.string_dtype(), maxshape=(None,))
        f.create_dataset("time", data=data["time"]).attrs["units"] = "s"
        for m in METRICS:
            f.create_dataset(f"metrics/{m}", data=data["metrics"][m], maxshape=(None, len(data["time"])))
        f.create_dataset("batches", data=data["batches"])
        f["batches"].attrs["doc"] = "the seeds of each batch as run (-1: none), so a resume keeps them together"
        f.create_dataset("batch_pad", data=data["batch_pad"])
        if "profiles" in data:
            f.create_dataset("centres", data=data["centres"]).attrs["units"] = "m"
            f.create_dataset("profiles", data=data["profiles"]).attrs["units"] = "m"
            f["profiles"].attrs["surface0"] = data["surface0"]
        if data["done"].any():
            kept, excluded = summarised(data), _excluded(data)
            summary = f.create_group("summary")
            summary.attrs["excluded"] = len(excluded)
            summary.attrs["excluded_seeds"] = json.dumps(excluded)
            for m in METRICS:  # (every finished seed excluded: n = 0, NaN statistics)
                for stat, v in summarize(data["metrics"][m][kept]).items():
                    summary.create_dataset(f"{stat}/{m}", data=v)


def _add_seeds(data: dict, seeds: list[int]) -> None:
    new = [s for s in seeds if s not in set(int(k) for k in data["seeds"])]
    if not new:
        return
    n_times = len(data["time"])
    data["seeds"] = np.concatenate([data["seeds"], np.asarray(new, np.int64)])
    data["keys"] = np.concatenate([data["keys"], _keys(new)])
    data["done"] = np.concatenate([data["done"], np.zeros(len(new), bool)])
    for name in ("status", "status_message"):
        data[name] = np.concatenate([data[name], np.asarray(["" for _ in new], object)])
    for m in METRICS:
        data["metrics"][m] = np.concatenate([data["metrics"][m], np.full((len(new), n_times), np.nan)])
    if "profiles" in data:
        c = data["profiles"].shape[2]
        data["profiles"] = np.concatenate([data["profiles"], np.full((len(new), n_times, c), np.nan)])


def _plan(data: dict, seeds: list[int], batch_size: int) -> list[tuple[list[int], int]]:
    """[(group of seeds, pad_to)] still to run: the stored batches not yet done, as they were composed (a seed's
    result depends on its batch: the padding and the neighbour capacity are the batch's), then new batches
    of the requested seeds that no batch holds."""
    done = {int(s) for s, d in zip(data["seeds"], data["done"]) if d}
    wanted = set(seeds)
    groups, planned = [], set()
    for row, pad in zip(data["batches"], data["batch_pad"]):
        g = [int(s) for s in row if s >= 0]
        planned |= set(g)
        if any(s not in done for s in g) and wanted & set(g):
            groups.append((g, int(pad)))
    todo = [s for s in seeds if s not in done and s not in planned]
    pad = batch_size if len(todo) > batch_size else 0
    fresh = [(todo[k:k + batch_size], pad) for k in range(0, len(todo), batch_size)]
    if fresh:
        width = max(data["batches"].shape[1], batch_size)
        old = np.pad(data["batches"], ((0, 0), (0, width - data["batches"].shape[1])), constant_values=-1)
        rows = np.full((len(fresh), width), -1, np.int64)
        for i, (g, _) in enumerate(fresh):
            rows[i, :len(g)] = g
        data["batches"] = np.concatenate([old, rows])
        data["batch_pad"] = np.concatenate([data["batch_pad"], np.full(len(fresh), pad, np.int64)])
    return groups + fresh


def _store(data: dict, seed: int, samples: list[list[dict]], b: int, times, status: dict) -> None:
    """Member b's samples as seed ``seed``'s metrics and profiles, with its ``status`` (BatchResult.status):
    the samples of a stopped member taken after its stop (its frozen state) are stored as NaN."""
    i = int(np.nonzero(data["seeds"] == seed)[0][0])
    if "profiles" not in data:
        c = len(samples[0][b]["centres"])
        data["centres"] = np.asarray(samples[0][b]["centres"])
        data["profiles"] = np.full((len(data["seeds"]), len(times), c), np.nan)
        data["surface0"] = float(samples[0][b]["surface0"])
    for m in METRICS:
        data["metrics"][m][i] = [s[b][m] for s in samples]
    data["profiles"][i] = np.stack([s[b]["profile"] for s in samples])
    if status["status"] != "done":
        for m in METRICS:
            data["metrics"][m][i, status["samples"]:] = np.nan
        data["profiles"][i, status["samples"]:] = np.nan
    data["time"][:] = times
    data["done"][i] = True
    data["status"][i], data["status_message"][i] = status["status"], status["message"]


def store_failure(data: dict, seed: int, times, status: str, message: str) -> None:
    """Seed ``seed`` as finished but failed without samples (its task raised, or its worker was lost too
    often: :mod:`awj_jax.montecarlo_dask`): ``status`` and ``message`` recorded, its metrics left NaN, left out
    of the summary and not run again on a resume."""
    i = int(np.nonzero(data["seeds"] == seed)[0][0])
    data["time"][:] = times
    data["done"][i] = True
    data["status"][i], data["status_message"][i] = status, message


def _save_batch(path: Path, group, pad, runner, sampler, state, nbrs, samples, chunk) -> None:
    """Checkpoint of the batch running: ``<out>.ckpt``, replaced atomically."""
    arrays = ckpt.arrays("state", state) | ckpt.arrays("nbrs", nbrs)
    for k, rows in enumerate(samples):
        for b, row in enumerate(rows):
            arrays |= {f"samples/{k:04d}/{b:04d}/{key}": np.asarray(v) for key, v in row.items()}
    for b, (edges, s0) in sampler.grid.items():
        arrays |= {f"grid/{b:04d}/edges": np.asarray(edges), f"grid/{b:04d}/s0": np.asarray(s0)}
    attrs = {"format": ckpt.FORMAT, "group": json.dumps(group), "pad_to": pad,
             "loop": json.dumps({"chunk": chunk, "samples": len(samples), "members": runner.members}),
             "width": runner.width, "cell_capacity": runner.cell_capacity,
             "reallocations": runner.reallocations} | ckpt.neighbour_attrs(nbrs)
    with atomic.replacing(path) as tmp, h5py.File(tmp, "w") as f:
        f.attrs.update(attrs)
        for name, a in arrays.items():
            f.create_dataset(name, data=a)


def _load_batch(path: Path, group, pad, runner, sampler) -> dict | None:
    """The resume dict of :meth:`BatchRunner.run` from the checkpoint of ``group``, or None (no checkpoint of it)."""
    if not path.exists():
        return None
    data, attrs = ckpt.read(path)
    if json.loads(attrs["group"]) != list(group) or int(attrs["pad_to"]) != pad:
        return None
    state0, nbrs0 = runner.initial_state()
    cap = attrs["nbrs_cell_capacity"]
    state = ckpt.restore("state", data, state0, path)
    nbrs = ckpt.restore("nbrs", data, ckpt.neighbour_template(nbrs0, attrs["nbrs_width"], None if cap < 0 else cap),
                        path)
    runner.width, runner.cell_capacity = int(attrs["width"]), int(attrs["cell_capacity"])
    runner.reallocations = int(attrs["reallocations"])
    samples = []
    for k in range(attrs["loop"]["samples"]):
        rows = []
        for b in range(len(group)):
            pre = f"samples/{k:04d}/{b:04d}/"
            row = {key[len(pre):]: v for key, v in data.items() if key.startswith(pre)}
            rows.append({key: (v if np.ndim(v) else float(v)) for key, v in row.items()})
        samples.append(rows)
    for b in range(len(group)):
        if f"grid/{b:04d}/edges" in data:
            sampler.grid[b] = (data[f"grid/{b:04d}/edges"], float(data[f"grid/{b:04d}/s0"]))
    return {"state": state, "nbrs": nbrs, "samples": samples, "chunk": attrs["loop"]["chunk"],
            "members": attrs["loop"].get("members")}


def summarize(values: np.ndarray) -> dict[str, np.ndarray]:
    """mean, std (n-1), ci95_low, ci95_high over axis 0 of values (n, ...) (NaN entries left out)."""
    import warnings

    n = np.sum(np.isfinite(values), axis=0)
    with warnings.catch_warnings():  # an all-NaN column (e.g. wall roughness of a shallow dent) stays NaN
        warnings.simplefilter("ignore", RuntimeWarning)
        mean = np.nanmean(values, axis=0)
        std = np.nanstd(values, axis=0, ddof=1) if values.shape[0] > 1 else np.zeros_like(mean)
    half = np.where(n > 1, t975(np.maximum(n - 1, 1)) * std / np.sqrt(np.maximum(n, 1)), np.nan)
    return {"mean": mean, "std": std, "ci95_low": mean - half, "ci95_high": mean + half, "n": n.astype(np.int64)}


def _advance_bar(bar, done: int, size: int, fraction: float) -> None:
    """Show ``done`` finished seeds plus ``fraction`` of the current batch of ``size``."""
    bar.n = done + fraction * size
    bar.refresh()


@dataclasses.dataclass
class GroupResult:
    """What one planned group of seeds gives: ``samples`` (per sample time, per member, the kerf row of
    :class:`_KerfSampler`), ``status`` (per member, :attr:`awj_jax.batch.BatchResult.status`), the wall time
    of its run [s] and its particle-steps (particles x steps, summed over the batch)."""

    samples: list
    status: list
    wall_s: float
    particle_steps: float


def run_group(scene: Scene, group, pad: int, mesh=None, batch=None, checkpoint_path=None, resume: bool = False,
              progress=None) -> GroupResult:
    """Run one planned group of seeds (``pad``: its ``pad_to``) of ``scene`` to t_end, sampling its kerf.

    A group's result depends only on the scene, its seeds and its pad (and the devices it is sharded over),
    so it may run anywhere: in this process (:func:`monte_carlo`) or in a worker
    (:mod:`awj_jax.montecarlo_dask`). With ``checkpoint_path`` the batch is checkpointed there at each sample
    time, and with ``resume`` it goes on from a checkpoint of the same group found there; ``batch``: the
    group's :func:`~awj_jax.batch.build_batch`, when already built."""
    batch = build_batch(scene, group) if batch is None else batch
    runner = BatchRunner(batch, mesh=mesh, pad_to=pad)
    sampler = _KerfSampler(batch)
    resumed = save = None
    if checkpoint_path is not None:
        resumed = _load_batch(checkpoint_path, group, pad, runner, sampler) if resume else None
        save = functools.partial(_save_batch, checkpoint_path, group, pad, runner, sampler)
    t0 = _time.perf_counter()
    res = runner.run(scene.time.t_end, sample_times=sample_times(scene), on_sample=sampler, progress=progress,
                     checkpoint=save, resume=resumed)
    wall = _time.perf_counter() - t0
    return GroupResult(samples=res.samples, status=res.status, wall_s=wall,
                       particle_steps=res.particle_steps_per_s * res.wall_s)


def progress_bar(total: int):
    """The Monte Carlo's tqdm bar over ``total`` seeds (fractional: a batch may advance it chunk by chunk)."""
    from tqdm.auto import tqdm

    return tqdm(total=total, unit="seed", desc="monte carlo",
                bar_format="{desc}: {percentage:3.0f}%|{bar}| {n:.1f}/{total} seeds [{elapsed}<{remaining}]")


def prepare(scene: Scene, seeds, out, batch_size: int, resume: bool) -> tuple[dict, list, Path]:
    """(the file's content in memory, the plan [(group, pad)] still to run, the batch checkpoint's path) of a
    Monte Carlo run of ``seeds`` into ``out``: the file read when resumed (else new, the checkpoint removed),
    the seeds added, stale temporary files of a killed writer removed, and the groups planned (:func:`_plan`)."""
    seeds = [int(s) for s in seeds]
    if len(set(seeds)) != len(seeds):
        raise ValueError("seeds must be distinct")
    if batch_size < 1:
        raise ValueError(f"batch = {batch_size} is out of range: must be >= 1")
    out = Path(out)
    ckpt_path = out.with_name(out.name + ".ckpt")
    n_times = len(sample_times(scene))
    data = _read(out, scene, n_times) if out.exists() and resume else _new_data(scene, n_times)
    if not resume:
        ckpt_path.unlink(missing_ok=True)
    if jax.process_count() == 1:  # (several hosts may share the folder: their pids are not ours to probe)
        for p in (out, ckpt_path):
            atomic.remove_stale_temps(p)  # left by a process killed while writing
    _add_seeds(data, seeds)
    return data, _plan(data, seeds, batch_size), ckpt_path


def monte_carlo(scene: Scene, seeds, out, batch_size: int = 8, resume: bool = True, devices=None,
                progress: bool = False, target: CiTarget | None = None, report=print) -> MonteCarloResult:
    """Run ``seeds`` of ``scene`` in batches of ``batch_size``, storing kerf statistics in ``out`` (HDF5).

    The file is rewritten atomically after every batch; the batch running is checkpointed at each sample
    time to ``<out>.ckpt``. With ``resume``, seeds already done are not run again, the batches planned in
    the file keep their composition (so a resumed seed is bitwise the seed of an uninterrupted run), and a
    batch that was stopped goes on from its checkpoint. With a ``target`` (:mod:`awj_jax.ensemble_ci`) the
    batches stop, in seed order, once its interval is narrow enough (checked before the first batch and after
    each, :func:`~awj_jax.ensemble_ci.should_stop`, its line handed to ``report``); the file records it.
    """
    times = sample_times(scene)
    mesh = seeds_mesh(devices) if (devices or len(jax.local_devices()) > 1) else None
    data, plan, ckpt_path = prepare(scene, seeds, out, batch_size, resume)
    out = Path(out)
    todo = [s for g, _ in plan for s in g]
    bar = None
    wall, psteps, k = 0.0, 0.0, 0
    met = should_stop(data, target, report)  # (a resume may have met it already)
    for i, (group, pad) in enumerate(plan):
        if met:
            break
        batch = build_batch(scene, group)
        if i == 0:
            _write(out, data)  # the plan, once the first batch has built (a bad scene leaves no file)
            bar = progress_bar(len(todo)) if progress else None
        tick = None if bar is None else functools.partial(_advance_bar, bar, k, len(group))
        res = run_group(scene, group, pad, mesh=mesh, batch=batch, checkpoint_path=ckpt_path, resume=resume,
                        progress=tick)
        wall += res.wall_s
        psteps += res.particle_steps
        for b, seed in enumerate(group):
            _store(data, seed, res.samples, b, times, res.status[b])
        met = should_stop(data, target, report)
        _write(out, data)
        ckpt_path.unlink(missing_ok=True)
        k += len(group)
        if bar is not None:
            _advance_bar(bar, k - len(group), len(group), 1.0)
    if bar is not None:
        bar.close()
    if (not k and target is not None) or (not plan and not out.exists()):
        _write(out, data)  # (nothing ran: the target's decision recorded all the same)
    return MonteCarloResult(path=out, seeds=[int(s) for s in data["seeds"]], computed=todo[:k], wall_s=wall,
                            particle_steps_per_s=psteps / wall if wall > 0 else math.nan)


def read_monte_carlo(path) -> dict:
    """The file of :func:`monte_carlo` as a dict of arrays (summary: stat -> metric -> (S + 1,)); a file
    written before a metric existed (mass_detached) lacks it. status, status_message (N,) str (a file written
    before them: "done" for each finished seed) and excluded {seed: status} (the finished seeds the summary
    leaves out)."""
    with h5py.File(path, "r") as f:
        out = {k: f[k][()] for k in ("seeds", "keys", "done", "time") if k in f}
        out["status"], out["status_message"] = _status(f, out["done"].astype(bool))
        out["excluded"] = ({int(k): v for k, v in json.loads(f["summary"].attrs["excluded_seeds"]).items()}
                           if "summary" in f and "excluded_seeds" in f["summary"].attrs else {})
        out["metrics"] = {m: f[f"metrics/{m}"][()] for m in METRICS if f"metrics/{m}" in f}
        if "profiles" in f:
            out["profiles"], out["centres"] = f["profiles"][()], f["centres"][()]
            out["surface0"] = float(f["profiles"].attrs["surface0"])
        out["summary"] = {s: {m: g[m][()] for m in g} for s, g in f["summary"].items()} if "summary" in f else {}
        out["target_ci"] = json.loads(f.attrs["target_ci"]) if "target_ci" in f.attrs else None  # ensemble_ci.record
        out["attrs"] = dict(f.attrs)
    return out


def plot_monte_carlo(path, out_dir=None) -> list[Path]:
    """``<stem>_mean_profile.png`` and ``<stem>_depth.png`` of a Monte Carlo file; returns the paths
    (:func:`awj_jax.plots.montecarlo.plot_monte_carlo`)."""
    from awj_jax.plots import montecarlo as figures

    return figures.plot_monte_carlo(path, out_dir)
