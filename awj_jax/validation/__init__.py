"""Registry of validation cases: ``awj validate`` is where accuracy claims live.

Each case runs a scene, measures one metric, computes its reference
independently (closed form, Hugoniot, experiment), and returns a
:class:`CaseResult` that prints measured, reference and error.
"""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Callable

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

    @classmethod
    def compare(cls, case, metric, measured, reference, tolerance, **kw) -> CaseResult:
        rel = abs(measured / reference - 1.0) if reference != 0 else abs(measured)
        if not math.isfinite(rel):
            rel = math.inf
        return cls(case=case, metric=metric, measured=float(measured), reference=float(reference),
                   tolerance=float(tolerance), rel_error=float(rel), passed=bool(rel <= tolerance), **kw)

    def to_json(self) -> str:
        return json.dumps(dataclasses.asdict(self))

    def summary(self) -> str:
        status = "PASS" if self.passed else "FAIL"
        return (f"{status} {self.case}: {self.metric} measured {self.measured:.6g} {self.units}, "
                f"reference {self.reference:.6g} {self.units}, error {100 * self.rel_error:.2f} % "
                f"(tolerance {100 * self.tolerance:.1f} %); {self.particles} particles, "
                f"{self.steps} steps, {self.wall_s:.1f} s")


@dataclasses.dataclass(frozen=True)
class Case:
    name: str
    description: str
    run: Callable[[tuple[str, ...]], CaseResult]


def _registry() -> dict[str, Case]:
    from awj_jax.validation import taylor_green, water_hammer

    cases = [water_hammer.CASE, taylor_green.CASE]
    return {c.name: c for c in cases}


def list_cases() -> dict[str, str]:
    return {name: c.description for name, c in _registry().items()}


def run_case(name: str, overrides=()) -> CaseResult:
    reg = _registry()
    if name not in reg:
        import difflib

        close = difflib.get_close_matches(name, list(reg), n=1)
        hint = f"; did you mean {close[0]!r}?" if close else ""
        raise ConfigError(f"unknown validation case {name!r}{hint} cases: {', '.join(reg)}")
    return reg[name].run(tuple(overrides))


def markdown_table(results: list[CaseResult]) -> str:
    """The README's validation table, generated from results."""
    lines = ["| case | metric | measured | reference | error | tolerance | result | particles | steps |"
             " wall s |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for r in results:
        lines.append(
            f"| {r.case} | {r.metric} | {r.measured:.4g} {r.units} | {r.reference:.4g} {r.units} | "
            f"{100 * r.rel_error:.2f} % | {100 * r.tolerance:.0f} % | {'pass' if r.passed else 'FAIL'} | "
            f"{r.particles} | {r.steps} | {r.wall_s:.0f} |")
    return "\n".join(lines) + "\n"
