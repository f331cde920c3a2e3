"""Property-based fuzzing (hypothesis) of scene TOML and ``awj`` arguments: every case either runs a few steps
or gives the project's one-line error (exit code 2), never a traceback or a hang.

The scene cases mutate the small water-hammer scene: values of every type (NaN, inf, tiny, huge, negative,
strings, arrays, tables), missing and extra keys, odd encodings (UTF-16, a BOM, binary bytes, NUL). The
argument cases draw subcommands and flags. Cases that pass validation run two steps (``time.max_steps``)
without snapshots. The counts are printed (``pytest -s``) and written to ``fuzz_counts.json`` in the test
folder; CI runs a bounded profile, ``-m slow`` a longer one.
"""

import contextlib
import io
import json
import math
import tomllib

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from awj_jax.cli import main
from awj_jax.config import scene_text

BASE = tomllib.loads(scene_text("water-hammer"))
BASE["time"]["t_end"] = 4e-8
BASE["time"]["snapshots"] = 0
PATHS = [("name",), ("domain", "lower"), ("domain", "upper"), ("domain", "periodic_x"), ("domain", "geometry"),
         ("discretisation", "dx"), ("discretisation", "h_factor"), ("discretisation", "kernel"),
         ("discretisation", "precision"), ("time", "t_end"), ("time", "cfl"), ("time", "dt"), ("time", "chunk_steps"),
         ("time", "snapshots"), ("numerics", "av_alpha"), ("numerics", "skin_factor"), ("numerics", "gravity"),
         ("numerics", "max_outflow_fraction"), ("blocks", 1, "velocity"), ("blocks", 1, "upper"),
         ("blocks", 1, "material"), ("blocks", 0, "role"), ("blocks", 1, "shape"), ("blocks", 1, "outer_radius")]

FLOATS = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.sampled_from(
    [0.0, -1.0, 1e-300, 1e-15, 1e-9, 2e-5, 1e-5, 0.3, 1.0, 3.0, 1e6, 1e300, math.nan, math.inf]))
VALUES = st.one_of(FLOATS, st.integers(-10**12, 10**12), st.booleans(), st.text(max_size=12),
                   st.lists(FLOATS, max_size=3), st.dictionaries(st.text(max_size=5), st.integers(), max_size=2),
                   st.sampled_from(["", "/abs", "../x", "cubic", "wendland", "float64", "wall", "solid", "annulus",
                                    "ti6al4v", "garnet", "axisymmetric"]))
COUNTS = {"scene_cases": 0, "arg_cases": 0, "ran": 0, "clear_errors": 0, "tracebacks": 0}


def _dumps(d) -> str:
    from awj_jax.schema import dumps_toml

    return dumps_toml(d)


def _mutate(data, path, value):
    node = data
    for key in path[:-1]:
        node = node[key]
    if value is _DELETE:
        node.pop(path[-1], None) if isinstance(node, dict) else None
    else:
        node[path[-1]] = value


_DELETE = object()


def _run(argv):
    """(exit code, stderr) of ``awj argv``; any exception escaping main is a traceback (counted, re-raised)."""
    err = io.StringIO()
    try:
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
            rc = main(argv)
    except SystemExit as exc:  # argparse: usage line + error line, exit 2
        rc = exc.code
    except BaseException:
        COUNTS["tracebacks"] += 1
        raise
    return rc, err.getvalue()


def _check(rc, err):
    if rc == 0:
        COUNTS["ran"] += 1
        return
    assert rc == 2, err
    lines = [ln for ln in err.strip().split("\n") if not ln.startswith("usage:") and not ln.startswith("  ")]
    assert len(lines) == 1 and lines[0].startswith("awj"), err
    COUNTS["clear_errors"] += 1


def _scene_case(tmp_path, mutations, extra, encoding):
    import copy

    data = copy.deepcopy(BASE)
    for path, value in mutations:
        try:
            _mutate(data, path, value)
        except (KeyError, IndexError, TypeError):
            pass
    if extra:
        data.setdefault("time", {})[extra] = 1
    try:
        text = _dumps(data)
    except (TypeError, ValueError):
        text = "name = 'x'\n[domain\n"
    raw = {"utf-8": text.encode(), "utf-16": text.encode("utf-16"), "bom": b"\xef\xbb\xbf" + text.encode(),
           "binary": bytes(range(200)), "nul": text.encode().replace(b"\n", b"\x00\n", 1)}[encoding]
    scene = tmp_path / "fuzz.toml"
    scene.write_bytes(raw)
    out = tmp_path / "fuzz.h5"
    for p in tmp_path.glob("fuzz*"):
        if p != scene and p.is_file():
            p.unlink()
    return ["run", str(scene), "--out", str(out), "--quiet", "--no-plots", "--set", "time.max_steps=2"]


SCENE_CASE = st.tuples(st.lists(st.tuples(st.sampled_from(PATHS), st.one_of(VALUES, st.just(_DELETE))), min_size=1,
                                max_size=3),
                       st.one_of(st.none(), st.sampled_from(["tend", "t_end_", "x"])),
                       st.sampled_from(["utf-8", "utf-8", "utf-8", "utf-16", "bom", "binary", "nul"]))

ARG_CASE = st.tuples(
    st.sampled_from(["run", "scenes", "validate", "plot", "kerf", "montecarlo"]),
    st.lists(st.one_of(st.sampled_from(["--seeds", "--first", "--batch", "--out", "--set", "--tol", "--snapshot",
                                        "--color", "--seed", "--resume", "--fields", "--list", "water-hammer",
                                        "cutting", "nope", "-1", "0", "1e-300", "nan", "x.h5", "/proc/x.h5",
                                        "time.t_end=", "a=b", "pressure,nope", "."]),
                       st.text(max_size=6)), max_size=5))


def _profile(n):
    return settings(max_examples=n, deadline=None, derandomize=True, database=None,
                    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])


def _fuzz_scenes(tmp_path, n):
    @_profile(n)
    @given(SCENE_CASE)
    def case(c):
        COUNTS["scene_cases"] += 1
        _check(*_run(_scene_case(tmp_path, *c)))

    case()


def _fuzz_args(tmp_path, n):
    @_profile(n)
    @given(ARG_CASE)
    def case(c):
        cmd, args = c
        if cmd in ("validate",) and not any(a in ("--list",) for a in args):
            args = [*args, "--list"]  # running a validation case is not fuzzed (minutes)
        if cmd == "run" or cmd == "montecarlo":
            args = [*args, "--set", "time.max_steps=2", "--quiet", "--no-plots" if cmd == "run" else "--quiet"]
            args = [a if a != "x.h5" else str(tmp_path / "args.h5") for a in args]
            for p in tmp_path.glob("args*"):
                p.unlink()
        COUNTS["arg_cases"] += 1
        rc, err = _run([cmd, *args])
        if rc == 1 and cmd == "validate":
            rc = 0
        _check(rc, err)

    case()


def _report(tmp_path):
    (tmp_path / "fuzz_counts.json").write_text(json.dumps(COUNTS))
    print("fuzz counts:", COUNTS)
    assert COUNTS["tracebacks"] == 0


def test_fuzz_scene_toml_and_arguments(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # a run without --out writes runs/<name>.h5 here
    _fuzz_scenes(tmp_path, 100)
    _fuzz_args(tmp_path, 60)
    _report(tmp_path)
    assert COUNTS["clear_errors"] > 50


@pytest.mark.slow
def test_fuzz_long_profile(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    _fuzz_scenes(tmp_path, 1500)
    _fuzz_args(tmp_path, 1000)
    _report(tmp_path)
