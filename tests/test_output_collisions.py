"""Output-path collisions (hypothesis): no sequence of ``awj`` commands over one folder loses a file a user wrote.

A folder holds files a user wrote at the names the commands write: a run file ``runs/water-on-tc4.h5`` (the
default ``--out`` of ``awj run water-on-tc4``) with its companions (a sidecar that is a symbolic link to a file
outside the folder, the kerf CSVs, figures of random bytes), a second run file without companions, a Monte Carlo
file of ``cutting`` (the default ``--out`` of ``awj montecarlo cutting``) and a minimal one of another scene, a
fit's result, report and figure (``fits/t.*``, the default ``--out`` of the fit), a Monte Carlo figure beside a
Monte Carlo file that does not exist yet, an HDF5 and a JSON file that are
not a fit's, Markdown with both validation markers, with none, with only the first (a README-like file), with them
out of order, a dangling symbolic link, a folder named like a run file and one named like a figure.

A hypothesis strategy draws 1 to 6 commands from templates over those names: ``run`` (``--out`` colliding or new,
``--overwrite``, ``--no-plots``), ``montecarlo`` (``--out`` colliding, ``--no-resume``), ``kerf`` and ``plot``
(``--overwrite``, ``plot --out`` a folder or a file), ``validate CASE --markdown FILE`` and ``fit FIT --out STEM``
(``--overwrite``, ``--no-plots``). Before and after EVERY command every entry of the folder is recorded (files by
SHA-256, symbolic links as links: none is followed) and the property checked:

* a file that existed is byte-identical afterwards unless the command was given the flag that replaces it
  (``--overwrite``; ``--no-resume`` or a resume for a Monte Carlo ``--out``), and even then an HDF5 or JSON output
  of another kind than the command writes (:func:`awj_jax.output_policy.file_kind`) is never replaced; ``awj
  kerf RUN`` may rewrite RUN (its ``/kerf`` group, by design) only if RUN is a run file, which it stays, with its
  snapshots as they were; ``validate --markdown FILE`` changes nothing outside the two markers; a resumed Monte
  Carlo file keeps every finished seed;
* a refused command (exit 2) changes and creates no file; a command creates files only at its own output names
  and leaves no temporary file; nothing outside the folder is created or changed;
* every command ends with exit 0, or exit 2 and one line on stderr (never a traceback).

What is real and what is a stand-in: the command line (:func:`awj_jax.cli.main`), every check before the work,
the output policy, ``awj kerf`` and ``awj plot`` (kerf history, CSVs, matplotlib figures), the kerf analysis and
figures ``awj run`` ends with, the fit loop, report and figures (:func:`awj_jax.fitting.run.run_fit`), the
Monte Carlo file's reading, writing (``montecarlo._read`` / ``_add_seeds`` / ``_store`` / ``_write``), summary
and figures, and ``validate``'s Markdown writer are real. The expensive work is replaced where the commands
look it up, so that an example costs milliseconds instead of a compile: ``awj_jax.simulate.run_scene`` (writes
the snapshots of one real zero-step run of the scene through the real :class:`awj_jax.io.RunWriter`, calling
the command's ``before_commit`` as the real one does), ``awj_jax.montecarlo.monte_carlo`` (stores made-up kerf
samples for the seeds not yet done, through montecarlo's own file functions), ``awj_jax.fitting.run.FitProblem``
(the quadratic stand-in problem of tests/test_cli_fit.py) and ``awj_jax.validation.run_case`` (a passing
CaseResult). Each stand-in first records that the work was reached and checks that no file changed before it
(the checks wrote nothing); drawn at random, it then either stops with a sentinel exception (the work failed:
no file may have changed) or writes its outputs. The run file of the fixture is the scene's initial particles
(built, not stepped) in two snapshots, the second with a small crater, written by the real RunWriter: a real
run file with a solid target, without compiling a time step. The property thus tests exactly the output
policy and the writers, not the physics.

CI runs a bounded profile (the counts are printed with ``pytest -s``); ``-m slow`` runs a longer one.
"""

import contextlib
import hashlib
import io
import os
import shutil
from pathlib import Path
from types import SimpleNamespace

import h5py
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from test_cli_fit import FIT, _StandInProblem

from awj_jax import output_policy as policy
from awj_jax.cli import main
from awj_jax.validation import BEGIN, END, CaseResult

SCENE, MC_SCENE, CASE = "water-on-tc4", "cutting", "water-hammer"
RUN_SET = ["time.t_end=2e-9", "time.snapshots=2"]
RUN_OUT = "runs/water-on-tc4.h5"  # the default --out of `awj run water-on-tc4`
MC_OUT = "runs/cutting_mc.h5"  # the default --out of `awj montecarlo cutting`
FIT_STEM = "fits/t"  # the default --out of the fit (its name is "t")


class Stop(Exception):
    """A stand-in's sentinel: the work was reached and failed before writing anything."""


STATE = {"stop": False, "before": None, "root": None}
COUNTS = {"examples": 0, "commands": 0, "ok": 0, "refused": 0, "stopped": 0, "work_reached": 0,
          "replaced": 0, "created": 0}


# ------------------------------------------------------------------------------------------------ the folder

def _tree(root) -> dict:
    """Every entry under ``root``: files by SHA-256, symbolic links by their target (not followed), folders."""
    out = {}
    for dirpath, dirnames, filenames in os.walk(root, followlinks=False):
        for name in dirnames + filenames:
            p = os.path.join(dirpath, name)
            rel = os.path.relpath(p, root)
            if os.path.islink(p):
                out[rel] = ("link", os.readlink(p))
            elif os.path.isdir(p):
                out[rel] = ("dir",)
            else:
                with open(p, "rb") as fh:
                    out[rel] = ("file", hashlib.sha256(fh.read()).hexdigest())
    return out


def _files(tree) -> dict:
    return {k: v for k, v in tree.items() if v[0] != "dir"}


def _work_reached(what: str) -> None:
    """Called first by every stand-in: nothing in the folder changed before the work started."""
    COUNTS["work_reached"] += 1
    assert _files(_tree(STATE["root"])) == _files(STATE["before"]), f"{what}: files changed before the work"
    if STATE["stop"]:
        raise Stop(what)


def _snapshots():
    """(meta, [(step, time, fields)]) of a zero-step run of SCENE: its initial particles, then the same with the
    target's particles near the top centre inactive (a crater, so that the kerf and its figures are not empty)."""
    from awj_jax.config import load_scene
    from awj_jax.scene import build, initial_particles
    from awj_jax.simulate import run_meta
    from awj_jax.snapshot import snapshot_fields

    scene, _ = load_scene(SCENE, RUN_SET)
    built = build(scene)
    parts, _ = initial_particles(built, built.params)
    snap = snapshot_fields(SimpleNamespace(particles=parts), built.origin)
    dx = scene.discretisation.dx
    solid = next(b for b in scene.blocks if b.role == "solid")
    (x0, _), (x1, y1) = solid.bounds
    x = snap["x"]
    crater = (np.abs(x[:, 0] - 0.5 * (x0 + x1)) < 3 * dx) & (x[:, 1] > y1 - 3 * dx) & ~snap["wall"]
    second = dict(snap, active=snap["active"] & ~crater)
    meta = run_meta(scene, SimpleNamespace(built=built), RUN_SET)
    return meta, [(0, 0.0, snap), (4, scene.time.t_end, second)]


def _stand_ins(monkeypatch, meta, snaps):
    """Replace the work of run, montecarlo, fit and validate where the commands look it up (module docstring)."""
    import awj_jax.fitting.run
    import awj_jax.montecarlo as mc
    import awj_jax.simulate
    import awj_jax.validation
    from awj_jax.io import RunWriter
    from awj_jax.simulate import UNITS

    def run_scene(scene, scene_toml, out, overrides=(), progress=True, overwrite=False, particles=None,
                  resume=False, before_commit=None):
        _work_reached("run")
        assert scene.name == SCENE and list(overrides) == RUN_SET  # the snapshots are this scene's
        with RunWriter(out, scene_toml, meta=meta, units=UNITS, overwrite=overwrite) as writer:
            for step, t, fields in snaps:
                writer.write_snapshot(step, t, fields)
            if before_commit is not None:
                partial = writer.finish()
                try:
                    before_commit(partial)
                finally:
                    writer.commit()
        n = len(snaps[0][2]["x"])
        return SimpleNamespace(state=SimpleNamespace(step=4, time=snaps[-1][1]), steps=4, particles=n,
                               wall_s=0.0, particle_steps_per_s=0.0, reallocations=0, failures=[], n_failed=0)

    def monte_carlo(scene, seeds, out, batch_size=8, resume=True, devices=None, progress=False, target=None,
                    report=print):
        _work_reached("montecarlo")
        seeds, out = [int(s) for s in seeds], Path(out)
        times = mc.sample_times(scene)
        data = mc._read(out, scene, len(times)) if out.exists() and resume else mc._new_data(scene, len(times))
        mc._add_seeds(data, seeds)
        done = {int(s) for s, d in zip(data["seeds"], data["done"]) if d}
        todo = [s for s in seeds if s not in done]
        centres = np.linspace(-4e-4, 4e-4, 9)
        for s in todo:
            depth = 1e-6 * (1 + s % 7)
            samples = [[{"centres": centres, "surface0": 0.0, "profile": -depth * k / len(times) * np.ones(9),
                         **{m: depth * k / len(times) for m in mc.METRICS}}] for k in range(len(times))]
            done_ = {"status": "done", "message": "", "time": float(times[-1]), "step": 0, "samples": len(times)}
            mc._store(data, s, samples, 0, times, done_)
        mc._write(out, data)
        return mc.MonteCarloResult(path=out, seeds=[int(s) for s in data["seeds"]], computed=todo, wall_s=0.0,
                                   particle_steps_per_s=float("nan"))

    def load_problem(spec, base):
        _work_reached("fit")
        return _StandInProblem(spec, base)

    def run_case(name, overrides=()):
        _work_reached("validate")
        return CaseResult.compare(name, "p", 1.0, 1.0, 0.1, particles=1, steps=1, wall_s=0.0)

    monkeypatch.setattr(awj_jax.simulate, "run_scene", run_scene)
    monkeypatch.setattr(mc, "monte_carlo", monte_carlo)
    monkeypatch.setattr(awj_jax.fitting.run, "FitProblem", SimpleNamespace(load=load_problem))
    monkeypatch.setattr(awj_jax.validation, "run_case", run_case)


def _quiet(argv):
    """(exit code, stderr) of ``awj argv``; a Stop of a stand-in gives exit code None."""
    err = io.StringIO()
    try:
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
            rc = main(argv)
    except SystemExit as exc:
        rc = exc.code
    except Stop:
        rc = None
    return rc, err.getvalue()


def _template(root: Path, outside: Path) -> None:
    """The user's files (module docstring); the run and Monte Carlo files are made by the (stand-in) commands."""
    STATE.update(root=root, before={}, stop=False)
    os.chdir(root)
    (root / "fit.toml").write_text(FIT)
    for c in (("run", "runs/plain.h5", False, False), ("run", RUN_OUT, False, False),
              ("montecarlo", None, False, 0)):
        STATE["before"] = _tree(root)
        rc, err = _quiet(_argv(c))
        assert rc == 0, err
    for name in ("kerf.csv", "profiles.csv"):  # the run wrote its kerf CSVs; none beside runs/plain.h5
        (root / f"runs/plain_{name}").unlink()
    rng = np.random.default_rng(0)
    (root / "fits").mkdir()
    for name in ("runs/water-on-tc4_snapshot_material.png", "runs/water-on-tc4_depth.png",
                 "runs/cutting_mc_depth.png", "runs/new_mc_mean_profile.png", "fits/t_loss.png", "fits/other.h5"):
        (root / name).write_bytes(rng.bytes(64))  # hers, at output names
    (outside / "victim.xdmf").write_text("<Xdmf>outside the folder</Xdmf>\n")
    (root / "runs/water-on-tc4.xdmf").unlink()
    (root / "runs/water-on-tc4.xdmf").symlink_to(outside / "victim.xdmf")  # a live link out of the folder
    (root / "runs/dangling.h5").symlink_to(outside / "missing.h5")
    (root / "runs/folder.h5").mkdir()
    (root / "runs/plain_snapshot_pressure.png").mkdir()
    with h5py.File(root / "mc_minimal.h5", "w") as f:  # what file_kind calls a Monte Carlo file (another scene)
        f.attrs["scene_toml"] = "x"
        f.create_dataset("seeds", data=[0])
        f.create_dataset("done", data=[True])
    with h5py.File(root / "fits/t.h5", "w") as f:  # a fit's result (what fitting/report.write_hdf5 writes)
        f.attrs["optimizer"] = "lbfgs"
        f.create_group("history")
        f.create_group("result")
    (root / "fits/t.json").write_text('{"name": "t", "optimizer": "lbfgs", "parameters": {}, "history": {}}\n')
    (root / "fits/other.json").write_text('{"my": "notes"}\n')
    (root / "notes.md").write_text(f"# my notes\nkept\n{BEGIN}\nold table\n{END}\nalso kept\n")
    (root / "plain.md").write_text("# no markers\nmine\n")
    (root / "README.md").write_text(f"# readme\n{BEGIN}\nmine, and no end marker\n")
    (root / "reversed.md").write_text(f"{END}\nmine\n{BEGIN}\n")
    os.chdir(root.parent)


# --------------------------------------------------------------------------------------------- the commands

RUN_OUTS = [None, RUN_OUT, "runs/plain.h5", MC_OUT, "mc_minimal.h5", "fits/t.h5", "fits/other.h5",
            "runs/folder.h5", "runs/dangling.h5", "runs/new.h5", "notes.md"]
MC_OUTS = [None, MC_OUT, "mc_minimal.h5", RUN_OUT, "fits/t.h5", "fits/other.h5", "runs/dangling.h5",
           "runs/new_mc.h5", "notes.md"]
RUN_FILES = [RUN_OUT, "runs/plain.h5", "runs/new.h5", MC_OUT, "notes.md", "runs/folder.h5"]
PLOT_DIRS = [None, "figs", "runs", "fits", "notes.md"]
MARKDOWN = ["notes.md", "plain.md", "README.md", "reversed.md", "docs/table.md", "runs", "runs/dangling.h5"]
FIT_STEMS = [None, FIT_STEM, "fits/other", "runs/water-on-tc4", "notes", "fits/new", "runs/dangling"]

COMMAND = st.one_of(
    st.tuples(st.just("run"), st.sampled_from(RUN_OUTS), st.booleans(), st.booleans()),
    st.tuples(st.just("montecarlo"), st.sampled_from(MC_OUTS), st.booleans(), st.sampled_from([0, 1, 5])),
    st.tuples(st.just("kerf"), st.sampled_from(RUN_FILES), st.booleans()),
    st.tuples(st.just("plot"), st.sampled_from(RUN_FILES), st.booleans(), st.sampled_from(PLOT_DIRS),
              st.sampled_from(["material", "pressure", "material,pressure"])),
    st.tuples(st.just("validate"), st.sampled_from(MARKDOWN)),
    st.tuples(st.just("fit"), st.sampled_from(FIT_STEMS), st.booleans(), st.booleans()),
)
SEQUENCE = st.lists(st.tuples(COMMAND, st.booleans()), min_size=1, max_size=6)  # (command, the work stops)


def _argv(c) -> list[str]:
    kind = c[0]
    if kind == "run":
        _, out, overwrite, plots = c
        return ["run", SCENE, *sum((["--set", s] for s in RUN_SET), []), "--quiet", *(["--out", out] if out else []),
                *(["--overwrite"] if overwrite else []), *([] if plots else ["--no-plots"])]
    if kind == "montecarlo":
        _, out, no_resume, first = c
        return ["montecarlo", MC_SCENE, "--seeds", "2", "--first", str(first), "--quiet",
                *(["--out", out] if out else []), *(["--no-resume"] if no_resume else [])]
    if kind == "kerf":
        return ["kerf", c[1], *(["--overwrite"] if c[2] else [])]
    if kind == "plot":
        _, run, overwrite, out, color = c
        return ["plot", run, "--color", color, *(["--out", out] if out else []),
                *(["--overwrite"] if overwrite else [])]
    if kind == "validate":
        return ["validate", CASE, "--markdown", c[1]]
    _, stem, overwrite, plots = c
    return ["fit", "fit.toml", "--quiet", *(["--out", stem] if stem else []), *(["--overwrite"] if overwrite else []),
            *([] if plots else ["--no-plots"])]


def _outputs(c, old: dict) -> tuple[list[str], dict[str, str | None]]:
    """(every file the command may write, {output that may replace an existing file: the kind it must be (None:
    any)}) for command ``c`` over a folder whose files held ``old`` (path: bytes), paths relative to it."""
    kind = c[0]
    if kind == "run":
        _, out, overwrite, _ = c
        out = Path(out or RUN_OUT)
        names = [str(p) for p in policy.run_outputs(out)]
        may = {n: ("run" if n == str(out) else None) for n in names} if overwrite else {}
        return names, may
    if kind == "montecarlo":
        _, out, no_resume, _ = c
        out = Path(out or MC_OUT)
        figs = [str(out.with_name(f"{out.stem}_{n}.png")) for n in policy.MC_FIGURES]
        resumed = str(out) in old and _kind_of_bytes(old[str(out)], str(out)) == "montecarlo"
        return [str(out), *figs], {str(out): "montecarlo", **({f: None for f in figs} if no_resume or resumed else {})}
    if kind == "kerf":
        run = Path(c[1])
        csvs = [str(p) for p in policy.kerf_outputs(run.with_suffix(""))]
        return csvs, {c[1]: "run", **({p: None for p in csvs} if c[2] else {})}
    if kind == "plot":
        _, run, overwrite, out, _ = c
        folder = Path(out) if out else Path(run).parent
        figs = [str(folder / f"{Path(run).stem}_{n}.png") for n in policy.FIGURES]
        return figs, ({f: None for f in figs} if overwrite else {})
    if kind == "validate":
        return [c[1]], {c[1]: "markdown"}
    _, stem, overwrite, _ = c
    from awj_jax.fitting.report import outputs

    names = {k: str(p) for k, p in outputs(Path(stem or FIT_STEM)).items()}
    kinds = {"hdf5": "fit", "json": "fit-json"}
    return list(names.values()), ({p: kinds.get(k) for k, p in names.items()} if overwrite else {})


def _between_markers(text: str) -> tuple[str, str]:
    head, rest = text.split(BEGIN, 1)
    return head, rest.split(END, 1)[1]


def _check_change(path: str, need: str | None, old: bytes, c) -> None:
    """A changed file that the command may replace: of the kind it writes, and what must be kept is kept."""
    if need is None:
        return
    if need == "markdown":
        text = old.decode("utf-8", "replace")
        assert BEGIN in text and END in text and text.index(BEGIN) < text.index(END), f"{c}: {path} had no markers"
        new = Path(path).read_text(encoding="utf-8")
        assert _between_markers(new) == _between_markers(text), f"{c}: {path} changed outside its markers"
        return
    found = _kind_of_bytes(old, path)
    assert found == need, f"{c}: {path} was {found}, not {need}, and was replaced"
    if need == "run" and c[0] == "kerf":  # its /kerf only: still a run file with the same snapshots
        assert policy.file_kind(path) == "run"
        with h5py.File(io.BytesIO(old), "r") as a, h5py.File(path, "r") as b:
            assert sorted(a["snapshots"]) == sorted(b["snapshots"])
            for k in a["snapshots"]:
                for f in a["snapshots"][k]:
                    assert np.array_equal(a["snapshots"][k][f][()], b["snapshots"][k][f][()])
    if need == "montecarlo" and Path(path).exists() and "--no-resume" not in _argv(c):  # resumed: seeds kept
        with h5py.File(io.BytesIO(old), "r") as a, h5py.File(path, "r") as b:
            if "time" not in a:
                return
            seeds_b = list(b["seeds"][()])
            for i, (s, d) in enumerate(zip(a["seeds"][()], a["done"][()])):
                if d:
                    j = seeds_b.index(s)
                    assert b["done"][j], f"{c}: finished seed {s} of {path} lost"
                    assert np.array_equal(a["metrics/depth"][i], b["metrics/depth"][j], equal_nan=True)


def _kind_of_bytes(data: bytes, path: str) -> str:
    """file_kind of a file's earlier content (written to a scratch file beside the folder)."""
    scratch = Path(STATE["root"]).parent / ("scratch" + Path(path).suffix)
    scratch.write_bytes(data)
    try:
        return policy.file_kind(scratch)
    finally:
        scratch.unlink()


def _step(c, stop: bool, root: Path, outside: Path) -> None:
    argv = _argv(c)
    before = _tree(root)
    old = {k: (root / k).read_bytes() for k, v in before.items() if v[0] == "file"}
    outside_before = _tree(outside)
    STATE.update(before=before, stop=stop)
    reached = COUNTS["work_reached"]
    rc, err = _quiet(argv)
    COUNTS["commands"] += 1
    after = _tree(root)
    assert _tree(outside) == outside_before, f"{argv}: changed something outside the folder"
    assert "Traceback" not in err, err
    if rc is None:
        COUNTS["stopped"] += 1
    elif rc == 0:
        COUNTS["ok"] += 1
    else:
        assert rc == 2, (argv, rc, err)
        lines = [ln for ln in err.strip().splitlines() if not ln.startswith(("usage:", "  "))]
        assert len(lines) == 1 and lines[0].startswith("awj"), (argv, err)
        COUNTS["refused"] += 1
    stray = [k for k in after if k.endswith(".tmp") or ".awj-write-test" in k or k.endswith(".partial")]
    assert not stray, f"{argv}: left {stray}"
    files_before, files_after = _files(before), _files(after)
    changed = [k for k in files_before if files_after.get(k) != files_before[k]]
    created = [k for k in files_after if k not in files_before]
    if rc is None or (rc == 2 and COUNTS["work_reached"] == reached):
        assert not changed and not created, f"{argv} (exit {rc}, {err.strip()}): changed {changed}, created {created}"
        return
    names, may = _outputs(c, old)
    assert set(created) <= set(names), f"{argv}: created {sorted(set(created) - set(names))}"
    for k in changed:
        assert k in may, f"{argv}: changed {k}, which it was not allowed to replace ({err.strip()})"
        if before[k][0] == "file":
            _check_change(k, may[k], old[k], c)
    COUNTS["replaced"] += len(changed) if rc == 0 else 0
    COUNTS["created"] += len(created)


@pytest.fixture(scope="module")
def world(tmp_path_factory):
    """(template folder, the folder outside it, stand-in run data); the template is copied for each example."""
    base = tmp_path_factory.mktemp("collisions")
    meta, snaps = _snapshots()
    mp = pytest.MonkeyPatch()
    _stand_ins(mp, meta, snaps)
    outside = base / "outside"
    outside.mkdir()
    template = base / "template"
    template.mkdir()
    cwd = os.getcwd()
    try:
        _template(template, outside)
    finally:
        os.chdir(cwd)
    yield base, template, outside, mp
    mp.undo()


def _fuzz(world, n):
    base, template, outside, _ = world
    cwd = os.getcwd()

    @settings(max_examples=n, deadline=None, derandomize=True, database=None,
              suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
    @given(SEQUENCE)
    def case(seq):
        root = base / f"ex{COUNTS['examples']}"
        COUNTS["examples"] += 1
        shutil.copytree(template, root, symlinks=True)
        STATE["root"] = root
        os.chdir(root)
        try:
            for c, stop in seq:
                _step(c, stop, root, outside)
        finally:
            os.chdir(cwd)
            shutil.rmtree(root)

    case()
    print("output collision counts:", COUNTS)
    assert not [p for p in base.iterdir() if p.name not in ("template", "outside")]  # nothing beside the folders


def test_no_sequence_of_commands_loses_a_users_file(world):
    _fuzz(world, 40)
    assert COUNTS["refused"] >= 20 and COUNTS["ok"] >= 10 and COUNTS["replaced"] >= 5 and COUNTS["stopped"] >= 5


@pytest.mark.slow
def test_no_sequence_of_commands_loses_a_users_file_long_profile(world):
    _fuzz(world, 400)
