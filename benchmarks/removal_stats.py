"""The statistics of benchmarks/removal.py over the grain offsets (pure: no simulation): each figure's mean
and 95 % interval, the removal threshold's bracket and its bisection, a figure's relative change from one dx
to the next with its interval, and the verdict against the 10 % criterion."""

from __future__ import annotations

import math

import numpy as np

SPEEDS = (70.0, 100.0, 130.0, 170.0, 200.0, 250.0, 300.0, 400.0, 600.0)
E_SPEEDS = (300.0, 600.0)  # the speeds whose erosion ratio the issue asks to follow with dx
CRITERION = 0.10  # the issue's: a move of more than 10 % with dx asks for a size-independent removal
DOWN, FLOOR = 0.7, 20.0  # a bracket open below goes on at 0.7 times its lowest speed, down to 20 m/s


def ensemble(values) -> dict:
    """mean, std (n - 1), ci95_low, ci95_high (the mean's 95 % interval, Student t:
    :func:`awj_jax.convergence.t_interval`), n and the values themselves, of one figure over the offsets."""
    from awj_jax.convergence import t_interval

    v = np.asarray(values, np.float64)
    mean, half, n = t_interval(v)
    std = float(np.std(v, ddof=1)) if n > 1 else 0.0
    return {"mean": mean, "std": std, "ci95_low": mean - half, "ci95_high": mean + half, "n": n, "values": v.tolist()}


def threshold(removed: dict) -> dict:
    """The removal threshold on a speed ladder, from ``removed`` {speed: [removed mass of each offset]}.

    ``lowest_removing``: the lowest speed at which any offset removes something (the mean's first speed above
    zero: a mass is never negative, so the mean is above zero exactly where one offset is);
    ``bracket``: [the highest speed below it at which no offset removes anything, lowest_removing] (None where
    the ladder holds no such speed); ``lowest_all``: the lowest speed at which every offset removes;
    ``non_monotone``: speeds above lowest_removing at which no offset removes (the bracket then assumes that
    the lowest removal is the threshold)."""
    speeds = sorted(float(v) for v in removed)
    anyr = {v: bool(np.any(np.asarray(removed[v]) > 0.0)) for v in speeds}
    allr = {v: bool(np.all(np.asarray(removed[v]) > 0.0)) for v in speeds}
    hi = next((v for v in speeds if anyr[v]), None)
    below = [v for v in speeds if hi is None or v < hi]
    lo = below[-1] if below else None
    return {"speeds": speeds, "bracket": [lo, hi], "lowest_removing": hi,
            "lowest_all": next((v for v in speeds if allr[v]), None),
            "non_monotone": [v for v in speeds if hi is not None and v > hi and not anyr[v]],
            "estimate": None if lo is None or hi is None else 0.5 * (lo + hi),
            "half_width": None if lo is None or hi is None else 0.5 * (hi - lo)}


def bisection_speed(th: dict, resolution: float, down: float = DOWN, floor: float = FLOOR) -> float | None:
    """The next speed to run for a threshold bracket (:func:`threshold`): its ends' midpoint; ``down`` times its
    upper end where no speed of the ladder is free of removal (not below ``floor`` [m/s]); None where the
    bracket is no wider than ``resolution`` [m/s], or holds no removal at all."""
    lo, hi = th["bracket"]
    if hi is None:
        return None
    if lo is None:
        v = round(down * hi, 1)
        return v if v >= floor else None
    if hi - lo <= resolution:
        return None
    return round(0.5 * (lo + hi), 1)


def verdict(low: float, high: float, criterion: float = CRITERION) -> str:
    """'moves' where a relative change's 95 % interval [low, high] lies wholly beyond +-criterion, 'within'
    where wholly inside it, else 'undecided'."""
    if not (math.isfinite(low) and math.isfinite(high)):
        return "undecided"
    if low > criterion or high < -criterion:
        return "moves"
    if -criterion <= low and high <= criterion:
        return "within"
    return "undecided"


def ratio_change(a: dict, b: dict) -> dict:
    """Relative change b / a - 1 of two ensemble means (:func:`ensemble`, the offsets of two dx: independent
    samples) with a 95 % interval: delta method on the standard errors, Student t with min(n_a, n_b) - 1
    degrees of freedom (a conservative Welch)."""
    from awj_jax.convergence import t975

    ma, mb = a["mean"], b["mean"]
    if not ma > 0.0:
        return {"rel_change": math.nan, "ci95_low": math.nan, "ci95_high": math.nan,
                "verdict": "undecided", "note": "the coarser mean is zero"}
    na, nb = a["n"], b["n"]
    r = mb / ma
    se = r * math.sqrt((a["std"] / math.sqrt(na) / ma) ** 2 + ((b["std"] / math.sqrt(nb) / mb) ** 2 if mb else 0.0)
                       ) if mb > 0.0 else a["std"] / math.sqrt(na) / ma
    dof = min(na, nb) - 1
    half = t975(dof) * se if dof >= 1 else math.nan
    lo, hi = r - 1.0 - half, r - 1.0 + half
    return {"rel_change": r - 1.0, "ci95_low": lo, "ci95_high": hi, "verdict": verdict(lo, hi)}


def bracket_change(a: dict, b: dict) -> dict:
    """Relative change of the threshold from bracket a to bracket b (:func:`threshold`): the midpoints' and the
    interval every pair of speeds in the brackets allows, [lo_b / hi_a - 1, hi_b / lo_a - 1]."""
    (la, ha), (lb, hb) = a["bracket"], b["bracket"]
    if None in (la, ha, lb, hb):
        return {"rel_change": math.nan, "low": math.nan, "high": math.nan, "verdict": "undecided",
                "note": "an open bracket"}
    lo, hi = lb / ha - 1.0, hb / la - 1.0
    return {"rel_change": (lb + hb) / (la + ha) - 1.0, "low": lo, "high": hi, "verdict": verdict(lo, hi)}


def summarise(runs: list[dict], target_area: float | None = None) -> dict:
    """Per dx: per speed the ensembles of removed mass and E over the offsets, and the threshold; with the target
    block's area [m^2], the mass of one target particle, the smallest removal there is at that dx, and its E."""
    out = {}
    for dx in sorted({r["dx"] for r in runs}, reverse=True):
        at = [r for r in runs if r["dx"] == dx]
        speeds = {}
        for v in sorted({r["speed"] for r in at}):
            rs = sorted((r for r in at if r["speed"] == v), key=lambda r: r["offset"])
            speeds[f"{v:g}"] = {"speed": v, "offsets": [r["offset"] for r in rs], "t_end_s": rs[0]["t_end"],
                                "removed_kg_m": ensemble([r["removed_kg_m"] for r in rs]),
                                "erosion_ratio": ensemble([r["erosion_ratio"] for r in rs]),
                                "failed_particles": [r["n_failed"] for r in rs],
                                "all_settled": all(r["settled"] for r in rs),
                                "all_separated": all(r["separated"] for r in rs),
                                "all_rebounding": all(r["grain_vy_end"] > 0.0 for r in rs),
                                "grain_vy_end": [r["grain_vy_end"] for r in rs],
                                "wall_s": [r["wall_s"] for r in rs]}
        th = threshold({s["speed"]: s["removed_kg_m"]["values"] for s in speeds.values()})
        rec = {"dx": dx, "particles": at[0]["particles"], "side_over_dx": at[0]["side_over_dx"],
               "spacings": at[0]["spacings"], "speeds": speeds, "threshold": th}
        if target_area:
            sx, sy = at[0]["spacings"][0]
            quantum = at[0]["target_mass_kg_m"] * sx * sy / target_area
            rec |= {"particle_mass_kg_m": quantum, "E_of_one_particle": quantum / at[0]["grain_mass_kg_m"]}
        out[f"{dx * 1e6:g}um"] = rec
    return out


def movement(per_dx: dict, e_speeds=E_SPEEDS) -> dict:
    """The relative change of the threshold and of E at ``e_speeds`` from each dx to the next finer."""
    keys = list(per_dx)  # coarsest first
    out = {}
    for a, b in zip(keys, keys[1:]):
        row = {"threshold": bracket_change(per_dx[a]["threshold"], per_dx[b]["threshold"])}
        for v in e_speeds:
            sa, sb = per_dx[a]["speeds"].get(f"{v:g}"), per_dx[b]["speeds"].get(f"{v:g}")
            if sa and sb:
                row[f"E_{v:g}"] = ratio_change(sa["erosion_ratio"], sb["erosion_ratio"])
        out[f"{a}->{b}"] = row
    return out


def overall_verdict(move: dict) -> str:
    """'moves' if any figure moves by more than the criterion between two dx, 'within' if all stay within it,
    else 'undecided'."""
    vs = [f["verdict"] for row in move.values() for f in row.values()]
    if "moves" in vs:
        return "moves"
    return "within" if vs and all(v == "within" for v in vs) else "undecided"
