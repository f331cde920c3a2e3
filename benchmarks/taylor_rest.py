"""Is the SPH copper Taylor bar at rest at its end time? Which particles move, and why (issue 16 item 1).

The case ``taylor-bar-cu-146`` (:mod:`awj_jax.validation.taylor_bar`) is run at R0/dx = ``--ratios`` with
its own stepping, cut into chunks of ``RECORD_STEPS`` steps so that every particle (by pid) is recorded
along the run: x (N, 2), v (N, 2), rho, p, eps_p, S (N, 4). The run goes on ``--extra-us`` past the
scene's t_end (80 us) to see what the bar does next. At R0/dx = 6 the chunked run is the default run
(1638 steps, the same 27.95 m/s fastest particle as solid.json's taylor_resolution); at R0/dx = 15 a
different chunk length alone changes the step count (4248 against 4287) and the fastest particle
(the particle-scale state is chaotic: see ``end_state``).

What is measured (all float64 from the float32 state):

* ``history``: per record, KE / KE0, the bar's centre-of-mass velocity v_cm = sum m v / sum m and
  KE_cm / KE0 = M v_cm^2 / (2 KE0) (the rigid motion), the fastest particle in the lab frame and
  relative to v_cm, the lowest particle's height, the length (highest particle + dx/2, the case's rule:
  the height of the top above the anvil), the span (highest - lowest particle + dx: the length of a bar
  that has left the anvil) and the face
  diameter by three rules: the case's (``y < y_min + dx/2``), the particles of the initial bottom row
  (the Lagrangian impact face) and ``y < dx`` (the first cell above the anvil plane).
* ``anvil_force``: F_z = d(sum m v_z)/dt over 2 us windows [per unit bar mass, m/s^2]: the only external
  force is the anvil's mirror plane, so F_z < 0 means the anvil pulls the bar down (it holds tension).
* ``energy``: the volumetric elastic energy sum V p^2 / (2K) (K = rho0 c0^2, V = m / rho) and its
  particle-scale part sum V (p - <p>)^2 / (2K), <p> the Shepard kernel mean of p over the neighbours
  (cubic spline, support 2h, real neighbours only), each over KE0; the deviatoric elastic energy
  sum V S:S / (4G).
* ``end_state``: the ``--top`` fastest particles at t_end (pid, initial and final position in dx, v,
  |v - v_cm|, |v - <v>| with <v> the kernel mean velocity, rho / rho0, p, eps_p, real neighbours within
  2h, nearest neighbour distance) and the velocity and pressure noise by radius band.
* ``noise_onset``: where the particle-scale pressure energy first appears (the particles holding half of it).
* ``fem``: the finite-element bar of the same constants (``--fem-nr`` elements across R0, float64,
  unilateral anvil that it may leave) every 2 us: KE, v_cm, fastest node, fastest relative to v_cm,
  lift-off height, length, face.

Writes ``benchmarks/results/taylor_rest.json`` (``--out``, with machine_info and the load averages) and a
PNG of the end state coloured by speed with the v_cm histories (``--plot``).

    python benchmarks/taylor_rest.py                      # R0/dx = 6, default numerics, FEM nr = 6
    python benchmarks/taylor_rest.py --ratios 6 15 --variants default diffusion
    python benchmarks/taylor_rest.py --variants default anvil   # the one-sided anvil (domain.anvil_y)

Variants: ``default``; ``diffusion`` (density diffusion 0.1); ``anvil``: the anvil plane carries no
tension (``domain.anvil_y = true``, physics/stress_force.py), so the bar may leave it like the FEM bar.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

import numpy as np
from machine import machine_info

RESULTS = Path(__file__).resolve().parent / "results"
CASE = "taylor-bar-cu-146"
RECORD_STEPS = 10  # steps per recorded chunk
VARIANTS = {"default": [], "diffusion": ["numerics.density_diffusion=0.1"],
            "anvil": ["domain.anvil_y=true"],  # the one-sided (tension-free) anvil plane
            "anvil-diffusion": ["domain.anvil_y=true", "numerics.density_diffusion=0.1"]}


def load_average():
    try:
        return [round(v, 2) for v in os.getloadavg()]
    except OSError:
        return None


# ---------------------------------------------------------------------------------------------------------------
# Recording


def record(ratio: float, overrides: list[str], extra_s: float) -> dict:
    """Run the case's bar at dx = R0 / ratio to t_end + extra_s, recording every particle (sorted by pid)
    every RECORD_STEPS steps; the runner's cell sort is kept at its cadence (sort_every_chunks x chunk_steps)."""
    from awj_jax.config import load_scene
    from awj_jax.rollout import _sort
    from awj_jax.simulate import prepare

    scene, _ = load_scene(CASE)
    r0 = next(b.upper[0] - b.lower[0] for b in scene.blocks if b.role == "solid")
    dx = r0 / ratio
    scene, _ = load_scene(CASE, [f"discretisation.dx={dx!r}", *overrides])
    prep = prepare(scene)
    runner = prep.runner
    state, nbrs = prep.start()
    sort_every = max(1, scene.numerics.sort_every_chunks * scene.time.chunk_steps // RECORD_STEPS)
    keys = ("t", "x", "v", "rho", "p", "eps", "S")
    hist = {k: [] for k in keys}

    def take(s):
        p = s.particles
        order = np.argsort(np.asarray(p.pid))
        hist["t"].append(float(s.time))
        for k, a in (("x", p.x), ("v", p.v), ("rho", p.rho), ("p", p.p), ("eps", p.solid.eps_p), ("S", p.solid.S)):
            hist[k].append(np.asarray(a, dtype=np.float64)[order])

    take(state)
    diags, chunks, marks, t0 = [], 0, [], time.perf_counter()
    for t_end in (scene.time.t_end, scene.time.t_end + extra_s):
        while float(state.time) < t_end * (1 - 1e-6):
            before = int(state.step)
            state, nbrs, d = runner.run_chunk(state, nbrs, t_end, RECORD_STEPS)
            taken = int(state.step) - before
            diags.append({k: np.asarray(v, dtype=np.float64)[:taken] for k, v in d.items()})
            chunks += 1
            take(state)
            if chunks % sort_every == 0:
                state, nbrs = _sort(runner.search, state, nbrs)
        marks.append((len(hist["t"]) - 1, int(state.step)))
    p = state.particles
    order = np.argsort(np.asarray(p.pid))
    out = {k: np.asarray(v) for k, v in hist.items()}
    out.update(diag={k: np.concatenate([d[k] for d in diags]) for k in diags[0]},
               mass=np.asarray(p.mass, np.float64)[order], active=np.asarray(p.active)[order], dx=dx,
               h=scene.discretisation.h_factor * dx, i_end=marks[0][0], steps_to_t_end=marks[0][1],
               t_end=scene.time.t_end, wall_s=time.perf_counter() - t0, overrides=[f"discretisation.dx={dx!r}",
                                                                                    *overrides])
    return out


# ---------------------------------------------------------------------------------------------------------------
# Analysis (numpy, per record k)

K_COPPER = 8960.0 * 3940.0**2  # rho0 c0^2 [Pa]
G_COPPER = 124.0e9 / (2.0 * 1.34)  # E / (2 (1 + nu)) [Pa]
V0 = 146.0  # impact speed [m/s]


def kernel(r, h):
    """2D cubic spline W(r, h) (support 2h, sigma = 10 / (7 pi h^2))."""
    q = r / h
    w = np.where(q < 1.0, 1.0 - 1.5 * q**2 + 0.75 * q**3, np.where(q < 2.0, 0.25 * (2.0 - q) ** 3, 0.0))
    return 10.0 / (7.0 * np.pi * h * h) * w


def kernel_means(rec: dict, k: int):
    """(distances (N, N), Shepard kernel means of v (N, 2) and p (N,)) at record k, real neighbours only."""
    x, m, rho = rec["x"][k], rec["mass"], rec["rho"][k]
    d = np.linalg.norm(x[:, None] - x[None], axis=2)
    w = kernel(d, rec["h"]) * (m / rho)[None]
    norm = w.sum(1)
    return d, (w[..., None] * rec["v"][k][None]).sum(1) / norm[:, None], (w * rec["p"][k][None]).sum(1) / norm


def faces(rec: dict, k: int) -> dict:
    """Face diameter [mm] at record k by the case's rule and by two others (module docstring)."""
    x, dx = rec["x"][k], rec["dx"]
    row0 = rec["x"][0][:, 1] < dx
    lowest = x[:, 1] < x[:, 1].min() + 0.5 * dx
    first_cell = x[:, 1] < dx
    return {f"face_{name}_mm": 2e3 * (x[sel, 0].max() + 0.5 * dx) if sel.any() else None  # None: bar left y < dx
            for name, sel in (("case_rule", lowest), ("initial_bottom_row", row0), ("first_cell", first_cell))}


def history(rec: dict) -> list[dict]:
    m = rec["mass"]
    M, ke0 = m.sum(), 0.5 * m.sum() * V0**2
    rows = []
    for k in range(0, len(rec["t"]), 4):
        v, x = rec["v"][k], rec["x"][k]
        vcm = (m[:, None] * v).sum(0) / M
        speed = np.linalg.norm(v, axis=1)
        rows.append({"t_us": 1e6 * rec["t"][k], "kinetic_left": 0.5 * (m * speed**2).sum() / ke0,
                     "v_cm_z": vcm[1], "kinetic_cm_left": 0.5 * M * vcm[1] ** 2 / ke0, "max_speed": speed.max(),
                     "max_speed_rel_cm": np.linalg.norm(v - vcm, axis=1).max(), "y_min_dx": x[:, 1].min() / rec["dx"],
                     "length_mm": 1e3 * (x[:, 1].max() + 0.5 * rec["dx"]),
                     "span_mm": 1e3 * (x[:, 1].max() - x[:, 1].min() + rec["dx"]), **faces(rec, k)})
    return rows


def anvil_force(rec: dict, window: float = 2e-6) -> list[dict]:
    t, py = rec["diag"]["time"], rec["diag"]["py"]
    M = rec["mass"].sum()
    grid = np.arange(window, t[-1], window)
    mom = np.interp(grid, t, py)
    return [{"t_us": 1e6 * a, "force_per_mass": f, "v_cm_z": b / M}
            for a, f, b in zip(grid[1:], np.diff(mom) / window / M, mom[1:])]


def energy(rec: dict) -> list[dict]:
    m, ke0 = rec["mass"], 0.5 * rec["mass"].sum() * V0**2
    rows, n = [], len(rec["t"])
    for k in sorted(set(range(0, n, max(1, n // 16))) | {rec["i_end"], n - 1}):
        p, S = rec["p"][k], rec["S"][k]
        vol = m / rec["rho"][k]
        _, _, p_mean = kernel_means(rec, k)
        ss = S[:, 0] ** 2 + S[:, 1] ** 2 + S[:, 3] ** 2 + 2.0 * S[:, 2] ** 2
        rows.append({"t_us": 1e6 * rec["t"][k],
                     "internal_over_ke0": float(np.interp(rec["t"][k], rec["diag"]["time"],
                                                          rec["diag"]["internal"])) / ke0,
                     "volumetric_elastic_over_ke0": (vol * p**2).sum() / (2 * K_COPPER) / ke0,
                     "particle_scale_pressure_over_ke0": (vol * (p - p_mean) ** 2).sum() / (2 * K_COPPER) / ke0,
                     "deviatoric_elastic_over_ke0": (vol * ss).sum() / (4 * G_COPPER) / ke0,
                     "pressure_rms_GPa": np.sqrt((m * p**2).sum() / m.sum()) / 1e9,
                     "smoothed_pressure_rms_GPa": np.sqrt((m * p_mean**2).sum() / m.sum()) / 1e9,
                     "rho_over_rho0_min": rec["rho"][k].min() / 8960.0,
                     "rho_over_rho0_max": rec["rho"][k].max() / 8960.0})
    return rows


def noise_onset(rec: dict, threshold: float = 0.005) -> dict | None:
    """Where the particle-scale pressure energy first exceeds ``threshold`` KE0: the particles holding half."""
    m, ke0, dx = rec["mass"], 0.5 * rec["mass"].sum() * V0**2, rec["dx"]
    for k in range(len(rec["t"])):
        _, _, p_mean = kernel_means(rec, k)
        en = m / rec["rho"][k] * (rec["p"][k] - p_mean) ** 2 / (2 * K_COPPER)
        if en.sum() / ke0 < threshold:
            continue
        order = np.argsort(-en)
        half = order[:int(np.searchsorted(np.cumsum(en[order]) / en.sum(), 0.5)) + 1]
        x = rec["x"][k]
        return {"t_us": 1e6 * rec["t"][k], "particle_scale_over_ke0": en.sum() / ke0, "half_in_particles": len(half),
                "pids": half.tolist(), "r_dx": (x[half, 0] / dx).round(2).tolist(),
                "z_dx": (x[half, 1] / dx).round(2).tolist(),
                "initial_z_dx": (rec["x"][0][half, 1] / dx).round(2).tolist(),
                "eps_p": rec["eps"][k][half].round(2).tolist(),
                "p_GPa": (rec["p"][k][half] / 1e9).round(2).tolist(), "foot_radius_dx": x[x[:, 1] < dx, 0].max() / dx}
    return None


def end_state(rec: dict, top: int) -> dict:
    k, dx, h, m = rec["i_end"], rec["dx"], rec["h"], rec["mass"]
    x, v = rec["x"][k], rec["v"][k]
    vcm = (m[:, None] * v).sum(0) / m.sum()
    d, v_mean, p_mean = kernel_means(rec, k)
    speed, noise = np.linalg.norm(v, axis=1), np.linalg.norm(v - v_mean, axis=1)
    np.fill_diagonal(d, np.inf)
    rows = []
    for i in np.argsort(-speed)[:top]:
        s = np.linalg.norm(rec["v"][:, i], axis=1)
        rows.append({"pid": int(i), "x0_dx": (rec["x"][0][i] / dx).round(2).tolist(),
                     "x_dx": (x[i] / dx).round(3).tolist(),
                     "v": v[i].round(2).tolist(), "speed": speed[i], "speed_rel_cm": float(np.linalg.norm(v[i] - vcm)),
                     "speed_rel_kernel_mean": noise[i], "rho_over_rho0": rec["rho"][k][i] / 8960.0,
                     "p_GPa": rec["p"][k][i] / 1e9, "p_kernel_mean_GPa": p_mean[i] / 1e9, "eps_p": rec["eps"][k][i],
                     "neighbours_within_2h": int((d[i] < 2 * h).sum()), "nearest_dx": d[i].min() / dx,
                     "speed_history_every_40_steps": s[::4].round(1).tolist()})
    bands = []
    for lo, hi in ((0, 1), (1, 2), (2, 3), (3, 5), (5, 8), (8, 1e9)):
        sel = (x[:, 0] >= lo * dx) & (x[:, 0] < hi * dx)
        if sel.any():
            bands.append({"r_dx": [lo, min(hi, 1e3)], "particles": int(sel.sum()),
                          "velocity_noise_rms": float(np.sqrt((noise[sel] ** 2).mean())),
                          "velocity_noise_max": float(noise[sel].max()),
                          "pressure_rms_GPa": float(np.sqrt((rec["p"][k][sel] ** 2).mean()) / 1e9)})
    axis_col = x[:, 0] < dx
    return {"t_us": 1e6 * rec["t"][k], "v_cm": vcm.tolist(), "max_speed": speed.max(),
            "max_speed_rel_cm": float(np.linalg.norm(v - vcm, axis=1).max()),
            "mass_rms_velocity_noise": float(np.sqrt((m * noise**2).sum() / m.sum())),
            "particles_lost": int((~rec["active"]).sum()),
            "neighbours_within_2h_axis_column_median": float(np.median((d[axis_col] < 2 * h).sum(1))),
            "neighbours_within_2h_median": float(np.median((d < 2 * h).sum(1))),
            "fastest": rows, "by_radius": bands}


def first_time(rows: list[dict], key: str, above: float) -> float | None:
    """The first t_us of ``rows`` from which rows[key] stays above ``above`` (None: never)."""
    t = None
    for r in rows:
        if r[key] > above:
            t = r["t_us"] if t is None else t
        else:
            t = None
    return t


def at(rows: list[dict], key: str, t_us: float) -> float:
    """rows[key] interpolated at t_us."""
    return float(np.interp(t_us, [r["t_us"] for r in rows], [r[key] for r in rows]))


def summary(section: dict) -> dict:
    """The rest-state numbers of one run: v_cm, length and span at the end of the compression (55 us), at 69 us (the
    FEM bar's lift-off) and at t_end, the largest v_cm after 55 us, the lift-off time (the lowest particle stays
    above 0.6 dx, its resting height being dx/2) and when it leaves the plane's reach (above h), the face at
    t_end by the case's rule and the lowest anvil force after 55 us."""
    h, t_end = section["history"], section["end_state"]["t_us"]
    late = [r for r in h if r["t_us"] >= 55.0]
    k_end = min(range(len(h)), key=lambda k: abs(h[k]["t_us"] - t_end))
    forces = [r["force_per_mass"] for r in section["anvil_force"] if 55.0 <= r["t_us"]]
    return {"v_cm_55us": at(h, "v_cm_z", 55.0), "v_cm_69us": at(h, "v_cm_z", 69.0),
            "v_cm_t_end": section["end_state"]["v_cm"][1], "v_cm_max_after_55us": max(r["v_cm_z"] for r in late),
            "length_55us_mm": at(h, "length_mm", 55.0), "span_55us_mm": at(h, "span_mm", 55.0),
            "length_t_end_mm": h[k_end]["length_mm"], "length_last_mm": h[-1]["length_mm"],
            "span_t_end_mm": h[k_end]["span_mm"],
            "span_last_mm": h[-1]["span_mm"], "face_t_end_case_rule_mm": h[k_end]["face_case_rule_mm"],
            "lift_off_us": first_time(h, "y_min_dx", 0.6),
            "out_of_reach_us": first_time(h, "y_min_dx", 1.3),
            "min_anvil_force_per_mass_after_55us": min(forces) if forces else None,
            "max_speed_rel_cm_t_end": section["end_state"]["max_speed_rel_cm"]}


def analyse(rec: dict, top: int) -> dict:
    e = rec["diag"]["kinetic"] + rec["diag"]["internal"]
    i_end = np.searchsorted(rec["diag"]["time"], rec["t_end"] * (1 - 1e-6))
    return {"overrides": rec["overrides"], "particles": int(len(rec["mass"])), "dx_m": rec["dx"],
            "steps_to_t_end": rec["steps_to_t_end"], "wall_s": rec["wall_s"],
            "energy_error_to_t_end": float(np.abs(e[:i_end + 1] - e[0]).max() / e[0]),
            "end_state": end_state(rec, top), "noise_onset": noise_onset(rec), "energy": energy(rec),
            "history": history(rec), "anvil_force": anvil_force(rec)}


# ---------------------------------------------------------------------------------------------------------------
# Finite elements


def fem_history(nr: int, t_stop: float) -> dict:
    """The finite-element bar of the scene's constants every 2 us (module docstring)."""
    import jax

    from awj_jax import fem
    from awj_jax.config import load_scene
    from awj_jax.materials import resolve

    scene, _ = load_scene(CASE)
    (bar,) = [b for b in scene.blocks if b.role == "solid"]
    (mat,) = resolve([bar.material], scene.materials)
    radius, length = bar.upper[0] - bar.lower[0], bar.upper[1] - bar.lower[1]
    nz = round(nr * length / radius)
    rows, t0 = [], time.perf_counter()
    with jax.enable_x64(True):
        model, state, mesh = fem.build(mat, radius, length, -bar.velocity[1], nr, nz)
        ke0, mass = float(fem.kinetic_energy(model, state)), np.asarray(model.nodal_mass)
        for k in range(1, round(t_stop / 2e-6) + 1):
            state = fem.advance(model, state, 2e-6 * k)
            v, x = np.asarray(state.v), np.asarray(state.x)
            vcm = (mass[:, None] * v).sum(0) / mass.sum()
            L, D = fem.measure(state, mesh)
            rows.append({"t_us": 1e6 * float(state.t),
                         "kinetic_left": float(fem.kinetic_energy(model, state)) / ke0,
                         "v_cm_z": float(vcm[1]), "max_speed": float(np.linalg.norm(v, axis=1).max()),
                         "max_speed_rel_cm": float(np.linalg.norm(v - vcm, axis=1).max()),
                         "lift_off_mm": 1e3 * float(x[:, 1].min()), "length_mm": 1e3 * L, "face_mm": 1e3 * D})
    return {"elements_across": nr, "elements_along": nz, "wall_s": time.perf_counter() - t0, "history": rows}


# ---------------------------------------------------------------------------------------------------------------


def plot(rec: dict, section: dict, fem: dict | None, path: Path, others: list[dict] = ()) -> None:
    """The first run's end state and v_cm histories, with the v_cm of the ``others`` runs (sections)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    k, dx = rec["i_end"], rec["dx"]
    x, v = rec["x"][k], rec["v"][k]
    speed = np.linalg.norm(v, axis=1)
    fig, (a, b) = plt.subplots(1, 2, figsize=(11, 6), gridspec_kw={"width_ratios": [1, 1.6]})
    sc = a.scatter(1e3 * x[:, 0], 1e3 * x[:, 1], c=speed, s=max(4, 3000 / len(speed)), cmap="viridis")
    fig.colorbar(sc, ax=a, label="speed at t_end [m/s]")
    for r in section["end_state"]["fastest"][:3]:
        a.annotate(f"{r['speed']:.0f}", 1e3 * x[r["pid"]], color="red", fontsize=8)
    a.set_xlabel("r [mm]")
    a.set_ylabel("z [mm]")
    a.set_aspect("equal")
    a.set_title(f"R0/dx = {3.81e-3 / dx:.0f}, t = {1e6 * rec['t'][k]:.0f} us")
    h = section["history"]
    b.plot([r["t_us"] for r in h], [r["v_cm_z"] for r in h], label="SPH v_cm,z")
    b.plot([r["t_us"] for r in h], [r["max_speed_rel_cm"] for r in h], label="SPH max |v - v_cm|", lw=0.8)
    for o in others:
        b.plot([r["t_us"] for r in o["history"]], [r["v_cm_z"] for r in o["history"]],
               label=f"SPH v_cm,z {o['variant']} R0/dx {o['r0_over_dx']:g}")
    if fem is not None:
        f = fem["history"]
        b.plot([r["t_us"] for r in f], [r["v_cm_z"] for r in f], "--", label="FEM v_cm,z")
        b.plot([r["t_us"] for r in f], [r["max_speed_rel_cm"] for r in f], "--", lw=0.8, label="FEM max |v - v_cm|")
    b.axvline(1e6 * rec["t_end"], color="grey", lw=0.5)
    b.set_ylim(-20, 60)
    b.set_xlim(30, None)
    b.set_xlabel("t [us]")
    b.set_ylabel("m/s")
    b.legend(fontsize=8)
    b.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ratios", type=float, nargs="+", default=[6.0])
    ap.add_argument("--variants", nargs="+", default=["default"], choices=sorted(VARIANTS))
    ap.add_argument("--extra-us", type=float, default=40.0, help="run on this long past t_end [us]")
    ap.add_argument("--top", type=int, default=6)
    ap.add_argument("--fem-nr", type=int, default=6, help="finite elements across R0 (0: no FEM)")
    ap.add_argument("--note", default="")
    ap.add_argument("--out", default=str(RESULTS / "taylor_rest.json"))
    ap.add_argument("--plot", default=str(RESULTS / "taylor_rest.png"))
    args = ap.parse_args(argv)
    load0 = load_average()
    runs, first = [], None
    for variant in args.variants:
        for ratio in args.ratios:
            rec = record(ratio, VARIANTS[variant], 1e-6 * args.extra_us)
            section = {"variant": variant, "r0_over_dx": ratio, **analyse(rec, args.top)}
            section["summary"] = summary(section)
            runs.append(section)
            if first is None:
                first = (rec, section)
            es = section["end_state"]
            print(f"{variant} R0/dx {ratio:g}: {section['steps_to_t_end']} steps; t_end: v_cm {es['v_cm'][1]:.2f} m/s, "
                  f"max speed {es['max_speed']:.2f} (rel. v_cm {es['max_speed_rel_cm']:.2f}), noise rms "
                  f"{es['mass_rms_velocity_noise']:.2f} m/s; energy error {section['energy_error_to_t_end']:.2e}; "
                  f"{json.dumps(section['summary'], default=float)}", flush=True)
    fem = fem_history(args.fem_nr, float(first[0]["t"][-1])) if args.fem_nr > 0 else None
    if fem is not None:
        f = fem["history"]
        fem["summary"] = {"lift_off_us": first_time(f, "lift_off_mm", 0.0), "v_cm_69us": at(f, "v_cm_z", 69.0),
                          "v_cm_t_end": at(f, "v_cm_z", 80.0), "length_55us_mm": at(f, "length_mm", 55.0),
                          "length_t_end_mm": at(f, "length_mm", 80.0), "face_t_end_mm": at(f, "face_mm", 80.0)}
        print(f"FEM: {json.dumps(fem['summary'])}")
    report = {"machine": machine_info(), "note": args.note, "load_average_before": load0,
              "load_average_after": load_average(), "case": CASE, "record_steps": RECORD_STEPS,
              "variants": {k: VARIANTS[k] for k in args.variants}, "runs": runs, "fem": fem}
    Path(args.out).write_text(json.dumps(report, indent=1, default=float) + "\n")
    if args.plot:
        plot(*first, fem, Path(args.plot), [r for r in runs if r is not first[1]])
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
