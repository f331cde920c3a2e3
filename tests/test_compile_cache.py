"""XLA's persistent compilation cache switch (awj_jax/compile_cache.py), in one subprocess: it sets JAX's
process-wide configuration, which this test process must keep."""

import json
import subprocess
import sys

import pytest

from awj_jax import compile_cache

PROBE = """
import json, os, sys
import jax
from awj_jax import compile_cache
out = []
for value in json.loads(sys.argv[1]):
    os.environ[compile_cache.ENV] = value
    jax.config.update("jax_compilation_cache_dir", None)
    path = compile_cache.enable()
    out.append({"path": None if path is None else str(path), "dir": jax.config.jax_compilation_cache_dir,
                "min": jax.config.jax_persistent_cache_min_compile_time_secs})
print(json.dumps(out))
"""


@pytest.fixture(scope="module")
def probed(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("cache")
    (tmp / "file").write_text("")
    values = [str(tmp / "xla"), "", "off", "0", "No", str(tmp / "file" / "xla")]
    env = {"PATH": "", "HOME": str(tmp / "home"), "PYTHONPATH": ":".join(sys.path)}
    out = subprocess.run([sys.executable, "-c", PROBE, json.dumps(values)], env=env, check=True,
                         capture_output=True, text=True).stdout
    return tmp, dict(zip(values, json.loads(out.strip().splitlines()[-1])))


def test_a_cache_folder_is_made_and_given_to_jax(probed):
    tmp, got = probed
    g = got[str(tmp / "xla")]
    assert g["path"] == str(tmp / "xla") == g["dir"] and g["min"] == compile_cache.MIN_COMPILE_S == 0.0
    assert (tmp / "xla").is_dir()


def test_default_folder_is_under_home(probed):
    tmp, got = probed
    assert got[""]["path"] == str(tmp / "home" / ".cache" / "awj_jax" / "xla") == got[""]["dir"]


@pytest.mark.parametrize("word", ["off", "0", "No"])
def test_off_leaves_jax_alone(probed, word):
    assert probed[1][word]["path"] is None and probed[1][word]["dir"] is None


def test_an_unwritable_place_is_off_not_an_error(probed):
    tmp, got = probed
    g = got[str(tmp / "file" / "xla")]  # cannot make a folder inside a file
    assert g["path"] is None and g["dir"] is None
    assert compile_cache.ENV == "AWJ_COMPILE_CACHE"  # the name README and the CLI help give
