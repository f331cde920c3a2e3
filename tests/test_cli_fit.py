"""``awj fit`` on the command line: bad input gets one line and exit code 2 and keeps the user's files, before JAX
loads; a second fit into the same files is refused unless --overwrite; SIGTERM and SIGINT end a fit with the
result so far."""

import json
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest
from helpers import NoEnsemble
from test_cli import WH, _argv

from awj_jax.cli import main


def test_fit_lists_the_builtin_fits(capsys):
    assert main(["fit", "--list"]) == 0
    assert "copper-ofhc-taylor" in capsys.readouterr().out


@pytest.mark.parametrize("args, msg", [
    (["fit", "no-such-fit"], "unknown fit 'no-such-fit'"),
    (["fit", "copper-ofhc-taylor", "--set", "iterations=0"], "iterations = 0"),
    (["fit", "copper-ofhc-taylor", "--set", "parameters[0].path=\"materials.ti6al4v.jc_a\""], "not in this scene"),
])
def test_fit_bad_input_is_one_line(args, msg, capsys):
    assert main(args) == 2
    err = capsys.readouterr().err.strip()
    assert msg in err and "\n" not in err and "Traceback" not in err


def test_console_script_is_the_cli_and_lists_every_validation_case():
    """pyproject's `awj` script is cli:main; `awj validate --list` names every case; an unknown command is a
    usage error (exit 2), not a traceback."""
    import importlib
    import tomllib

    from awj_jax.validation import list_cases

    root = Path(__file__).resolve().parents[1]
    scripts = tomllib.loads((root / "pyproject.toml").read_text())["project"]["scripts"]
    assert scripts == {"awj": "awj_jax.cli:main"}
    module, attr = scripts["awj"].split(":")
    assert callable(getattr(importlib.import_module(module), attr))
    out = subprocess.run([sys.executable, "-m", "awj_jax.cli", "validate", "--list"], capture_output=True,
                         text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    listed = out.stdout.split()
    assert all(name in listed for name in list_cases())
    bad = subprocess.run([sys.executable, "-m", "awj_jax.cli", "no-such-command"], capture_output=True, text=True,
                         timeout=300)
    assert bad.returncode == 2 and "usage" in bad.stderr.lower() and "Traceback" not in bad.stderr


# ------------------------------------------------------------------ awj fit: refused before JAX, outputs kept
# (the fit part of the reliability issue: output guard, names, ranges, positions, messages, numbers). Every row
# is refused before JAX loads, so none compiles a rollout.

FIT = """name = "t"
scene = "taylor-bar-cu-146"
set = ["discretisation.dx=6.35e-4"]
iterations = 2

[[parameters]]
path = "materials.copper-ofhc.jc_a"
lower = 2e7
upper = 4e8

[[experiments]]
name = "146"
[[experiments.data]]
observable = "bar_length"
value = 18.69
units = "mm"
sigma = 0.1
"""
HUGE = "1" + "0" * 400  # an integer too large for a float
BAR_RADIUS = '[[experiments.data]]\nobservable = "bar_radius"\ncsv = "{csv}"\nunits = "mm"\nsigma = 0.3\n'


def _fit_files(d):
    """The fit files of FIT_BAD_INPUTS in ``d``, and the files a user had there before (kept byte-identical)."""
    from awj_jax.config import scene_text

    (d / "fit.toml").write_text(FIT)
    for name, value in {"dotdot": "../escaped/fit", "abs": "/abs/fit", "empty": ""}.items():
        (d / f"fit_name_{name}.toml").write_text(FIT.replace('name = "t"', f'name = "{value}"'))
    (d / "fit_below_anvil.toml").write_text(FIT.replace('observable = "bar_length"', 'observable = "bar_diameter_at"'
                                                        '\nat = -1.0'))
    (d / "comments.csv").write_text("# a profile\n# two comment lines\nz [mm],r [mm]\n0,5\n1,4\nx,3\n")
    (d / "above_bar.csv").write_text("z [mm],r [mm]\n0,5\n10,4\n30,3\n")
    for csv in ("comments", "above_bar"):
        (d / f"fit_{csv}.toml").write_text(FIT + BAR_RADIUS.format(csv=f"{csv}.csv"))
    (d / "fit_bom.toml").write_bytes(b"\xef\xbb\xbf" + FIT.encode())
    (d / "scene_bom.toml").write_bytes(b"\xef\xbb\xbf" + scene_text(WH).encode())
    (d / "scene_huge.toml").write_text(scene_text(WH).replace("[time]\n", f"[time]\nt_end = {HUGE}\n", 1)
                                       .replace("t_end = ", "# t_end = ", 2).replace(f"# t_end = {HUGE}",
                                                                                    f"t_end = {HUGE}"))
    (d / "fitdir").mkdir()
    (d / "notes.json").write_text('{"my": "notes"}\n')
    (d / "prev.h5").write_text("an earlier result")
    (d / "killed_history.partial.json").write_text('{"history": {}}\n')
    (d / "other.h5").write_text("not a fit")
    (d / "other.json").write_text('{"name": "t", "optimizer": "adam", "parameters": {}, "history": {}}')


# (case id, argv with {d}, fragment of the one-line error, a file of the user's that must stay byte-identical)
FIT_BAD_INPUTS = [
    ("fit-out-existing-json", ["fit", "{d}/fit.toml", "--out", "{d}/notes"], "exist (notes.json); pass --overwrite",
     "notes.json"),
    ("fit-out-second-fit", ["fit", "{d}/fit.toml", "--out", "{d}/prev"], "exist (prev.h5); pass --overwrite",
     "prev.h5"),
    ("fit-out-partial-history", ["fit", "{d}/fit.toml", "--out", "{d}/killed"],
     "killed_history.partial.json", "killed_history.partial.json"),
    ("fit-out-overwrite-other-json", ["fit", "{d}/fit.toml", "--out", "{d}/notes", "--overwrite"],
     "is not an HDF5 file, not a fit report", "notes.json"),
    ("fit-out-overwrite-other-h5", ["fit", "{d}/fit.toml", "--out", "{d}/other", "--overwrite"],
     "not a fit result of `awj fit`", "other.h5"),
    ("fit-out-proc", ["fit", "{d}/fit.toml", "--out", "/proc/x"], "cannot write in /proc", None),
    ("fit-name-dotdot", ["fit", "{d}/fit_name_dotdot.toml", "--out", "{d}/o"], "'../escaped/fit' is not a safe file",
     None),
    ("fit-name-abs", ["fit", "{d}/fit_name_abs.toml", "--out", "{d}/o"], "'/abs/fit' is not a safe file name", None),
    ("fit-name-empty", ["fit", "{d}/fit_name_empty.toml", "--out", "{d}/o"], "name = '' is not a safe file name",
     None),
    ("fit-jc-a-negative-bound", ["fit", "{d}/fit.toml", "--out", "{d}/o", "--set", "parameters[0].scale=\"linear\"",
                                 "--set", "parameters[0].lower=-1e8"],
     "lower = -1e+08 is outside what the scene allows there (jc_a = -100000000.0 is out of range", None),
    ("fit-jc-a-zero-bound", ["fit", "{d}/fit.toml", "--out", "{d}/o", "--set", "parameters[0].scale=\"linear\"",
                             "--set", "parameters[0].lower=0.0"], "must be > 0 for Johnson-Cook", None),
    ("fit-jc-n-above-range", ["fit", "{d}/fit.toml", "--out", "{d}/o", "--set",
                              "parameters[0].path=\"materials.copper-ofhc.jc_n\"", "--set", "parameters[0].lower=0.5",
                              "--set", "parameters[0].upper=9.0"], "jc_n = 9.0 is out of range: must be >= 0.0 and "
     "<= 5.0", None),
    ("fit-av-alpha-above-range", ["fit", "{d}/fit.toml", "--out", "{d}/o", "--set",
                                  "parameters[0].path=\"numerics.av_alpha\"", "--set", "parameters[0].lower=0.5",
                                  "--set", "parameters[0].upper=20.0"], "numerics.av_alpha = 20.0 is out of range",
     None),
    ("fit-experiment-value-out-of-range", ["fit", "{d}/fit.toml", "--out", "{d}/o", "--set",
                                           "experiments[0].params={\"materials.copper-ofhc.jc_n\" = 7.5}"],
     "value = 7.5 is outside what the scene allows", None),
    ("fit-log-negative-prior", ["fit", "{d}/fit.toml", "--out", "{d}/o", "--set", "parameters[0].prior=-1e8", "--set",
                                "parameters[0].prior_sigma=0.1"], "scale = 'log' needs prior > 0", None),
    ("fit-at-below-anvil", ["fit", "{d}/fit_below_anvil.toml", "--out", "{d}/o"], "at = -1 mm is not on the bar",
     None),
    ("fit-profile-above-bar", ["fit", "{d}/fit_above_bar.toml", "--out", "{d}/o"],
     "the coordinate 0.03 m is not on the body measured", None),
    ("fit-unknown-material", ["fit", "{d}/fit.toml", "--out", "{d}/o", "--set",
                              "parameters[0].path=\"materials.ti6al4v.jc_a\""], "'ti6al4v' is not in this scene", None),
    ("fit-unknown-numeric", ["fit", "{d}/fit.toml", "--out", "{d}/o", "--set", "parameters[0].path=\"numerics.foo\""],
     "numerics has no traced field 'foo'", None),
    ("fit-unknown-block", ["fit", "{d}/fit.toml", "--out", "{d}/o", "--set",
                           "parameters[0].path=\"blocks.jet.velocity[1]\""], "no block named 'jet'", None),
    ("fit-vector-path", ["fit", "{d}/fit.toml", "--out", "{d}/o", "--set",
                         "parameters[0].path=\"blocks.bar.velocity\""], "names a vector of shape (2,)", None),
    ("fit-csv-physical-line", ["fit", "{d}/fit_comments.toml", "--out", "{d}/o"], "comments.csv', line 6: 'x,3'", None),
    ("fit-file-folder", ["fit", "{d}/fitdir", "--out", "{d}/o"], "is a folder", None),
    ("fit-file-bom", ["fit", "{d}/fit_bom.toml", "--out", "{d}/o"], "starts with a UTF-8 byte-order mark", None),
    ("scene-bom", ["run", "{d}/scene_bom.toml", "--out", "{d}/o.h5"], "starts with a UTF-8 byte-order mark", None),
    ("fit-bound-huge-integer", ["fit", "{d}/fit.toml", "--out", "{d}/o", "--set", f"parameters[0].upper={HUGE}"],
     "parameters[0].upper = an integer of about 401 digits is out of range", None),
    ("set-huge-integer", ["run", WH, "--set", f"time.t_end={HUGE}", "--out", "{d}/o.h5"],
     "time.t_end = an integer of about 401 digits is out of range", None),
    ("scene-huge-integer", ["run", "{d}/scene_huge.toml", "--out", "{d}/o.h5"],
     "time.t_end = an integer of about 401 digits is out of range", None),
]


@pytest.fixture(scope="module")
def fit_files(tmp_path_factory):
    d = tmp_path_factory.mktemp("fit_bad")
    _fit_files(d)
    return d


@pytest.mark.parametrize("case,argv,fragment,kept", FIT_BAD_INPUTS, ids=[c[0] for c in FIT_BAD_INPUTS])
def test_fit_bad_input_is_one_line_exit_2_and_keeps_the_users_files(case, argv, fragment, kept, fit_files, capsys,
                                                                     monkeypatch):
    monkeypatch.chdir(fit_files)  # a default output (fits/<name>) would land here, not in the repository
    before = {p.name: p.read_bytes() for p in fit_files.iterdir() if p.is_file()}
    rc = main(_argv(argv, fit_files))
    err = capsys.readouterr().err
    assert rc == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and fragment in lines[0], lines
    assert "Traceback" not in err
    after = {p.name: p.read_bytes() for p in fit_files.iterdir() if p.is_file()}
    assert after == before  # nothing written, nothing changed
    if kept is not None:
        assert (fit_files / kept).read_bytes() == before[kept]
    assert not (fit_files.parent / "escaped").exists() and not (fit_files / "fits").exists()


def test_fit_refusals_come_before_jax_loads(fit_files):
    """An unknown parameter path and a bad CSV are reported before `import jax` (a fresh process)."""
    for argv, fragment in ((["fit", f"{fit_files}/fit.toml", "--out", f"{fit_files}/o", "--set",
                             "parameters[0].path=\"materials.ti6al4v.jc_a\""], "not in this scene"),
                           (["fit", f"{fit_files}/fit_comments.toml", "--out", f"{fit_files}/o"], "line 6")):
        code = f"import sys; from awj_jax.cli import main; rc = main({argv!r}); print(rc, 'jax' in sys.modules)"
        p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
        assert p.stdout.split() == ["2", "False"], p.stdout + p.stderr
        assert p.stderr.count("\n") == 1 and fragment in p.stderr


def test_fit_overwrite_claims_the_files_of_an_earlier_fit(fit_files, tmp_path):
    """--overwrite passes where the existing <stem>.h5 and .json are a fit's (and says which exist); without
    it they are refused; a missing output passes either way."""
    from awj_jax.fitting.command import claim_outputs
    from awj_jax.output_policy import GuardError

    with h5py.File(tmp_path / "old.h5", "w") as f:  # what fitting/report.write_hdf5 writes
        f.attrs["optimizer"] = "lbfgs"
        f.create_group("history")
        f.create_group("result")
    (tmp_path / "old.json").write_text((fit_files / "other.json").read_text())
    (tmp_path / "old_loss.png").write_bytes(b"png")
    existing = claim_outputs(tmp_path / "old", overwrite=True)
    assert sorted(p.name for p in existing) == ["old.h5", "old.json", "old_loss.png"]
    with pytest.raises(GuardError, match=r"3 output file\(s\) exist"):
        claim_outputs(tmp_path / "old", overwrite=False)
    assert claim_outputs(tmp_path / "new", overwrite=False) == []


class _StandInProblem(NoEnsemble):
    """A FitProblem of one parameter whose loss is a quadratic in u (no rollout, nothing compiled): the real
    fit loop, report and command run around it. ``signal``: raised in this thread in the second gradient, so that
    it is handled there and then, inside the fit loop."""

    def __init__(self, spec, base, signal=None):
        from types import SimpleNamespace

        from awj_jax.config import load_scene
        from awj_jax.fitting.data import scalar
        from awj_jax.fitting.space import Space

        self.spec, self.scene, self.signal = spec, load_scene("taylor-bar-cu-146")[0], signal
        self.measured = [[scalar(18.69, 0.1, "mm", "length", "bar_length")]]
        self.space = Space(lower=(2e7,), upper=(4e8,), log=(True,))
        self.paths, self.theta0 = ("materials.copper-ofhc.jc_a",), np.array([9e7])
        self.u0 = np.asarray(self.space.u(self.theta0))
        self.plan = SimpleNamespace(n_steps=1, planned_steps=1, t_end=1e-6)
        self.calls = 0

    def value_and_grad(self, u):
        import signal

        self.calls += 1
        if self.calls == 2 and self.signal is not None:
            signal.raise_signal(self.signal)
        return float(np.sum(np.square(u)) + 1.0), 2.0 * np.asarray(u)

    def value(self, u):
        return float(np.sum(np.square(u)) + 1.0)

    def jacobian_and_residuals(self, u):
        return 2.0 * np.ones((1, 1)), np.asarray([float(np.sum(u)) + 1.0])

    def predictions(self, u):
        return [[np.asarray(0.0187)]]


def _stand_in(monkeypatch, signal=None):
    from types import SimpleNamespace

    from awj_jax.fitting import run as run_module

    monkeypatch.setattr(run_module, "FitProblem", SimpleNamespace(
        load=lambda spec, base: _StandInProblem(spec, base, signal)))


def test_a_second_fit_is_refused_and_overwrite_replaces_it(fit_files, tmp_path, monkeypatch, capsys):
    """A fit with the --out of an earlier one is refused and changes nothing; with --overwrite it replaces the
    result, and with --no-plots the earlier figures (which show the old result) are removed."""
    _stand_in(monkeypatch)
    out, fit = tmp_path / "r", str(fit_files / "fit.toml")
    assert main(["fit", fit, "--out", str(out), "--quiet"]) == 0, capsys.readouterr().err
    files = sorted(p.name for p in tmp_path.iterdir())
    assert files == ["r.h5", "r.json", "r_data.png", "r_loss.png"]
    first = {p.name: p.read_bytes() for p in tmp_path.iterdir()}
    capsys.readouterr()
    assert main(["fit", fit, "--out", str(out), "--quiet"]) == 2
    assert "4 output file(s) exist" in capsys.readouterr().err
    assert {p.name: p.read_bytes() for p in tmp_path.iterdir()} == first
    assert main(["fit", fit, "--out", str(out), "--quiet", "--overwrite", "--no-plots"]) == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r.h5", "r.json"]
    assert json.loads(out.with_suffix(".json").read_text())["name"] == "t"


def test_sigterm_during_a_fit_exits_143_with_the_result_so_far(fit_files, tmp_path, monkeypatch, capsys):
    """SIGTERM in the fit loop (here in the second gradient evaluation of a stand-in problem: the real loop,
    optimiser and report) ends `awj fit` with 143, as `awj run` and `awj montecarlo`, after writing the result
    so far; Ctrl-C stays 130.

    SIGINT is a KeyboardInterrupt here whatever this process inherited, as a user's Ctrl-C is: a test run started
    in the background of a non-interactive shell inherits an ignored SIGINT, Python then installs no handler, and
    the fit ran on to exit 0."""
    import signal

    term = signal.getsignal(signal.SIGTERM)
    ctrl_c = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        for sig, code in ((signal.SIGTERM, 143), (signal.SIGINT, 130)):
            _stopped_fit(sig, code, fit_files, tmp_path, monkeypatch, capsys)
    finally:
        signal.signal(signal.SIGINT, ctrl_c)
    assert signal.getsignal(signal.SIGTERM) is term  # main put the test process's handler back


def _stopped_fit(sig, code, fit_files, tmp_path, monkeypatch, capsys):
    _stand_in(monkeypatch, sig)
    out = tmp_path / f"stopped{code}"
    rc = main(["fit", str(fit_files / "fit.toml"), "--out", str(out), "--quiet", "--no-plots"])
    err = capsys.readouterr().err
    assert rc == code, err
    assert len(err.strip().splitlines()) == 1 and "fit stopped after" in err and "Traceback" not in err
    assert ("terminated" if code == 143 else "interrupted") in err
    assert json.loads(out.with_suffix(".json").read_text())["stopped"] == "interrupted"
    assert not out.with_name(out.name + "_history.partial.json").exists()
