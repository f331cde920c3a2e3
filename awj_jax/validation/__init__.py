"""Registry of validation cases: ``awj validate`` is where accuracy claims live.

Each case runs a scene, measures one metric, computes its reference
independently (closed form, Hugoniot, experiment), and returns a
:class:`CaseResult` that prints measured, reference and error.

A case is of one of two kinds (the table's "kind" column):

* verification: against an analytic solution, another code or a converged run, or a
  conservation law: is the equation solved right?
* validation: against an experiment: is it the right equation (and the right constants)? A
  model that misses an experiment is reported as such, not tuned away.
"""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Callable

import numpy as np

from awj_jax import atomic
from awj_jax.schema import ConfigError


@dataclasses.dataclass
class CaseResult:
    """Outcome of one validation case. ``rel_error`` = |measured/reference - 1|."""

    case: str
    metric: str
    measured: float
    reference: float
    tolerance: float
    rel_error: float
    passed: bool
    particles: int
    steps: int
    wall_s: float
    units: str = ""
    reference_source: str = ""
    details: dict = dataclasses.field(default_factory=dict)
    kind: str = "verification"  # or "validation" (module docstring); set from the Case by run_case

    @classmethod
    def compare(cls, case, metric, measured, reference, tolerance, **kw) -> CaseResult:
        rel = abs(measured / reference - 1.0) if reference != 0 else abs(measured)
        if not math.isfinite(rel):
            rel = math.inf
        return cls(case=case, metric=metric, measured=float(measured), reference=float(reference),
                   tolerance=float(tolerance), rel_error=float(rel), passed=bool(rel <= tolerance), **kw)

    def to_json(self) -> str:
        return json.dumps(dataclasses.asdict(self))

    @property
    def error_text(self) -> str:
        """The error as a percentage, or (reference 0: a drift) as a number."""
        return f"{self.rel_error:.1e}" if self.reference == 0 else f"{100 * self.rel_error:.2f} %"

    @property
    def tolerance_text(self) -> str:
        return f"{self.tolerance:.0e}" if self.reference == 0 else f"{100 * self.tolerance:.0f} %"

    def summary(self) -> str:
        status = "PASS" if self.passed else "FAIL"
        return (f"{status} {self.case}: {self.metric} measured {self.measured:.6g} {self.units}, "
                f"reference {self.reference:.6g} {self.units}, error {self.error_text} "
                f"(tolerance {self.tolerance_text}); {self.particles} particles, "
                f"{self.steps} steps, {self.wall_s:.1f} s")


KINDS = ("verification", "validation")


@dataclasses.dataclass(frozen=True)
class Case:
    name: str
    description: str
    run: Callable[[tuple[str, ...]], CaseResult]
    kind: str = "verification"
    precision: str = "float32"  # its scene's discretisation.precision (a --set may change it): run_case's scope

    def __post_init__(self):
        if self.kind not in KINDS:
            raise ValueError(f"case {self.name!r}: kind = {self.kind!r} must be one of {KINDS}")


def run_in_pieces(prep, state, nbrs, t_end: float, pieces: int):
    """Run a prepared scene to ``t_end`` in ``pieces`` equal stretches of time, for cases that look at
    the state along the way. Yields (state, RunResult of the stretch) after each; the stretches'
    steps, wall time and diagnostics are the run's, piece by piece. Each stretch is the runner's
    (:mod:`awj_jax.time_loop`'s t_end rule: its last step ends on its end time)."""
    for k in range(1, pieces + 1):
        res = prep.runner.run(state, nbrs, t_end * k / pieces)
        state, nbrs = res.state, res.nbrs
        yield state, res


def joined_diagnostics(results) -> dict:
    """The diagnostics of consecutive RunResults as one series per name."""
    rows = [r.diagnostics for r in results if r.diagnostics]
    return {k: np.concatenate([a[k] for a in rows]) for k in rows[0]}


# Every case as (name, module of awj_jax.validation, attribute): the registry is built from this table, so that
# the names are known without importing the case modules (which load JAX): an unknown name is refused at once.
CASES = (
    ("water-hammer", "water_hammer", "CASE"),
    ("taylor-green", "taylor_green", "CASE"),
    ("jc-uniaxial-strain", "jc_patch", "UNIAXIAL"),
    ("jc-simple-shear", "jc_patch", "SHEAR"),
    ("elastic-wave", "elastic_wave", "CASE"),
    ("water-on-tc4", "water_on_tc4", "CASE"),
    ("oscillating-plate", "oscillating_plate", "CASE"),
    ("rubber-rings", "rubber_rings", "CASE"),
    ("taylor-bar-cu-146", "taylor_bar", "CASE"),
    ("taylor-bar-cu-146-fem", "taylor_bar", "COPPER_FEM_CASE"),
    ("taylor-bar-cu-fit", "taylor_bar", "FIT_CASE"),
    ("taylor-bar-42crmo4-287", "taylor_bar", "STEEL_CASE"),
    ("grain-free-motion", "grain_motion", "FREE_MOTION"),
    ("grain-collision", "grain_motion", "COLLISION"),
    ("grain-impact-quasistatic", "grain_impact", "QUASISTATIC"),
    ("grain-impact-tc4", "grain_impact", "TC4"),
    ("cylinder-impact-tc4-fem", "indenter_impact", "CASE"),
)


def case_names() -> list[str]:
    """The case names, in table order, without importing any case module (no JAX)."""
    return [name for name, _, _ in CASES]


def check_case_name(name: str) -> str:
    """``name`` if it is a case, else a one-line ConfigError with a did-you-mean (no JAX)."""
    names = case_names()
    if name not in names:
        import difflib

        close = difflib.get_close_matches(name, names, n=1)
        hint = f"; did you mean {close[0]!r}?" if close else ""
        raise ConfigError(f"unknown validation case {name!r}{hint} cases: {', '.join(names)}")
    return name


def _registry() -> dict[str, Case]:
    import importlib

    from awj_jax.validation import (  # noqa: F401  (the modules of CASES, named for tests/test_structure.py)
        elastic_wave,
        grain_impact,
        grain_motion,
        indenter_impact,
        jc_patch,
        oscillating_plate,
        rubber_rings,
        taylor_bar,
        taylor_green,
        water_hammer,
        water_on_tc4,
    )

    cases = {}
    for name, module, attr in CASES:
        case = getattr(importlib.import_module(f"awj_jax.validation.{module}"), attr)
        if case.name != name:
            raise RuntimeError(f"awj_jax.validation.CASES: {module}.{attr} is case {case.name!r}, listed as {name!r}")
        cases[name] = case
    return cases


def list_cases() -> dict[str, str]:
    return {name: c.description for name, c in _registry().items()}


def run_case(name: str, overrides=()) -> CaseResult:
    """Run case ``name`` with ``overrides`` (``--set`` strings) in the precision its scene and the overrides
    ask for: a float64 case runs inside :func:`awj_jax.precision.scope` (JAX's x64 mode on for the case
    alone), so a case gives the same figures alone and in ``--all``, in any order."""
    from awj_jax import precision

    case = _registry()[check_case_name(name)]
    with precision.scope(precision.requested(overrides, case.precision)):
        result = case.run(tuple(overrides))
    result.kind = case.kind
    return result


def markdown_table(results: list[CaseResult]) -> str:
    """The README's validation table, generated from results."""
    lines = ["| case | kind | metric | measured | reference | error | tolerance | result | particles | steps |"
             " wall s |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in results:
        lines.append(
            f"| {r.case} | {r.kind} | {r.metric} | {r.measured:.4g} {r.units} | {r.reference:.4g} {r.units} | "
            f"{r.error_text} | {r.tolerance_text} | {'pass' if r.passed else 'FAIL'} | "
            f"{r.particles} | {r.steps} | {r.wall_s:.0f} |")
    return "\n".join(lines) + "\n"


RECORD_FIELDS = ("case", "metric", "measured", "reference", "tolerance", "rel_error", "passed", "particles", "steps",
                 "wall_s", "kind", "units", "details")  # a line of ``awj validate --json``


def read_records(path) -> list[CaseResult]:
    """The table's rows from the records of ``awj validate --json`` in the file ``path`` (one JSON object per
    line; a case's last record wins, so appending a rerun updates it), in the registry's order. Every
    registered case must have a record and every record a registered case: else a one-line ConfigError naming
    the file, the line or the case (no JAX)."""
    import json
    from pathlib import Path

    path = Path(path)
    try:
        lines = path.read_text(encoding="utf-8").splitlines()
    except (OSError, UnicodeDecodeError) as exc:
        why = getattr(exc, "strerror", None) or exc
        raise ConfigError(f"--table {path}: cannot read it ({exc.__class__.__name__}: {why}); give the JSON lines "
                          "of awj validate --json") from None
    names = case_names()
    last = {}
    for k, line in enumerate(lines, 1):
        if not line.strip():
            continue
        try:
            rec = json.loads(line)
        except json.JSONDecodeError as exc:
            raise ConfigError(f"--table {path}: line {k} is not JSON ({exc.msg}); each line is one record of "
                              "awj validate --json") from None
        missing = [f for f in RECORD_FIELDS if not isinstance(rec, dict) or f not in rec]
        if missing:
            raise ConfigError(f"--table {path}: line {k} lacks {', '.join(missing)}; each line is one record of "
                              "awj validate --json")
        if rec["case"] not in names:
            raise ConfigError(f"--table {path}: line {k} is case {rec['case']!r}, not a registered case ("
                              f"{', '.join(names)})")
        last[rec["case"]] = rec
    absent = [n for n in names if n not in last]
    if absent:
        raise ConfigError(f"--table {path}: no record of {', '.join(absent)}; add one with awj validate CASE --json "
                          f">> {path}")
    return [CaseResult(**{f: last[n][f] for f in RECORD_FIELDS}) for n in names]


BEGIN, END = "<!-- validation:begin -->", "<!-- validation:end -->"


def check_markdown(path) -> str | None:
    """Refuse (GuardError, one line) a ``--markdown`` target before any case runs: a folder, a dangling or
    looping link, an unwritable folder, a file that is not UTF-8 text, or an existing file without both
    markers (``BEGIN`` then ``END``): only the part between them is ever replaced. Returns the file's text,
    or None for a file that does not exist yet (it is created, holding the table alone)."""
    from awj_jax.output_policy import GuardError, check_folder, check_target

    path = check_target(path, "--markdown")
    check_folder(path, "--markdown")
    if not path.exists():
        return None
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise GuardError(f"--markdown {path} is not UTF-8 text ({exc.reason} at byte {exc.start}); give a "
                          "Markdown file") from None
    missing = [m for m in (BEGIN, END) if m not in text]
    if missing:
        have = {BEGIN: END, END: BEGIN}[missing[0]] if len(missing) == 1 else None
        found = f"it has {have} but not {missing[0]}" if have else f"it has neither {BEGIN} nor {END}"
        raise GuardError(f"--markdown {path}: {found}; only the part between the two markers is replaced: add "
                          "them where the table goes, or give a file that does not exist yet")
    if text.index(END) < text.index(BEGIN):
        raise GuardError(f"--markdown {path}: {END} comes before {BEGIN}; put the table's markers in order")
    return text


def write_markdown(path, results: list[CaseResult], command: str) -> None:
    """Write the results table to ``path`` between its ``<!-- validation:begin/end -->`` markers (the README),
    leaving the rest of the file as it is; a file that does not exist is created with the table alone. A file
    without both markers is refused (:func:`check_markdown`), never replaced."""
    from pathlib import Path

    path = Path(path)
    block = f"{BEGIN}\n_Generated by `{command}`._\n\n{markdown_table(results)}{END}"
    text = check_markdown(path)
    if text is None:
        atomic.write_text(path, block + "\n")
        return
    head, rest = text.split(BEGIN, 1)
    _, tail = rest.split(END, 1)
    atomic.write_text(path, head + block + tail)
