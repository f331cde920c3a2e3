"""benchmarks/crater.py without its runs: a bad ``--probe`` is a one-line error before any run starts, and the
comparison's block width is the scene's."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
import crater  # noqa: E402


def _no_child(*args, **kwargs):
    raise AssertionError("crater.py started a run")


@pytest.mark.parametrize("what,setting,fragments", [
    ("cylinder", "numerics.av_alfa=1.0", ("scene cylinder-impact-tc4-fem", "unknown key 'av_alfa' in [numerics]",
                                          "did you mean 'av_alpha'?")),
    ("triangle", "numerics.av_alpha=-2.0", ("scene grain-impact-tc4", "numerics.av_alpha = -2.0 is out of range",
                                            "must be >= 0.0 and <= 10.0")),
    ("cylinder", "numerics.av_alpha", ("malformed override 'numerics.av_alpha': expected KEY=VALUE",)),
])
def test_a_bad_probe_setting_is_one_line_before_any_run(what, setting, fragments, tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(crater.subprocess, "run", _no_child)
    work, out = tmp_path / "work", tmp_path / "crater.json"
    rc = crater.main(["--what", what, "--probe", "p", setting, "--work", str(work), "--out", str(out)])
    err = capsys.readouterr().err
    assert rc == 2, err
    assert len(err.strip().splitlines()) == 1 and err.startswith("crater.py: --probe p: "), err
    for fragment in fragments:
        assert fragment in err
    assert not work.exists() and not out.exists()


def test_a_probe_without_its_name_or_with_an_unsafe_one_is_refused(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(crater.subprocess, "run", _no_child)
    for probe, fragment in ((["numerics.av_alpha=1.0"], "the first argument is the probe's NAME"),
                            (["../up", "numerics.av_alpha=1.0"], "'../up' is not a safe file name")):
        rc = crater.main(["--what", "cylinder", "--probe", *probe, "--work", str(tmp_path / "w")])
        err = capsys.readouterr().err
        assert rc == 2 and len(err.strip().splitlines()) == 1 and fragment in err, err
    assert not (tmp_path / "w").exists()


def test_good_probe_settings_are_read_into_both_scenes():
    assert crater.check_probe(["taylor", 'numerics.av_switch="reconstruction"', "numerics.density_diffusion=0.1"],
                              ["triangle", "cylinder"]) == (
        "taylor", ('numerics.av_switch="reconstruction"', "numerics.density_diffusion=0.1"))


def test_the_comparison_reads_the_block_width_from_the_scene_and_gives_the_recorded_figures():
    """The scene's target block is 400 um wide (the width below which a finite-element diameter is a rim), and
    the comparison recomputed from the recorded SPH and finite-element studies is the one recorded, probes
    included (at 150 m/s the finite elements' surface stays below y = 0 out to the clamp: no rim compared)."""
    import json
    import math

    assert crater.block_width() == 4.0e-4
    doc = json.loads(crater.RESULTS.read_text())["cylinder"]
    fem = doc["fem_same_block"]
    pairs = [(doc["sph"], doc["comparison"])] + [(p, p["comparison"]) for p in doc["probes"].values()]
    assert len(pairs) >= 3  # the main study and at least the taylor and recon probes
    for sph, recorded in pairs:  # as JSON: the NaN of an uncompared figure equals itself there
        assert json.dumps(crater.comparison(sph, fem), sort_keys=True) == json.dumps(recorded, sort_keys=True)
    assert math.isnan(doc["comparison"]["150"]["diameter"]["fem_reference"])
    assert math.isfinite(doc["comparison"]["400"]["diameter"]["fem_reference"])


def test_the_validation_case_holds_the_recorded_finite_element_reference():
    """``cylinder-impact-tc4-fem``'s stored reference (indenter_impact.FEM_REFERENCE) is the finite elements'
    converged crater that benchmarks/crater.py recorded: its reference_figures of the recorded mesh study,
    figure by figure (NaN where the finite elements leave no rim), at every speed the case compares."""
    import json

    from awj_jax.validation.indenter_impact import FEM_REFERENCE, reference_figures

    fem = json.loads(crater.RESULTS.read_text())["cylinder"]["fem_same_block"]
    for speed, stored in FEM_REFERENCE.items():
        recorded = reference_figures(fem["speeds"][f"{speed:g}"], crater.block_width())
        assert json.dumps(stored, sort_keys=True) == json.dumps(recorded, sort_keys=True), speed
