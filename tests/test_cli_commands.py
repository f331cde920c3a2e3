"""The command bodies of awj_jax/cli_commands.py through ``awj`` (:func:`awj_jax.cli.main`): a refused command
leaves every file a user has byte for byte as it was, a command writes only after everything was read and
checked, and SIGTERM ends every command with exit code 143. (The one-line refusals themselves are rows of
BAD_INPUTS in tests/test_cli.py.)"""

import os
import signal
import subprocess
import sys
import time

import h5py
import numpy as np
import pytest
from test_cli import WH, _files

from awj_jax import cli_commands
from awj_jax.cli import main
from awj_jax.validation import BEGIN, CASES, END, CaseResult


@pytest.fixture
def d(tmp_path):
    _files(tmp_path)
    return tmp_path


def _bytes(*paths):
    return {p: p.read_bytes() if p.exists() else None for p in paths}


def _refused(argv, capsys, fragment):
    rc = main([str(a) for a in argv])
    err = capsys.readouterr().err
    assert rc == 2 and len(err.strip().splitlines()) == 1 and fragment in err and "Traceback" not in err, err
    return err


def _result(name="water-hammer"):
    return CaseResult.compare(name, "p", 1.0, 1.0, 0.1, particles=1, steps=1, wall_s=0.0)


def test_validate_markdown_without_both_markers_is_left_as_it_is_and_checked_before_any_case(d, capsys, monkeypatch):
    ran = []
    monkeypatch.setattr("awj_jax.validation.run_case", lambda name, overrides=(): ran.append(name) or _result(name))
    for name, fragment in (("begin_only.md", f"has {BEGIN} but not {END}"), ("no_markers.md", "it has neither")):
        before = _bytes(d / name)
        _refused(["validate", WH, "--markdown", d / name], capsys, fragment)
        assert _bytes(d / name) == before
    (d / "end_first.md").write_text(f"a\n{END}\n{BEGIN}\nb\n")
    _refused(["validate", WH, "--markdown", d / "end_first.md"], capsys, "comes before")
    _refused(["validate", WH, "--markdown", d], capsys, "is a folder")
    assert ran == []  # every refusal came before the case ran


def test_validate_markdown_replaces_only_between_the_markers_and_creates_a_new_file(d, capsys, monkeypatch):
    monkeypatch.setattr("awj_jax.validation.run_case", lambda name, overrides=(): _result(name))
    readme = d / "README.md"
    readme.write_text(f"# title\nmine\n{BEGIN}\nold table\n{END}\nafter\n")
    assert main(["validate", WH, "--markdown", str(readme)]) == 0
    text = readme.read_text()
    assert text.startswith("# title\nmine\n" + BEGIN) and text.endswith(END + "\nafter\n")
    assert "old table" not in text and "| water-hammer |" in text
    new = d / "new" / "table.md"
    assert main(["validate", WH, "--markdown", str(new)]) == 0
    assert new.read_text().startswith(BEGIN) and "| water-hammer |" in new.read_text()


def _record(name, **kw):
    import json

    from awj_jax.validation import RECORD_FIELDS

    r = _result(name)
    return json.dumps({f: getattr(r, f) for f in RECORD_FIELDS} | kw)


def test_validate_table_writes_the_last_record_of_every_case_in_registry_order_and_runs_nothing(d, capsys,
                                                                                               monkeypatch):
    monkeypatch.setattr("awj_jax.validation.run_case", lambda *a, **k: pytest.fail("--table ran a case"))
    names = [n for n, _, _ in CASES]
    jsonl = d / "validation.jsonl"
    lines = [_record(n) for n in reversed(names)] + [_record(names[0], measured=0.5, rel_error=0.5, passed=False)]
    jsonl.write_text("\n".join(lines) + "\n")
    readme = d / "README.md"
    readme.write_text(f"# title\n{BEGIN}\nold\n{END}\nafter\n")
    assert main(["validate", "--table", str(jsonl), "--markdown", str(readme)]) == 0
    rows = [r for r in readme.read_text().splitlines() if r.startswith("| ") and not r.startswith("| case")]
    assert [r.split(" | ")[0][2:] for r in rows] == names  # the registry's order, one row each
    assert "| 0.5  | 1  | 50.00 % | 10 % | FAIL |" in rows[0]  # the appended rerun wins
    assert readme.read_text().endswith(END + "\nafter\n")
    assert f"awj validate --table {jsonl}" in readme.read_text()


def test_validate_table_refuses_bad_records_in_one_line_and_leaves_the_markdown_as_it_was(d, capsys):
    names = [n for n, _, _ in CASES]
    readme = d / "README.md"
    readme.write_text(f"{BEGIN}\nold\n{END}\n")
    before = _bytes(readme)
    cases = {"missing.jsonl": ("\n".join(_record(n) for n in names[1:]), f"no record of {names[0]}"),
             "garbled.jsonl": ("{not json", "line 1 is not JSON"),
             "short.jsonl": ('{"case": "water-hammer"}', "line 1 lacks metric"),
             "unknown.jsonl": ("\n".join([_record(n) for n in names] + [_record("old-case")]),
                               f"line {len(names) + 1} is case 'old-case', not a registered case")}
    for name, (text, fragment) in cases.items():
        (d / name).write_text(text + "\n")
        _refused(["validate", "--table", d / name, "--markdown", readme], capsys, fragment)
    _refused(["validate", "--table", d / "absent.jsonl", "--markdown", readme], capsys, "cannot read it")
    _refused(["validate", "--table", d / "missing.jsonl"], capsys, "--table needs --markdown FILE")
    _refused(["validate", WH, "--table", d / "missing.jsonl", "--markdown", readme], capsys, "runs no case")
    assert _bytes(readme) == before


def test_an_unknown_case_is_refused_before_jax_loads():
    code = ("import sys, time; t = time.perf_counter(); from awj_jax.cli import main; "
            "rc = main(['validate', 'water-hamer']); print(rc, 'jax' in sys.modules)")
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert p.stdout.split() == ["2", "False"], p.stdout + p.stderr
    assert "did you mean 'water-hammer'" in p.stderr and p.stderr.count("\n") == 1


def test_the_case_table_names_every_registered_case():
    from awj_jax.validation import _registry

    reg = _registry()  # checks each module attribute against its listed name
    assert list(reg) == [name for name, _, _ in CASES] and len(set(reg)) == len(CASES)


def test_montecarlo_no_resume_leaves_a_run_file_byte_for_byte(d, capsys):
    before = _bytes(d / "run.h5")
    for extra in (["--no-resume"], []):
        _refused(["montecarlo", "cutting", "--seeds", "2", *extra, "--out", d / "run.h5"], capsys, "a run file")
    assert _bytes(d / "run.h5") == before


def test_montecarlo_table_cost_and_metric_count():
    from awj_jax.config import load_scene
    from awj_jax.montecarlo import METRICS  # (loads JAX: the constant is kept without it in cli_commands)

    assert cli_commands.METRIC_COUNT == len(METRICS)
    scene = load_scene("cutting")[0]
    one = cli_commands.monte_carlo_table_bytes(scene, 1)
    assert 8 * (len(METRICS) + 80) * 2 < one < 1e7
    assert cli_commands.monte_carlo_table_bytes(scene, cli_commands.MAX_SEEDS) == pytest.approx(
        one * cli_commands.MAX_SEEDS)


def _target_run(path, resolved="[broken"):
    """A run file of a notched target (tests/test_kerf_history.py) with a material record, whose stored
    resolved scene is ``resolved``."""
    from test_kerf_history import SCENE, snapshot, write_run

    from awj_jax.config import parse_scene
    from awj_jax.material_record import scene_record
    from awj_jax.scene import material_names

    scene = parse_scene(SCENE)
    meta = {"dx": 1e-5, "resolved_toml": resolved, **scene_record(scene, material_names(scene)).attrs()}
    write_run(path, [snapshot(0.0, 0.0), snapshot(3e-5, 5e-5, eroded=4)], meta=meta)


def test_kerf_of_a_run_whose_scene_does_not_parse_writes_nothing(tmp_path, capsys):
    run = tmp_path / "r.h5"
    _target_run(run)
    before = _bytes(run, tmp_path / "r_kerf.csv", tmp_path / "r_profiles.csv")
    err = _refused(["kerf", run], capsys, "the scene stored in the run file (meta resolved_toml) does not parse")
    assert err.count("awj kerf:") == 1 and "the file was left as it is" in err
    assert _bytes(*before) == before  # the run file unchanged, no CSV written
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r.h5", "r.xdmf"]


def test_kerf_replaces_its_csvs_only_with_overwrite(tmp_path, capsys):
    from test_kerf_history import SCENE

    run = tmp_path / "r.h5"
    _target_run(run, resolved=SCENE)
    (tmp_path / "r_profiles.csv").write_text("mine\n")
    before = _bytes(run, tmp_path / "r_profiles.csv", tmp_path / "r_kerf.csv")
    _refused(["kerf", run], capsys, "(r_profiles.csv); pass --overwrite")
    assert _bytes(*before) == before
    assert main(["kerf", str(run), "--overwrite"]) == 0
    assert "wrote" in capsys.readouterr().out
    assert (tmp_path / "r_profiles.csv").read_text().startswith("x [m]")
    with h5py.File(run, "r") as f:
        assert "kerf" in f and f["tables/kerf/depth"][-1] > 0


def test_plot_replaces_figures_only_with_overwrite(d, capsys):
    figure = d / "fig_snapshot_material.png"
    before = _bytes(figure)
    _refused(["plot", d / "fig.h5", "--color", "material"], capsys, "pass --overwrite")
    assert _bytes(figure) == before
    assert main(["plot", str(d / "fig.h5"), "--color", "material", "--overwrite"]) == 0
    assert figure.read_bytes().startswith(b"\x89PNG")


def _terminate(*args, **kwargs):
    os.kill(os.getpid(), signal.SIGTERM)
    time.sleep(5)  # the handler raises at once
    raise AssertionError("SIGTERM was not delivered")


@pytest.mark.parametrize("command", ["run", "validate", "kerf", "plot", "montecarlo"])
def test_sigterm_exits_143_on_every_command(command, d, capsys, monkeypatch):
    """SIGTERM while a command works: exit code 143, one line on stderr, for every command but fit (its own)."""
    monkeypatch.setattr("awj_jax.guards.check_scene", _terminate)  # run and montecarlo, after their checks
    monkeypatch.setattr("awj_jax.validation.run_case", _terminate)
    monkeypatch.setattr("awj_jax.plots.plot_run", _terminate)
    monkeypatch.setattr(cli_commands, "analyse", _terminate)
    argv = {"run": ["run", WH, "--out", d / "o.h5"], "validate": ["validate", WH],
            "kerf": ["kerf", d / "run.h5"], "plot": ["plot", d / "run.h5"],
            "montecarlo": ["montecarlo", "cutting", "--seeds", "2", "--out", d / "m.h5"]}[command]
    rc = main([str(a) for a in argv])
    err = capsys.readouterr().err
    assert rc == 143 and len(err.strip().splitlines()) == 1 and "terminated" in err, err
    if command == "run":
        assert f"`awj run --resume {d / 'o.h5'}`" in err
    assert signal.getsignal(signal.SIGTERM) is not cli_commands  # main put the previous handler back
    assert np.isfinite(0.0)


def test_the_readme_commands_parse_and_name_overwrite_where_awj_run_wrote_the_files():
    """Every command of the README's command-line tour parses; `awj plot` and `awj kerf` of the run just made
    pass --overwrite (their figures and CSVs exist), as the output policy asks."""
    import shlex
    from pathlib import Path

    from awj_jax.cli import _parser

    text = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    tour = text.split("## Five minutes with the command line", 1)[1].split("```bash", 1)[1].split("```", 1)[0]
    lines = [line.split("#", 1)[0].strip() for line in tour.splitlines() if line.startswith("awj ")]
    assert len(lines) >= 8
    for line in lines:
        args = _parser().parse_args(shlex.split(line)[1:])
        if args.command in ("plot", "kerf") and args.run == "runs/cutting.h5":
            assert args.overwrite, line


def test_the_refusals_come_before_jax_loads(tmp_path):
    """The checks of validate, montecarlo, run's guards and --resume answer without importing JAX."""
    _files(tmp_path)
    argvs = [["validate", "water-hamer"], ["validate", WH, "--markdown", str(tmp_path / "no_markers.md")],
             ["montecarlo", "cutting", "--seeds", "1000000000", "--out", str(tmp_path / "m.h5")],
             ["montecarlo", "cutting", "--seeds", "2", "--no-resume", "--out", str(tmp_path / "run.h5")],
             ["montecarlo", "cutting", "--seeds", "8", "--target-ci", "2", "--metric", "depth", "--out",
              str(tmp_path / "m.h5")],
             ["run", WH, "--set", "discretisation.dx=5e-324", "--out", str(tmp_path / "o.h5")],
             ["run", "cutting", "--set", "discretisation.dx=1.0", "--out", str(tmp_path / "o.h5")],
             ["run", "--resume", str(tmp_path / "trunc.h5")], ["kerf", str(tmp_path / "ckpt.h5")]]
    code = f"import sys; from awj_jax.cli import main; print([main(a) for a in {argvs!r}], 'jax' in sys.modules)"
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert p.stdout.strip() == f"{[2] * len(argvs)} False", p.stdout + p.stderr
    assert len(p.stderr.strip().splitlines()) == len(argvs) and "Traceback" not in p.stderr, p.stderr
