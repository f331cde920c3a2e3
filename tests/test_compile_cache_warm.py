"""A second ``awj run`` of a scene loads its programs from the persistent compilation cache
(awj_jax/compile_cache.py): two fresh processes on one cache folder, counted with JAX's own cache events."""

import json
import subprocess
import sys

import pytest

SCENE = "water-hammer"

PROBE = """
import json, sys
from jax import monitoring

COMPILE = "/jax/core/compile/backend_compile_duration"
HIT, WRITE = "/jax/compilation_cache/cache_hits", "/jax/compilation_cache/cache_misses"
seen = []  # (event, program): a program's cache event comes before its compile event ends
monitoring.register_event_listener(lambda event, **kw: seen.append((event, None)))
monitoring.register_event_duration_secs_listener(lambda event, s, **kw: seen.append((event, kw.get("fun_name"))))
from awj_jax.cli import main

rc = main(["run", sys.argv[1], "--out", sys.argv[2], "--quiet", "--no-plots", "--overwrite"])
programs, pending = [], []
for event, name in seen:
    if event in (HIT, WRITE):
        pending.append(event)
    elif event == COMPILE:
        programs.append({"name": name, "hit": HIT in pending, "written": WRITE in pending})
        pending = []
print(json.dumps({"rc": rc, "programs": programs}))
"""


def _run(tmp_path, cache):
    env = {"PATH": "", "HOME": str(tmp_path / "home"), "PYTHONPATH": ":".join(sys.path),
           "AWJ_COMPILE_CACHE": str(cache)}
    out = subprocess.run([sys.executable, "-c", PROBE, SCENE, str(tmp_path / "run.h5")], env=env, check=True,
                         capture_output=True, text=True, cwd=tmp_path).stdout
    return json.loads(out.strip().splitlines()[-1])


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("warm")
    cache = tmp / "xla"
    return _run(tmp, cache), _run(tmp, cache)


def test_the_first_run_compiles_and_stores_the_chunk(runs):
    cold, _ = runs
    assert cold["rc"] == 0
    chunk = [p for p in cold["programs"] if p["name"] == "jit(advance)"]
    assert chunk and all(p["written"] and not p["hit"] for p in chunk)


def test_the_second_run_compiles_nothing_it_loads_every_program(runs):
    cold, warm = runs
    assert warm["rc"] == 0
    chunk = [p for p in warm["programs"] if p["name"] == "jit(advance)"]
    assert chunk and all(p["hit"] and not p["written"] for p in chunk)  # no backend compile of the chunk
    compiled = [p["name"] for p in warm["programs"] if not p["hit"]]
    assert compiled == []  # jax-md's import-time programs included: the cache is on before it is imported
    assert len(warm["programs"]) >= 100
