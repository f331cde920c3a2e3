"""The ``awj`` command: bad input gets one line and exit code 2, never a traceback (the regression table of the
reliability issue), before JAX loads; output files are checked before anything is compiled."""

import json
import subprocess
import sys

import h5py
import numpy as np
import pytest

from awj_jax.cli import main

WH = "water-hammer"


def _files(tmp_path):
    """Bad files a user may pass: binary, UTF-16, a folder, non-HDF5, truncated HDF5, a Monte Carlo file."""
    (tmp_path / "binary.toml").write_bytes(bytes(range(256)))
    (tmp_path / "utf16.toml").write_text('name = "x"\n', encoding="utf-16")
    (tmp_path / "folder.toml").mkdir()
    (tmp_path / "text.h5").write_text("not hdf5")
    with h5py.File(tmp_path / "full.h5", "w") as f:
        f.create_dataset("a", data=np.arange(100000.0))
    data = (tmp_path / "full.h5").read_bytes()
    (tmp_path / "truncated.h5").write_bytes(data[: len(data) // 3])
    with h5py.File(tmp_path / "mc.h5", "w") as f:
        f.attrs["scene_toml"] = "x"
        f.create_dataset("seeds", data=[0])
        f.create_dataset("done", data=[True])
    for name in ("abs", "dotdot", "empty", "slash"):
        value = {"abs": "/abs/path", "dotdot": "../x", "empty": "", "slash": "a/b"}[name]
        text = (tmp_path / "wh.toml").read_text() if (tmp_path / "wh.toml").exists() else None
        if text is None:
            from awj_jax.config import scene_text

            text = scene_text(WH)
            (tmp_path / "wh.toml").write_text(text)
        (tmp_path / f"name_{name}.toml").write_text(text.replace('name = "water-hammer"', f'name = "{value}"'))
    _policy_files(tmp_path)


def _policy_files(tmp_path):
    """Files of the output-policy rows: a run file (and copies with existing kerf CSVs and figures), a run file
    whose snapshot has no positions, a checkpoint, a truncated checkpoint to resume, Markdown without markers."""
    from awj_jax.config import load_scene, resolved_toml
    from awj_jax.io import RunWriter
    from awj_jax.material_record import scene_record

    wh = load_scene(WH)[0]
    meta = {"dx": 1e-5, **scene_record(wh, [b.material for b in wh.blocks]).attrs()}
    snap = {"x": np.zeros((4, 2)), "mat": np.zeros(4, np.int32), "wall": np.zeros(4, bool),
            "body": np.full(4, -1), "active": np.ones(4, bool), "mass": np.ones(4)}
    for name in ("run", "nox", "csv", "fig"):
        with RunWriter(tmp_path / f"{name}.h5", resolved_toml(wh), meta=meta) as w:
            w.write_snapshot(0, 0.0, snap)
    with h5py.File(tmp_path / "nox.h5", "a") as f:
        for g in f["snapshots"].values():
            del g["x"]
    (tmp_path / "csv_kerf.csv").write_text("kept\n")
    (tmp_path / "fig_snapshot_material.png").write_bytes(b"kept")
    (tmp_path / "mcnew_depth.png").write_bytes(b"kept")  # a figure beside a Monte Carlo file not yet written
    with h5py.File(tmp_path / "ckpt.h5", "w") as f:
        f.attrs["format"] = 2
        f.create_group("state")
    with h5py.File(tmp_path / "trunc.h5.partial", "w") as f:
        f.create_group("meta").attrs["resolved_toml"] = resolved_toml(load_scene(WH)[0])
    (tmp_path / "trunc.h5.ckpt").write_bytes((tmp_path / "truncated.h5").read_bytes())
    (tmp_path / "begin_only.md").write_text("# notes\n<!-- validation:begin -->\nmine\n")
    (tmp_path / "no_markers.md").write_text("# notes\nmine\n")


# (case id, argv with {d} for the test folder, fragment of the one-line error); exit code 2 for all
BAD_INPUTS = [
    ("binary-scene", ["run", "{d}/binary.toml"], "is not UTF-8 text"),
    ("utf16-scene", ["run", "{d}/utf16.toml"], "is not UTF-8 text"),
    ("folder-scene", ["run", "{d}/folder.toml"], "is not a file"),
    ("missing-scene", ["run", "{d}/missing.toml"], "does not exist"),
    ("unknown-scene", ["run", "water-hamer"], "did you mean 'water-hammer'"),
    ("out-proc", ["run", WH, "--out", "/proc/x.h5"], "cannot write in /proc"),
    ("out-folder", ["run", WH, "--out", "{d}"], "must end in .h5"),
    ("out-folder-h5", ["run", WH, "--out", "{d}/folder.toml"], "must end in .h5"),
    ("out-xdmf", ["run", WH, "--out", "{d}/same.xdmf"], "must end in .h5"),
    ("out-existing", ["run", WH, "--out", "{d}/text.h5"], "exist (text.h5); pass --overwrite"),
    ("kerf-text", ["kerf", "{d}/text.h5"], "is not a run file of `awj run`: it is not an HDF5 file"),
    ("kerf-truncated", ["kerf", "{d}/truncated.h5"], "it is an unreadable or truncated HDF5 file"),
    ("kerf-montecarlo", ["kerf", "{d}/mc.h5"], "is not a run file of `awj run`"),
    ("kerf-missing", ["kerf", "{d}/none.h5"], "no such run file"),
    ("plot-text", ["plot", "{d}/text.h5"], "awj plot:"),
    ("mc-out-text", ["montecarlo", "cutting", "--seeds", "2", "--out", "{d}/text.h5"],
     "exists and is not an HDF5 file"),
    ("mc-first", ["montecarlo", "cutting", "--seeds", "2", "--first", "-1", "--out", "{d}/m.h5"],
     "--first -1 is out of range"),
    ("mc-no-random-grains", ["montecarlo", WH, "--seeds", "2", "--out", "{d}/m.h5"], "has no [[grains]] group"),
    ("box-huge", ["run", WH, "--set", "domain.upper=[1.2e-4,1e6]", "--out", "{d}/o.h5"], "GiB is available"),
    ("periodic-too-narrow", ["run", WH, "--set", "discretisation.dx=6e-5", "--out", "{d}/o.h5"],
     "periodic x side"),
    ("dt-6x-cfl", ["run", WH, "--set", "time.dt=1.4e-8", "--out", "{d}/o.h5"], "above the stability limit"),
    ("dt-tiny", ["run", WH, "--set", "time.dt=1e-15", "--out", "{d}/o.h5"], "pass --yes"),
    ("grains-tiny", ["run", "cutting", "--set", "grains[0].size=1e-7", "--out", "{d}/o.h5"], "GiB is available"),
    ("name-abs", ["run", "{d}/name_abs.toml"], "not a safe file name"),
    ("name-dotdot", ["run", "{d}/name_dotdot.toml"], "not a safe file name"),
    ("name-empty", ["run", "{d}/name_empty.toml"], "not a safe file name"),
    ("name-slash", ["run", "{d}/name_slash.toml"], "not a safe file name"),
    ("dx-negative", ["run", WH, "--set", "discretisation.dx=-1"], "discretisation.dx = -1"),
    ("dx-nan", ["run", WH, "--set", "discretisation.dx=nan"], "must be finite"),
    ("t-end-inf", ["run", WH, "--set", "time.t_end=inf"], "must be finite"),
    ("unknown-key", ["run", WH, "--set", "time.tend=1e-7"], "did you mean 't_end'"),
    ("wrong-type", ["run", WH, "--set", "time.snapshots=1.5"], "has wrong type"),
    ("bad-choice", ["run", WH, "--set", "discretisation.kernel=gauss"], "is not allowed"),
    ("malformed-override", ["run", WH, "--set", "time.t_end"], "malformed override"),
    ("index-out-of-range", ["run", WH, "--set", "blocks[5].velocity=[0.0,1.0]"], "out of range"),
    ("seed-without-grains", ["run", WH, "--seed", "3", "--out", "{d}/o.h5"], "a seed changes nothing"),
    ("seed-negative", ["run", "cutting", "--seed", "-1", "--out", "{d}/o.h5"], "seed = -1 is out of range"),
    ("resume-nothing", ["run", "--resume", "{d}/none.h5"], "nothing to resume"),
    ("resume-with-set", ["run", "--resume", "{d}/none.h5", "--set", "time.t_end=1e-7"], "drop SCENE, --set"),
    ("outflow-fraction-zero", ["run", WH, "--set", "numerics.max_outflow_fraction=0"], "out of range"),
    # the output policy and the checks before any work (validate, montecarlo, kerf, plot, run's guards)
    ("validate-unknown-case", ["validate", "water-hamer"], "did you mean 'water-hammer'"),
    ("validate-case-and-all", ["validate", "--all", WH], "give a CASE or --all, not both"),
    ("validate-markdown-folder", ["validate", WH, "--markdown", "{d}"], "is a folder"),
    ("validate-markdown-begin-only", ["validate", WH, "--markdown", "{d}/begin_only.md"],
     "has <!-- validation:begin --> but not <!-- validation:end -->"),
    ("validate-markdown-no-markers", ["validate", "--all", "--markdown", "{d}/no_markers.md"], "it has neither"),
    ("validate-markdown-unwritable", ["validate", WH, "--markdown", "/proc/x.md"], "cannot write in /proc"),
    ("mc-no-resume-run-file", ["montecarlo", "cutting", "--seeds", "2", "--no-resume", "--out", "{d}/run.h5"],
     "is a run file of `awj run`, not a Monte Carlo file of `awj montecarlo`; --no-resume replaces only"),
    ("mc-out-run-file", ["montecarlo", "cutting", "--seeds", "2", "--out", "{d}/run.h5"],
     "not a Monte Carlo file of `awj montecarlo` to resume; choose another --out or move the file away"),
    ("mc-existing-figure", ["montecarlo", "cutting", "--seeds", "2", "--out", "{d}/mcnew.h5"],
     "the Monte Carlo figures: 1 output file(s) exist (mcnew_depth.png); pass --no-resume"),
    ("out-overwrite-montecarlo", ["run", WH, "--out", "{d}/mc.h5", "--overwrite"],
     "is a Monte Carlo file of `awj montecarlo`, not a run file of `awj run`; --overwrite replaces only"),
    ("mc-seeds-huge", ["montecarlo", "cutting", "--seeds", "1000000000", "--out", "{d}/m.h5"],
     "--seeds 1000000000 is out of range: must be <= 1,000,000"),
    ("mc-last-seed", ["montecarlo", "cutting", "--seeds", "2", "--first", "4294967295", "--out", "{d}/m.h5"],
     "the last seed 4294967296 is out of range"),
    ("mc-scene-seed", ["montecarlo", "cutting", "--seeds", "2", "--set", "grains[0].seed=4294967296", "--out",
                       "{d}/m.h5"], "grains[0].seed = 4294967296 is out of range"),
    ("mc-scheduler-zero", ["montecarlo", "cutting", "--seeds", "2", "--scheduler", "local:0", "--out", "{d}/m.h5"],
     "--scheduler local:0: K = '0' is out of range: local:K needs an integer K of worker processes in [1, "),
    ("mc-scheduler-scheme", ["montecarlo", "cutting", "--seeds", "2", "--scheduler", "ssh://h:1", "--out",
                             "{d}/m.h5"], "--scheduler 'ssh://h:1': must be local:K"),
    ("mc-target-ci-range", ["montecarlo", "cutting", "--seeds", "8", "--target-ci", "1.5", "--metric", "depth",
                            "--out", "{d}/m.h5"], "--target-ci 1.5 is out of range: must be in (0, 1)"),
    ("mc-target-ci-no-metric", ["montecarlo", "cutting", "--seeds", "8", "--target-ci", "0.05", "--out", "{d}/m.h5"],
     "--target-ci needs --metric NAME, one of depth, top_width, bottom_width, taper_deg, removed_area"),
    ("mc-target-ci-unknown-metric", ["montecarlo", "cutting", "--seeds", "8", "--target-ci", "0.05", "--metric",
                                     "area", "--out", "{d}/m.h5"], "--metric 'area' is not a Monte Carlo metric"),
    ("mc-target-ci-min-seeds", ["montecarlo", "cutting", "--seeds", "8", "--target-ci", "0.05", "--metric", "depth",
                                "--min-seeds", "9", "--out", "{d}/m.h5"],
     "--min-seeds 9 is out of range: must be in [2, 8]"),
    ("mc-target-ci-at-time", ["montecarlo", "cutting", "--seeds", "8", "--target-ci", "0.05", "--metric", "depth",
                              "--at-time", "1", "--out", "{d}/m.h5"], "--at-time 1.0 is out of range: must be in (0, "),
    ("mc-metric-without-target", ["montecarlo", "cutting", "--seeds", "8", "--metric", "depth", "--out", "{d}/m.h5"],
     "--metric depth applies only with --target-ci REL"),
    ("mc-distributed-removed", ["montecarlo", "cutting", "--seeds", "2", "--distributed", "--out", "{d}/m.h5"],
     "--distributed (jax.distributed over several hosts) was removed"),
    ("kerf-checkpoint", ["kerf", "{d}/ckpt.h5"], "it is a checkpoint of `awj run` (RUN.h5.ckpt)"),
    ("kerf-no-positions", ["kerf", "{d}/nox.h5"], "nox.h5: snapshot 0 has no 'x' (particle positions)"),
    ("kerf-existing-csv", ["kerf", "{d}/csv.h5"], "(csv_kerf.csv); pass --overwrite"),
    ("kerf-tol-nan", ["kerf", "{d}/run.h5", "--tol", "nan"], "--tol nan is out of range"),
    ("plot-checkpoint", ["plot", "{d}/ckpt.h5"], "it is a checkpoint of `awj run`"),
    ("plot-existing-figure", ["plot", "{d}/fig.h5", "--color", "material"],
     "(fig_snapshot_material.png); pass --overwrite"),
    ("guard-dx-denormal", ["run", WH, "--set", "discretisation.dx=5e-324", "--out", "{d}/o.h5"],
     "discretisation.dx = 5e-324 m makes the domain's x side"),
    ("guard-domain-infinite", ["run", WH, "--set", "domain.lower=[-1e308,-1e308]", "--set",
                               "domain.upper=[1e308,1e308]", "--out", "{d}/o.h5"], "is not a finite length"),
    ("guard-block-thinner-than-dx", ["run", "cutting", "--set", "blocks[0].upper=[4e-4,-0.236e-3]", "--out",
                                     "{d}/o.h5"], "blocks[0] (target) is 0.0008 x 4e-06 m and holds no particle"),
    ("guard-dx-coarse", ["run", "cutting", "--set", "discretisation.dx=1.0", "--out", "{d}/o.h5"],
     "holds no particle at discretisation.dx = 1.0 m"),
    ("guard-annulus-no-particle", ["run", "rubber-rings", "--set", "blocks[0].inner_radius=0.0", "--set",
                                   "blocks[0].outer_radius=1e-4", "--out", "{d}/o.h5"],
     "blocks[0] (left-ring) is an annulus of radii 0.0 to 0.0001 m and holds no particle at discretisation.dx"),
    ("guard-grain-huge", ["run", "cutting", "--set", "grains[0].size=1e300", "--out", "{d}/o.h5"],
     "not a finite grain of positive area"),
    ("guard-grain-vanishing", ["run", "cutting", "--set", "grains[0].size=1e-300", "--out", "{d}/o.h5"],
     "not a finite grain of positive area"),
    ("guard-grain-seed", ["run", "cutting", "--set", "grains[0].seed=4294967296", "--out", "{d}/o.h5"],
     "grains[0].seed = 4294967296 is out of range"),
    ("resume-truncated-checkpoint", ["run", "--resume", "{d}/trunc.h5"],
     "trunc.h5.ckpt is not readable (truncated or not HDF5"),
    ("resume-truncated-checkpoint-advice", ["run", "--resume", "{d}/trunc.h5"],
     "); start afresh with `awj run water-hammer --out "),
]
POLICY_ROWS = ("validate-", "mc-", "kerf-", "plot-", "guard-", "resume-")  # all refused before JAX loads
CI_SUBSET = [c for i, c in enumerate(BAD_INPUTS) if i % 2 == 0 or c[0].startswith(("out-", "name-", *POLICY_ROWS))]


def _argv(argv, d):
    return [a.replace("{d}", str(d)) for a in argv]


@pytest.fixture(scope="module")
def bad_files(tmp_path_factory):
    d = tmp_path_factory.mktemp("bad")
    _files(d)
    return d


@pytest.mark.parametrize("case,argv,fragment", CI_SUBSET, ids=[c[0] for c in CI_SUBSET])
def test_bad_input_is_one_line_and_exit_2(case, argv, fragment, bad_files, capsys):
    rc = main(_argv(argv, bad_files))
    err = capsys.readouterr().err
    assert rc == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and fragment in lines[0], lines
    assert "Traceback" not in err


@pytest.mark.slow
@pytest.mark.parametrize("case,argv,fragment", BAD_INPUTS, ids=[c[0] for c in BAD_INPUTS])
def test_bad_input_table_in_a_subprocess(case, argv, fragment, bad_files):
    """The whole table as a user meets it: a fresh process, exit code 2, one line on stderr."""
    p = subprocess.run([sys.executable, "-m", "awj_jax.cli", *_argv(argv, bad_files)], capture_output=True,
                       text=True, timeout=120)
    assert p.returncode == 2 and "Traceback" not in p.stderr, p.stderr
    assert len(p.stderr.strip().splitlines()) == 1 and fragment in p.stderr


def test_a_blow_up_exits_3_with_its_report_and_keeps_the_partial_file(tmp_path, capsys):
    """A forced time step 6x the CFL limit blows the water hammer up: `awj run` stops with a guard's report,
    exit code 3, two lines on stderr (the message and the JSON report), no traceback; the run's partial file
    opens, with the snapshots written before the stop."""
    out = tmp_path / "o.h5"
    rc = main(["run", WH, "--set", "time.dt=1.4e-8", "--force", "--quiet", "--no-plots", "--out", str(out)])
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert rc == 3, err
    assert "Traceback" not in err and len(lines) == 2 and "the run stopped" in lines[0]
    report = json.loads(lines[1].split("report: ", 1)[1])
    assert report["guard"] in ("energy", "outflow") or "nonfinite_particle_ids" in report, report
    partial = out.with_name(out.name + ".partial")
    kept = partial if partial.exists() else out
    with h5py.File(kept, "r") as f:  # opens
        assert len(f["snapshots"]) >= 1


def test_a_checkpoint_of_another_format_is_one_line_and_exit_2(tmp_path, capsys, monkeypatch):
    """A checkpoint written by another version (format 1, before InflowState.blocked_grains): reading it names
    the file and both formats; `awj run --resume` then says so in one line with the fix, exit 2."""
    import awj_jax.simulate
    from awj_jax import checkpoint as ckpt

    path = tmp_path / "old.h5.ckpt"
    with h5py.File(path, "w") as f:
        f.attrs["format"] = 1
    with pytest.raises(ckpt.CheckpointError, match=f"{path}: checkpoint format 1, this version reads {ckpt.FORMAT}"):
        ckpt.read(path)

    from awj_jax.config import load_scene, resolved_toml

    with h5py.File(tmp_path / "old.h5.partial", "w") as f:  # what --resume reads before the checkpoint
        f.create_group("meta").attrs["resolved_toml"] = resolved_toml(load_scene(WH)[0])

    def resume(*args, **kwargs):  # the run's resume reads the checkpoint first
        ckpt.read(path)
    monkeypatch.setattr(awj_jax.simulate, "run_scene", resume)
    rc = main(["run", "--resume", str(tmp_path / "old.h5"), "--quiet"])
    err = capsys.readouterr().err
    assert rc == 2 and "Traceback" not in err and len(err.strip().splitlines()) == 1, err
    assert "cannot resume" in err and str(path) in err and "--overwrite" in err


def test_a_config_error_is_reported_before_jax_loads():
    """Config errors come before `import jax` (the time to the first error: benchmarks/first_error.py)."""
    code = ("import sys; from awj_jax.cli import main; rc = main(['run', 'water-hammer', '--set', "
            "'discretisation.dx=-1']); print(rc, 'jax' in sys.modules)")
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert p.stdout.split() == ["2", "False"], p.stdout + p.stderr
    assert p.stderr.count("\n") == 1 and "discretisation.dx = -1" in p.stderr


def test_a_finished_run_is_not_replaced_without_overwrite(tmp_path, capsys):
    (tmp_path / "r.xdmf").write_text("<Xdmf/>")  # a companion alone blocks the run
    assert main(["run", WH, "--out", str(tmp_path / "r.h5"), "--quiet"]) == 2
    assert "r.xdmf" in capsys.readouterr().err
    assert (tmp_path / "r.xdmf").read_text() == "<Xdmf/>"
