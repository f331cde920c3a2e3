"""benchmarks/paper_claims.py without its runs: the 95 % t interval, the verdicts, each claim's orientation
(positive = the source paper's claim holds), and the committed result's statistics recomputed from its own
per-seed values."""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
import paper_claims as pc  # noqa: E402

RESULT = Path(__file__).resolve().parents[1] / "benchmarks" / "results" / "paper_claims.json"


@pytest.mark.parametrize("dof,t", [(1, 12.7062), (2, 4.3027), (7, 2.3646), (10, 2.2281), (30, 2.0423),
                                   (40, 2.0211), (60, 2.0003), (120, 1.9799)])
def test_t_quantile_against_the_table(dof, t):
    assert pc.t_quantile(dof) == pytest.approx(t, abs=2e-4)


def test_t_quantile_needs_a_dof():
    with pytest.raises(ValueError):
        pc.t_quantile(0)


def test_summary_stats_known_values():
    st = pc.summary_stats([1.0, 2.0, 3.0, 4.0, 5.0])
    assert st["n"] == 5 and st["mean"] == pytest.approx(3.0)
    assert st["std"] == pytest.approx(math.sqrt(2.5))
    h = 2.7764 * math.sqrt(2.5) / math.sqrt(5)
    assert st["ci95"] == pytest.approx([3.0 - h, 3.0 + h])
    assert st["cv"] == pytest.approx(math.sqrt(2.5) / 3.0)
    one = pc.summary_stats([4.0, math.nan, None])
    assert one["n"] == 1 and one["mean"] == 4.0 and one["ci95"] is None and one["std"] is None


@pytest.mark.parametrize("ci,margin,verdict", [
    ([2.0, 3.0], 1.0, "holds"), ([-3.0, -2.0], 1.0, "contradicted"), ([0.5, 3.0], 1.0, "undecided"),
    ([-3.0, 0.5], 1.0, "undecided"), ([1.0, 2.0], 1.0, "undecided"), (None, 1.0, "undecided")])
def test_interval_verdict(ci, margin, verdict):
    assert pc.interval_verdict(ci, margin) == verdict


def test_overall_holds_only_at_every_resolution():
    assert pc.overall_verdict(["holds", "holds"]) == "holds"
    assert pc.overall_verdict(["holds", "undecided"]) == "undecided"
    assert pc.overall_verdict(["holds", "contradicted"]) == "undecided"
    assert pc.overall_verdict(["contradicted", "contradicted"]) == "contradicted"
    assert pc.overall_verdict([]) == "undecided"


def _cmp(centre, side, taper_r, taper_u, rms_r, rms_u):
    row = {"centre_depth_m": 0.0, "side_depth_m": 0.0, "taper_deg": 0.0, "flatness_m": 0.0}
    first = {n: dict(row) for n in ("paper-single-row", "paper-double-row", "paper-uniform", "paper-random")}
    last = {n: dict(row) for n in first}
    last["paper-single-row"].update(centre_depth_m=centre, side_depth_m=side)
    last["paper-random"]["taper_deg"], last["paper-uniform"]["taper_deg"] = taper_r, taper_u
    first["paper-random"]["flatness_m"], first["paper-uniform"]["flatness_m"] = rms_r, rms_u
    return {"by_level": [first, {}, last]}


def test_claims_are_positive_when_the_source_paper_holds():
    d = pc.claim_differences(_cmp(centre=30e-6, side=10e-6, taper_r=40.0, taper_u=10.0, rms_r=5e-6, rms_u=1e-6))
    assert d["claim1_m"] == pytest.approx(20e-6)  # V: centre deeper than the sides
    assert d["claim2_deg"] == pytest.approx(30.0)  # random's taper larger
    assert d["claim3_m"] == pytest.approx(4e-6)  # uniform's dent flatter (smaller RMS)
    d = pc.claim_differences(_cmp(centre=10e-6, side=30e-6, taper_r=10.0, taper_u=40.0, rms_r=1e-6, rms_u=5e-6))
    assert d["claim1_m"] < 0 and d["claim2_deg"] < 0 and d["claim3_m"] < 0


def test_margins():
    assert pc.margin_of("claim2_deg", 7e-6) == 1.0
    assert pc.margin_of("claim3_m", 7e-6) == pytest.approx(0.7e-6)


def test_overrides_per_run():
    sets = pc.run_overrides(7e-6, 3)
    assert "discretisation.dx=7e-06" in sets and "grains[0].seed=3" in sets
    assert "blocks[4].velocity=[0.0,-600.0]" in sets and "time.snapshots=30" in sets
    assert not any("seed" in s for s in pc.run_overrides(7e-6, None))
    assert pc.parse_seeds("1-3,7") == [1, 2, 3, 7]


def test_committed_statistics_recompute():
    res = json.loads(RESULT.read_text())
    assert '"/' not in RESULT.read_text()  # no JSON string is an absolute path (one machine's)
    for key in res["by_dx"]:
        r = res["by_dx"][key]
        if "stats" not in r:
            continue
        for claim, st in r["stats"].items():
            again = pc.summary_stats([v[claim] for v in r["per_seed"].values()])
            assert again["n"] == st["n"]
            for q in ("mean", "std", "half_width"):
                assert again[q] == pytest.approx(st[q], rel=1e-9, abs=1e-15)
            assert r["verdicts"][claim] == pc.interval_verdict(again["ci95"], r["margins"][claim])
        for q, st in r["random_final"].items():
            again = pc.summary_stats([v["final"][q] for v in r["per_seed"].values()])
            assert again["mean"] == pytest.approx(st["mean"])
    for claim, v in res["overall"].items():
        assert v == pc.overall_verdict(r.get("verdicts", {}).get(claim, "undecided") for r in res["by_dx"].values())
