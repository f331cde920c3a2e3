"""The package's shape: every production module has a test file, and imports run one way (basic -> derived).

Both checks read the modules from disk when they run (``awj_jax/**/*.py``), so a module that is added,
moved or split is checked without editing this file, unless it needs a place in a table below.

Test files. A production module is every ``awj_jax/**/*.py`` except the ``__init__.py`` files (data-only
packages such as ``awj_jax/scenes`` and ``awj_jax/fits`` hold nothing else). Its test file is, by the naming rule,

    awj_jax/foo.py          -> tests/test_foo.py
    awj_jax/pkg/foo.py      -> tests/test_pkg_foo.py  or  tests/test_foo.py
    awj_jax/pkg/sub/foo.py  -> tests/test_pkg_sub_foo.py  or  tests/test_foo.py

or, for an existing test file with another name, the one :data:`TEST_FILE_OF` names. The test file must
also import the module (anywhere in the file, a name the module's package re-exports from it included; or,
for a module tested end to end, the :data:`DRIVEN_THROUGH` module that reaches it), so that a file of the
right name that tests something else does not count.

Layers. :data:`LAYERS` places each module on the project's order

    0 foundation -> 1 config -> 2 model and physics -> 3 scene -> 4 step -> 5 rollout -> 6 outputs
    -> 7 analysis and drivers -> 8 command line

and a module may import (at the top of the file or inside a function) modules of its own layer or lower
ones only. A module without an entry takes the entry of its nearest package (``awj_jax.physics.fluid`` ->
``awj_jax.physics``); a module with neither has to be placed. :data:`KNOWN_VIOLATIONS` lists the imports
against the order that are known and being fixed: a new one fails, and so does a listed one that is gone.
"""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "awj_jax"
TESTS = ROOT / "tests"

# Existing test files whose names do not follow the rule: module -> test file.
TEST_FILE_OF = {
    "awj_jax.abrasives.insert": "test_grains_scene.py",
    "awj_jax.abrasives.nodes": "test_abrasives_geometry.py",
    "awj_jax.abrasives.stream": "test_inflow.py",
    "awj_jax.connected": "test_kerf_connected.py",
    "awj_jax.scene_grains": "test_grains_scene.py",
    "awj_jax.fitting.command": "test_cli_fit.py",  # awj fit on the command line: its refusals and its outputs
    "awj_jax.fitting.data": "test_fitting.py",
    **{f"awj_jax.fem.{m}": "test_fem.py" for m in ("anvil", "bar", "driver", "element", "material", "mesh")},
    **{f"awj_jax.fem.{m}": "test_fem_indenter.py" for m in ("contact", "impact", "indenter", "target")},
    "awj_jax.crater_metrics": "test_fem_indenter.py",
    "awj_jax.fitting.fem_bar": "test_fitting.py",
    "awj_jax.fitting.optimise": "test_fitting.py",
    "awj_jax.fitting.problem": "test_fitting.py",
    "awj_jax.fitting.report": "test_fitting.py",
    "awj_jax.fitting.run": "test_fitting.py",
    "awj_jax.fitting.space": "test_fitting.py",
    "awj_jax.fitting.spec": "test_fitting.py",
    "awj_jax.fitting.uncertainty": "test_fitting.py",
    "awj_jax.observables": "test_differentiable.py",
    "awj_jax.physics.solid": "test_solid_step.py",
    "awj_jax.physics.pair_inputs": "test_fluid.py",
    "awj_jax.physics.force_correction": "test_solid_force_correction.py",
    "awj_jax.material_record": "test_kerf_history.py",
    "awj_jax.snapshot": "test_rollout.py",
    "awj_jax.plots.montecarlo": "test_montecarlo.py",  # the Monte Carlo figures, through montecarlo
    "awj_jax.xdmf": "test_io.py",
    "awj_jax.nonfinite": "test_rollout.py",
    "awj_jax.validation.jc_patch_driver": "test_validation_jc_patch.py",
    "awj_jax.validation.jc_reference": "test_validation_jc_patch.py",
    **{f"awj_jax.plots.{m}": "test_plots.py" for m in ("classify", "kerf", "layouts", "particles", "read", "style",
                                                      "write")},
    **{f"awj_jax.total_lagrangian.{m}": "test_total_lagrangian.py" for m in (
        "accelerations", "body", "constitutive", "integration", "reference_configuration")},
    "awj_jax.validation.elastic_wave": "test_validation_solids_1d.py",
    "awj_jax.validation.grain_impact": "test_validation_grains.py",
    "awj_jax.validation.grain_motion": "test_validation_grains.py",
    "awj_jax.validation.oscillating_plate": "test_validation_solids_elastic.py",
    "awj_jax.validation.rubber_rings": "test_validation_solids_elastic.py",
    "awj_jax.validation.taylor_bar": "test_validation_taylor.py",
    "awj_jax.validation.water_hammer": "test_validation_solids_1d.py",
    "awj_jax.validation.water_on_tc4": "test_validation_solids_1d.py",
}

# Modules whose test file drives them through another module (an end-to-end run) instead of importing them:
# module -> the module the test file imports, which must reach it through its own imports.
DRIVEN_THROUGH = {
    "awj_jax.plots.montecarlo": "awj_jax.montecarlo",
    "awj_jax.fitting.fem_bar": "awj_jax.fitting.problem",
    "awj_jax.fitting.optimise": "awj_jax.fitting.run",
    "awj_jax.fitting.report": "awj_jax.fitting.run",
    "awj_jax.fitting.uncertainty": "awj_jax.fitting.run",
    "awj_jax.physics.walls": "awj_jax.simulate",
    "awj_jax.physics.pair_inputs": "awj_jax.physics.fluid",
    "awj_jax.physics.force_correction": "awj_jax.integrate",  # the corrected force, through compute_rates
    "awj_jax.snapshot": "awj_jax.rollout",
    "awj_jax.nonfinite": "awj_jax.rollout",
    "awj_jax.validation.jc_patch": "awj_jax.validation",
    # the modules of a package whose tests use it as one (``from awj_jax import plots``; ``tl.run``)
    **{f"awj_jax.plots.{m}": "awj_jax.plots" for m in ("classify", "kerf", "layouts", "particles", "read", "style",
                                                      "write")},
    **{f"awj_jax.total_lagrangian.{m}": "awj_jax.total_lagrangian" for m in (
        "accelerations", "body", "constitutive", "integration", "reference_configuration")},
}

FOUNDATION, CONFIG, PHYSICS, SCENE, STEP, ROLLOUT, OUTPUTS, ANALYSIS, COMMAND_LINE = range(9)

LAYERS = {
    # 0 foundation: no physics and no scene; errors, containers, safe functions, file and EOS primitives
    "awj_jax": FOUNDATION,  # the package itself (__version__; rollout_fn is loaded lazily, not imported)
    "awj_jax.errors": FOUNDATION,
    "awj_jax.pytree": FOUNDATION,
    "awj_jax.safe_math": FOUNDATION,
    "awj_jax.atomic": FOUNDATION,
    "awj_jax.output_policy": FOUNDATION,  # whether a command may write each output: JAX-free
    "awj_jax.schema": FOUNDATION,
    "awj_jax.kernels": FOUNDATION,
    "awj_jax.eos": FOUNDATION,
    "awj_jax.compile_cache": FOUNDATION,
    "awj_jax.precision": FOUNDATION,  # the run's precision and the x64 switch it needs (scoped or at start)
    "awj_jax.profile": FOUNDATION,
    "awj_jax.connected": FOUNDATION,
    "awj_jax.crater_metrics": FOUNDATION,  # crater depth, diameter, pile-up, restitution: numpy only
    "awj_jax.convergence": FOUNDATION,  # observed order, GCI and paired ensemble differences: numpy only
    "awj_jax.scenes": FOUNDATION,  # data only
    "awj_jax.fits": FOUNDATION,  # data only
    # 1 config: what a scene file says, checked without JAX
    "awj_jax.materials": CONFIG,
    "awj_jax.config": CONFIG,
    "awj_jax.scene_keys": CONFIG,  # scene keys under their old names, read for one release: JAX-free
    "awj_jax.scene_checks": CONFIG,  # the checks across a scene's sections (inlet, total-Lagrangian): JAX-free
    "awj_jax.lattice": CONFIG,  # where a block's particles sit on the dx lattice: JAX-free, shared by config and scene
    "awj_jax.guards": CONFIG,  # the pre-run checks of a scene: JAX-free, so they stay with the config
    "awj_jax.material_record": CONFIG,  # the name and kind of each material in a run file: JAX-free
    "awj_jax.param_paths": CONFIG,  # the parameter-path grammar and its resolution in a scene config: JAX-free
    # 2 model and physics: the traced and static description of a scene, the state, the SPH terms, grains
    "awj_jax.material_table": PHYSICS,
    "awj_jax.params": PHYSICS,
    "awj_jax.model": PHYSICS,
    "awj_jax.neighbours": PHYSICS,
    "awj_jax.neighbour_build": PHYSICS,
    "awj_jax.state": PHYSICS,
    "awj_jax.physics": PHYSICS,
    "awj_jax.abrasives": PHYSICS,
    # 3 scene: a config turned into particles, model and parameters
    "awj_jax.scene": SCENE,
    "awj_jax.scene_grains": SCENE,  # the grains placed in a scene and its jet inlet
    "awj_jax.particle_rows": SCENE,  # the particles' host record while a scene is built
    # 4 step: one leap-frog step and the jet inlet it feeds
    "awj_jax.integrate": STEP,
    "awj_jax.inflow": STEP,
    "awj_jax.time_loop": STEP,  # the scan of steps that integrate, rollout and batch share
    # the total-Lagrangian solver: its own reference state, forces and leap-frog, and its body built from a scene
    "awj_jax.total_lagrangian": STEP,
    # the finite-element bar: its own mesh, Q4 element, material update, anvil and central-difference loop
    # (the time loop's t_end rule), for the validation cases, fits and benchmarks above it
    "awj_jax.fem": STEP,
    # 5 rollout: many steps, batches, gradients, and the checkpoint a rollout resumes from
    "awj_jax.rollout": ROLLOUT,
    "awj_jax.batch": ROLLOUT,
    "awj_jax.host_driver": ROLLOUT,  # the overflow-and-rerun loop and the stops that the runner and batch share
    "awj_jax.differentiable": ROLLOUT,
    "awj_jax.checkpoint": ROLLOUT,
    "awj_jax.snapshot": ROLLOUT,  # the fields a rollout writes of a state
    "awj_jax.nonfinite": ROLLOUT,  # the report a rollout gives of a state that went non-finite
    # 6 outputs: run files, what is measured on them, figures, Monte Carlo and erosion summaries
    "awj_jax.io": OUTPUTS,
    "awj_jax.xdmf": OUTPUTS,
    "awj_jax.simulate": OUTPUTS,  # a scene run to its run file (rollout + io.RunWriter)
    "awj_jax.kerf": OUTPUTS,
    "awj_jax.kerf_history": OUTPUTS,
    "awj_jax.observables": OUTPUTS,
    "awj_jax.plots": OUTPUTS,
    "awj_jax.montecarlo": OUTPUTS,
    "awj_jax.ensemble_ci": OUTPUTS,  # the --target-ci stopping rule, JAX-free (the flags are checked before JAX)
    "awj_jax.erosion": OUTPUTS,
    # 7 analysis and drivers
    "awj_jax.validation": ANALYSIS,
    "awj_jax.fitting": ANALYSIS,
    "awj_jax.montecarlo_dask": ANALYSIS,  # a Monte Carlo run spread over dask.distributed, one task per batch
    # 8 the command line may import anything
    "awj_jax.cli": COMMAND_LINE,
    "awj_jax.cli_commands": COMMAND_LINE,  # the bodies of awj validate, montecarlo, kerf and plot
}

# (importer, imported) pairs against the order, known and being fixed; each one says why.
KNOWN_VIOLATIONS: set[tuple[str, str]] = set()  # (module, imported module) pairs allowed for now: none


def modules() -> dict[str, Path]:
    """{dotted name: path} of every module of the package, the packages (``__init__.py``) included."""
    out = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        parts = path.relative_to(ROOT).with_suffix("").parts
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = path
    return out


def is_package(path: Path) -> bool:
    return path.name == "__init__.py"


def imported(path: Path, known: dict[str, Path], here: str = "") -> set[str]:
    """awj_jax modules that the file at ``path`` imports anywhere in it (module level and inside functions).

    ``from pkg import name`` imports the module ``pkg.name`` when there is one, else the package ``pkg``;
    a relative import is resolved from ``here``, the file's own dotted name.
    """
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names if a.name.split(".")[0] == "awj_jax"}
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:  # relative: from the importing file's package
                package = here.split(".")[:-node.level]
                base = ".".join(package + ([base] if base else []))
            if base.split(".")[0] != "awj_jax":
                continue
            for a in node.names:
                sub = f"{base}.{a.name}"
                out.add(sub if sub in known else base)
    return out


def layer_of(name: str) -> int | None:
    """The layer of module ``name``: its own entry, else its nearest package's (the root package excluded)."""
    parts = name.split(".")
    while len(parts) > 1:
        key = ".".join(parts)
        if key in LAYERS:
            return LAYERS[key]
        parts.pop()
    return LAYERS.get(name)


def rule_names(name: str) -> list[str]:
    """Test file names the naming rule accepts for module ``name`` (``awj_jax.a.b`` -> test_a_b.py, test_b.py)."""
    parts = name.split(".")[1:]
    return list(dict.fromkeys([f"test_{'_'.join(parts)}.py", f"test_{parts[-1]}.py"]))


def reexported(package: Path, known: dict[str, Path]) -> dict[str, str]:
    """{name: module} of the names a package's ``__init__.py`` imports from its modules."""
    out = {}
    for node in ast.walk(ast.parse(package.read_text(encoding="utf-8"))):
        if isinstance(node, ast.ImportFrom) and node.module in known:
            out |= {a.asname or a.name: node.module for a in node.names}
    return out


def reaches(start: str, name: str, known: dict[str, Path]) -> bool:
    """Module ``start`` imports ``name``, directly or through the modules it imports."""
    seen, todo = set(), [start]
    while todo:
        m = todo.pop()
        if m == name:
            return True
        if m in seen or m not in known:
            continue
        seen.add(m)
        todo += imported(known[m], known, m if not is_package(known[m]) else m + ".__init__")
    return False


def refers_to(test: Path, name: str, known: dict[str, Path]) -> bool:
    """The test file imports module ``name``, or a name its package re-exports from it, or the
    :data:`DRIVEN_THROUGH` module that reaches it."""
    mine = imported(test, known)
    if name in mine:
        return True
    if name in DRIVEN_THROUGH:
        return DRIVEN_THROUGH[name] in mine and reaches(DRIVEN_THROUGH[name], name, known)
    package = name.rsplit(".", 1)[0]
    if package not in known or not is_package(known[package]):
        return False
    names = reexported(known[package], known)
    for node in ast.walk(ast.parse(test.read_text(encoding="utf-8"))):
        if isinstance(node, ast.ImportFrom) and node.module == package:
            if any(names.get(a.name) == name for a in node.names):
                return True
    return False


def test_every_module_has_a_test_file_that_imports_it():
    known = modules()
    missing, unrelated = [], []
    for name, path in known.items():
        if is_package(path):
            continue
        candidates = [TEST_FILE_OF[name]] if name in TEST_FILE_OF else rule_names(name)
        found = [TESTS / c for c in candidates if (TESTS / c).exists()]
        if not found:
            missing.append(f"{path.relative_to(ROOT)}: no {' or '.join('tests/' + c for c in candidates)}")
        elif not any(refers_to(t, name, known) for t in found):
            unrelated.append(f"{path.relative_to(ROOT)}: {', '.join('tests/' + t.name for t in found)} "
                             f"does not import {name}")
    assert not missing and not unrelated, "\n".join(
        missing + unrelated + ["(write the test file, or name an existing one in TEST_FILE_OF)"])


def test_mapped_test_files_exist():
    """Every TEST_FILE_OF (DRIVEN_THROUGH) entry names a module on disk and an existing test file (a moved
    module needs its entry moved too)."""
    known = modules()
    stale = [f"{m} -> {t}" for m, t in TEST_FILE_OF.items() if m not in known or not (TESTS / t).exists()]
    stale += [f"{m} through {d}" for m, d in DRIVEN_THROUGH.items() if m not in known or d not in known]
    assert not stale, "TEST_FILE_OF / DRIVEN_THROUGH entries without a module or a test file: " + ", ".join(stale)


def violations() -> list[tuple[str, str, int, int]]:
    """(importer, imported, its layer, their layer) of each import of a higher layer."""
    known = modules()
    out = []
    for name, path in known.items():
        mine = layer_of(name)
        for target in sorted(imported(path, known, name if not is_package(path) else name + ".__init__")):
            theirs = layer_of(target)
            if mine is not None and theirs is not None and theirs > mine:
                out.append((name, target, mine, theirs))
    return out


def test_every_module_has_a_layer():
    unplaced = [f"{path.relative_to(ROOT)} ({name})" for name, path in modules().items() if layer_of(name) is None]
    assert not unplaced, "modules without a layer (add them to LAYERS): " + ", ".join(unplaced)


def test_imports_run_one_way():
    known = modules()
    new = [f"{known[a].relative_to(ROOT)} (layer {la}) imports {b} (layer {lb})"
           for a, b, la, lb in violations() if (a, b) not in KNOWN_VIOLATIONS]
    print("\n".join(new))
    assert not new, "imports against the layer order:\n" + "\n".join(new)


def test_known_violations_are_still_there():
    """A known violation that was fixed leaves KNOWN_VIOLATIONS, so that it cannot come back unnoticed."""
    seen = {(a, b) for a, b, _, _ in violations()}
    gone = sorted(KNOWN_VIOLATIONS - seen)
    assert not gone, f"fixed: remove {gone} from KNOWN_VIOLATIONS"


def test_the_import_reader_sees_function_level_and_relative_imports(tmp_path):
    """The reader itself: a function-level import, ``from pkg import module`` and a relative import count."""
    known = modules()
    src = tmp_path / "probe.py"
    src.write_text("import numpy\nfrom awj_jax import integrate\n"
                   "def f():\n    from awj_jax.scene import build\n    from . import fluid\n"
                   "    from .pairs import map_rows\n    from awj_jax import __version__\n")
    got = imported(src, known, "awj_jax.physics.probe")
    assert got == {"awj_jax.integrate", "awj_jax.scene", "awj_jax.physics.fluid", "awj_jax.physics.pairs",
                   "awj_jax"}
    assert layer_of("awj_jax.physics.fluid") == PHYSICS and layer_of("awj_jax.cli") == COMMAND_LINE
    assert rule_names("awj_jax.physics.pairs") == ["test_physics_pairs.py", "test_pairs.py"]
