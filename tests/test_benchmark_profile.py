"""benchmarks/profile.py: the names it switches and reports are the Model's (a fast check of the script's
contract with the Model; the profile itself is a benchmark, run by hand)."""

from __future__ import annotations

import dataclasses
import importlib.util
import sys
from pathlib import Path

from awj_jax.model import Model

BENCH = Path(__file__).resolve().parents[1] / "benchmarks"


def _profile_module():
    sys.path.insert(0, str(BENCH))
    try:
        spec = importlib.util.spec_from_file_location("awj_profile_bench", BENCH / "profile.py")
        mod = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(mod)
        return mod
    finally:
        sys.path.remove(str(BENCH))


def test_every_toggle_is_a_static_model_field():
    """Each term the profile switches off is a dataclass field of Model (dataclasses.replace takes it); a
    derived property such as ``interfaces`` would make the profile fail after minutes of warm-up."""
    fields = {f.name for f in dataclasses.fields(Model)}
    toggles = _profile_module().TOGGLES
    assert toggles and set(toggles) <= fields, sorted(set(toggles) - fields)
