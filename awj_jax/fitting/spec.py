"""The FIT.toml schema: what to fit, to which data, how.

    name        fit name (output files fits/<name>.h5 / .json / _*.png): a safe file name (output_policy)
    scene       built-in scene name or a TOML path (relative to the FIT.toml)
    set         scene overrides, as ``awj run --set``
    optimizer   'lbfgs' (optax.lbfgs with a zoom line search) or 'adam'
    [[parameters]]   path (awj_jax.params), lower, upper, scale ('log' or 'linear'), initial, prior,
                     prior_sigma, prior_source (required with a prior)
    [[experiments]]  name, params (parameter paths set for this experiment only, e.g. its impact speed),
                     [[experiments.data]]: observable, value or csv, units, sigma, weight
    [[predictions]]  name, params, [[predictions.observables]]: observable (a scalar), at, units, label:
                     held out, predicted at the fitted constants with their propagated sigma

Every value is SI unless its ``units`` say otherwise (data only). The parameters move in a bounded
coordinate u (space.py): the optimiser never leaves [lower, upper].
"""

from __future__ import annotations

import dataclasses
import tomllib
from pathlib import Path
from typing import Literal

from awj_jax.output_policy import safe_name
from awj_jax.schema import ConfigError, apply_overrides, check_bom, load, spec

OBSERVABLES = ("bar_length", "bar_face_diameter", "bar_diameter_at", "bar_radius", "bar_radius_smooth",
               "surface_profile", "crater_depth", "eroded_mass")
PROFILE_OBSERVABLES = ("bar_radius", "bar_radius_smooth", "surface_profile")
_KIND = {"eroded_mass": "mass per length"}  # every other observable is a length
NO_SEEDS = ("--scheduler spreads the members of an ensemble fit over a cluster, and this fit has no seeds: give "
            "FIT.toml seeds = [...] (its grain layouts), or run it without --scheduler")  # (awj_jax.fitting.cluster)


@dataclasses.dataclass(frozen=True)
class Parameter:
    """One fitted parameter."""

    path: str = spec(doc="parameter path, e.g. materials.copper-ofhc.jc_a (see awj_jax/params.py)")
    lower: float = spec(doc="lower bound (SI)")
    upper: float = spec(doc="upper bound (SI)")
    scale: Literal["log", "linear"] = spec("log", doc="fit in log(value) or in value")
    initial: float | None = spec(None, doc="start value (default: the scene's)")
    prior: float | None = spec(None, doc="prior mean of a Gaussian prior (default: none)")
    prior_sigma: float | None = spec(None, doc="prior standard deviation, relative to the prior mean for "
                                     "scale = 'log', absolute otherwise", min=0.0, min_exclusive=True)
    prior_source: str = spec("", doc="where the prior comes from (a reference, another fit): required with a "
                             "prior, reported with the result")

    def validate(self):
        if not self.upper > self.lower:
            raise ConfigError(f"parameter {self.path!r}: upper = {self.upper} must be > lower = {self.lower}")
        if self.scale == "log" and not self.lower > 0.0:
            raise ConfigError(f"parameter {self.path!r}: scale = 'log' needs lower > 0 (got {self.lower}); use "
                              "scale = 'linear'")
        if self.initial is not None and not self.lower < self.initial < self.upper:
            raise ConfigError(f"parameter {self.path!r}: initial = {self.initial} must lie strictly inside "
                              f"({self.lower}, {self.upper})")
        if self.scale == "log" and self.prior is not None and not self.prior > 0.0:
            raise ConfigError(f"parameter {self.path!r}: scale = 'log' needs prior > 0 (got {self.prior}); use "
                              "scale = 'linear'")
        if (self.prior is None) != (self.prior_sigma is None):
            raise ConfigError(f"parameter {self.path!r}: give both prior and prior_sigma, or neither")
        if self.prior is not None and not self.prior_source.strip():
            raise ConfigError(f"parameter {self.path!r}: a prior needs prior_source (where its value and sigma "
                              "come from: a reference, another fit)")
        if self.prior is None and self.prior_source:
            raise ConfigError(f"parameter {self.path!r}: prior_source goes with a prior (prior, prior_sigma)")


@dataclasses.dataclass(frozen=True)
class Datum:
    """One measured quantity: a scalar ``value`` or a profile in a ``csv`` file (two columns with units)."""

    observable: Literal["bar_length", "bar_face_diameter", "bar_diameter_at", "bar_radius", "bar_radius_smooth",
                        "surface_profile", "crater_depth", "eroded_mass"] = spec(doc="what the simulation predicts")
    sigma: float = spec(doc="measurement standard deviation, in ``units``", min=0.0, min_exclusive=True)
    value: float | None = spec(None, doc="measured value of a scalar observable, in ``units``")
    at: float | None = spec(None, doc="height above the anvil of bar_diameter_at, in ``units``")
    csv: str = spec("", doc="CSV file of a profile (relative to the FIT.toml): two columns, coordinate and "
                    "value, units in the header, e.g. 'z [mm],r [mm]'")
    units: str = spec("m", doc="units of ``value`` and ``sigma`` (m, mm, um; kg/m for eroded_mass)")
    weight: float = spec(1.0, doc="weight of this datum in the loss", min=0.0, min_exclusive=True)
    label: str = spec("", doc="label in the report")

    def validate(self):
        profile = self.observable in PROFILE_OBSERVABLES
        if profile and not self.csv:
            raise ConfigError(f"observable = {self.observable!r} is a profile: give csv = the measured file")
        if profile and self.value is not None:
            raise ConfigError(f"observable = {self.observable!r} is a profile: give csv, not value")
        if not profile and self.value is None:
            raise ConfigError(f"observable = {self.observable!r} is a scalar: give value (and units)")
        if not profile and self.csv:
            raise ConfigError(f"observable = {self.observable!r} is a scalar: give value, not csv")
        if (self.observable == "bar_diameter_at") != (self.at is not None):
            raise ConfigError("at (a height) goes with observable = 'bar_diameter_at', and only with it")

    @property
    def kind(self) -> str:
        return _KIND.get(self.observable, "length")


@dataclasses.dataclass(frozen=True)
class Experiment:
    """One experiment: the scene with some parameters set (``params``), and what was measured."""

    name: str = spec(doc="experiment name")
    params: dict[str, float] = spec(default_factory=dict, doc="parameter paths set for this experiment, e.g. "
                                    "{\"blocks.bar.velocity[1]\" = -130.0}")
    data: tuple[Datum, ...] = spec((), doc="measured data")

    def validate(self):
        if not self.data:
            raise ConfigError(f"experiment {self.name!r} has no data")


@dataclasses.dataclass(frozen=True)
class Predicted:
    """One quantity predicted after the fit, with its uncertainty (no measurement): a scalar observable."""

    observable: Literal["bar_length", "bar_face_diameter", "bar_diameter_at", "crater_depth",
                        "eroded_mass"] = spec(doc="what the simulation predicts (a scalar observable)")
    at: float | None = spec(None, doc="height above the anvil of bar_diameter_at, in ``units``")
    units: str = spec("m", doc="units of ``at`` (m, mm, um)")
    label: str = spec("", doc="label in the report")

    def validate(self):
        if (self.observable == "bar_diameter_at") != (self.at is not None):
            raise ConfigError("at (a height) goes with observable = 'bar_diameter_at', and only with it")

    @property
    def kind(self) -> str:
        return _KIND.get(self.observable, "length")


@dataclasses.dataclass(frozen=True)
class Prediction:
    """A held-out prediction: the scene with some parameters set (like an experiment), evaluated at the fitted
    constants with the covariance propagated to it, and no data."""

    name: str = spec(doc="prediction name")
    params: dict[str, float] = spec(default_factory=dict, doc="parameter paths set for this prediction, e.g. "
                                    "{\"blocks.bar.velocity[1]\" = -175.0}")
    observables: tuple[Predicted, ...] = spec((), doc="what is predicted")

    def validate(self):
        if not self.observables:
            raise ConfigError(f"prediction {self.name!r} has no observables")


@dataclasses.dataclass(frozen=True)
class FitSpec:
    name: str = spec(doc="fit name")
    scene: str = spec(doc="built-in scene name or TOML path (relative to the FIT.toml)")
    set: tuple[str, ...] = spec((), doc="scene overrides KEY=VALUE")
    t_end: float | None = spec(None, doc="end time (default: the scene's)", units="s", min=0.0, min_exclusive=True)
    optimizer: Literal["lbfgs", "adam"] = spec("lbfgs", doc="optax optimiser")
    iterations: int = spec(30, doc="optimiser iterations (at most)", min=1, max=10_000)
    learning_rate: float = spec(0.05, doc="Adam step in the bounded coordinate u", min=0.0, min_exclusive=True)
    tolerance: float = spec(1e-8, doc="stop when the gradient norm in u falls below this", min=0.0)
    checkpoint: Literal["nested", "step", "none"] = spec("nested", doc="rematerialisation of the reverse pass")
    solver: Literal["sph", "fem"] = spec("sph", doc="what predicts: the scene's SPH, or (Taylor bars) the "
                                         "axisymmetric finite-element bar of the scene's bar")
    fem_elements: int = spec(6, doc="finite-element bar: elements across the radius", min=2, max=64)
    seeds: tuple[int, ...] = spec((), doc="PRNG seeds of the scene's random grain layouts: when given, every "
                                  "prediction is the mean over these members (a vmapped ensemble), fitted to an "
                                  "ensemble-mean measurement", min=0)
    parameters: tuple[Parameter, ...] = spec((), doc="fitted parameters")
    experiments: tuple[Experiment, ...] = spec((), doc="experiments and their data")
    predictions: tuple[Prediction, ...] = spec((), doc="held-out predictions: evaluated after the fit at the "
                                               "fitted constants, with their propagated sigma")
    description: str = spec("", doc="one line")

    def validate(self):
        safe_name(self.name, "name")  # it names the output files: fits/<name>.h5, ...
        if not self.parameters:
            raise ConfigError("a fit needs at least one [[parameters]] table")
        if not self.experiments:
            raise ConfigError("a fit needs at least one [[experiments]] table")
        if self.seeds and self.solver != "sph":
            raise ConfigError("seeds (an ensemble of grain layouts) need solver = 'sph'")
        paths = [p.path for p in self.parameters]
        if len(set(paths)) != len(paths):
            raise ConfigError(f"parameters: a path is listed twice ({paths})")
        for what, entries in (("experiment", self.experiments), ("prediction", self.predictions)):
            for e in entries:
                both = set(e.params) & set(paths)
                if both:
                    raise ConfigError(f"{what} {e.name!r} sets {sorted(both)}, which is also fitted")


def load_fit(path: str | Path, overrides=()) -> tuple[FitSpec, Path]:
    """(FitSpec, the folder relative paths refer to) of a FIT.toml file or a built-in fit name."""
    from importlib import resources

    p = Path(path)
    if p.suffix != ".toml" and not p.exists():
        entry = resources.files("awj_jax.fits") / f"{path}.toml"
        if not entry.is_file():
            names = sorted(e.name[:-5] for e in resources.files("awj_jax.fits").iterdir() if e.name.endswith(".toml"))
            raise ConfigError(f"unknown fit {str(path)!r}: not a file, and built-in fits are {', '.join(names)}")
        p = Path(str(entry))
    if p.is_dir():
        raise ConfigError(f"fit file {str(p)!r} is a folder; give a FIT.toml file or a built-in fit name")
    if not p.is_file():
        raise ConfigError(f"fit file {str(p)!r} does not exist")
    try:
        text = p.read_bytes().decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ConfigError(f"fit file {str(p)!r} is not UTF-8 text ({exc.reason} at byte {exc.start}); save it as "
                          "UTF-8 TOML") from None
    except OSError as exc:
        raise ConfigError(f"fit file {str(p)!r} cannot be read: {exc.strerror or exc}") from None
    try:
        data = tomllib.loads(check_bom(text, f"fit file {str(p)!r}"))
    except ValueError as exc:  # TOMLDecodeError, or an integer of more than 4300 digits
        if isinstance(exc, ConfigError):
            raise
        raise ConfigError(f"fit file {str(p)!r} is not valid TOML: {exc}") from None
    data = apply_overrides(data, list(overrides))
    return load(FitSpec, data), p.parent
