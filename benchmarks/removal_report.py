"""The figure and the Markdown tables of benchmarks/removal.py, from its results document (removal.json)."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def plot(doc: dict, path: Path) -> None:
    """E and the removed mass against speed, one curve per dx, with the 95 % intervals over the offsets."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(10.5, 4.0))
    for i, (name, rec) in enumerate(doc["per_dx"].items()):
        sp = sorted(rec["speeds"].values(), key=lambda s: s["speed"])
        v = np.array([s["speed"] for s in sp]) * (1.0 + 0.008 * (i - 1))  # spread the bars apart
        for ax, key, scale in ((axes[0], "erosion_ratio", 1.0), (axes[1], "removed_kg_m", 1e6)):
            m = np.array([s[key]["mean"] for s in sp]) * scale
            lo = np.array([s[key]["ci95_low"] for s in sp]) * scale
            hi = np.array([s[key]["ci95_high"] for s in sp]) * scale
            err = np.nan_to_num(np.vstack([m - lo, hi - m]))
            ax.errorbar(v, m, yerr=np.maximum(err, 0.0), marker="o", ms=4, capsize=3,
                        label=f"dx = {name[:-2]} µm (s/dx = {rec['side_over_dx']:.1f})")
            for s, x in zip(sp, v):
                ax.plot([x] * len(s[key]["values"]), np.asarray(s[key]["values"]) * scale, ".", color="0.6", ms=3)
    axes[0].set_ylabel("erosion ratio E = removed / grain mass")
    axes[1].set_ylabel("removed target mass [mg/m]")
    ticks = sorted({s["speed"] for rec in doc["per_dx"].values() for s in rec["speeds"].values()
                    if s["speed"] in doc["speeds"]})
    for ax in axes:
        ax.set_xlabel("grain speed [m/s]")
        ax.set_xscale("log")
        ax.set_xticks(ticks, [f"{t:g}" for t in ticks], fontsize=8)
        ax.minorticks_off()
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    counts = sorted({len(s["offsets"]) for rec in doc["per_dx"].values() for s in rec["speeds"].values()})
    fig.suptitle(f"{doc['scene']}: mean over {' or '.join(map(str, counts))} grain offsets, 95 % interval of the "
                 "mean (grey: each offset)"
                 + ("" if doc["complete"] else "  [PARTIAL]"), fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def _interval(e: dict, scale: float = 1.0, fmt: str = "{:.3g}") -> str:
    lo, hi = e["ci95_low"] * scale, e["ci95_high"] * scale
    return f"{fmt.format(e['mean'] * scale)} [{fmt.format(lo)}, {fmt.format(hi)}]"


def _speed(v) -> str:
    return "—" if v is None else f"{v:g} m/s"


def markdown(doc: dict) -> str:
    """The tables of docs/validation.md's section, from results/removal.json: E (mean and 95 % interval over
    the offsets) per speed and dx, the threshold brackets and the movement with dx."""
    per_dx = doc["per_dx"]
    speeds = sorted({s["speed"] for rec in per_dx.values() for s in rec["speeds"].values()})
    head = "| speed [m/s] | " + " | ".join(f"dx {k[:-2]} µm (s/dx {v['side_over_dx']:.1f})"
                                            for k, v in per_dx.items()) + " |"
    lines = [head, "|---|" + "---|" * len(per_dx)]
    for v in speeds:
        cells = []
        for rec in per_dx.values():
            s = rec["speeds"].get(f"{v:g}")
            cells.append("—" if s is None else _interval(s["erosion_ratio"]) if s["erosion_ratio"]["mean"] > 0
                         else "0")
        lines.append(f"| {v:g} | " + " | ".join(cells) + " |")
    lines += ["", "| dx | no removal at | removal from | every offset removes from | particles |",
              "|---|---|---|---|---|"]
    for k, rec in per_dx.items():
        th = rec["threshold"]
        lo, hi = th["bracket"]
        lines.append(f"| {k[:-2]} µm | {_speed(lo)} | {_speed(hi)} | {_speed(th['lowest_all'])} | {rec['particles']} |")
    lines += ["", "| dx step | threshold | E(300) | E(600) |", "|---|---|---|---|"]
    for k, row in doc["movement"].items():
        t = row["threshold"]
        cells = [f"{100 * t['rel_change']:+.0f} % [{100 * t['low']:+.0f}, {100 * t['high']:+.0f}] ({t['verdict']})"]
        for key in ("E_300", "E_600"):
            e = row.get(key)
            cells.append("—" if e is None else f"{100 * e['rel_change']:+.0f} % [{100 * e['ci95_low']:+.0f}, "
                         f"{100 * e['ci95_high']:+.0f}] ({e['verdict']})")
        lines.append(f"| {k.replace('um', ' µm').replace('->', ' → ')} | " + " | ".join(cells) + " |")
    return "\n".join(lines)
