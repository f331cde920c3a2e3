"""Scene description: TOML schema, defaults and validation.

A scene file is TOML with SI units. Every key is checked: unknown keys are
rejected with a did-you-mean, numbers are range-checked, NaN/inf rejected;
the error names the dotted field, the value and the allowed range.

    [domain]          box and periodicity
    [discretisation]  particle spacing, smoothing length, kernel, precision
    [time]            end time, Courant number, snapshot count
    [numerics]        artificial viscosity, viscosity, gravity, neighbour list
    [[blocks]]        rectangles of particles (fluid or fixed wall)
    [[materials]]     optional scene-local materials (see materials.py)
    [case]            free numbers used by validation cases

Built-in scenes live in ``awj_jax/scenes/*.toml``; ``load_scene`` accepts a
built-in name or a path, and ``--set key.sub=value`` overrides.
"""

from __future__ import annotations

import dataclasses
from importlib import resources
from pathlib import Path
from typing import Literal

import tomllib

from awj_jax.materials import Material
from awj_jax.schema import ConfigError, apply_overrides, dumps_toml, load, spec, to_dict


@dataclasses.dataclass(frozen=True)
class DomainSpec:
    """Simulation box. Particles leaving it along a non-periodic axis become
    inactive (outflow)."""

    lower: tuple[float, float] = spec(doc="lower-left corner", units="m")
    upper: tuple[float, float] = spec(doc="upper-right corner", units="m")
    periodic_x: bool = spec(False, doc="periodic along x")
    periodic_y: bool = spec(False, doc="periodic along y")

    def validate(self):
        for axis in range(2):
            if not self.upper[axis] > self.lower[axis]:
                raise ConfigError(
                    f"upper[{axis}] = {self.upper[axis]} must be > lower[{axis}] = {self.lower[axis]}")

    @property
    def size(self) -> tuple[float, float]:
        return (self.upper[0] - self.lower[0], self.upper[1] - self.lower[1])


@dataclasses.dataclass(frozen=True)
class Discretisation:
    dx: float = spec(doc="initial particle spacing", units="m", min=0.0, min_exclusive=True)
    h_factor: float = spec(1.3, doc="smoothing length / particle spacing", min=0.8, max=3.0)
    kernel: Literal["cubic", "wendland"] = spec("cubic", doc="SPH kernel")
    precision: Literal["float32", "float64"] = spec("float32", doc="floating-point precision")


@dataclasses.dataclass(frozen=True)
class TimeSpec:
    t_end: float = spec(doc="end time", units="s", min=0.0, min_exclusive=True)
    cfl: float = spec(0.3, doc="Courant number", min=0.0, max=1.0, min_exclusive=True)
    force_factor: float = spec(0.25, doc="force criterion factor", min=0.0, max=1.0, min_exclusive=True)
    dt: float | None = spec(None, doc="fixed time step (default: adaptive)", units="s",
                            min=0.0, min_exclusive=True)
    max_steps: int | None = spec(None, doc="stop after this many steps", min=1)
    chunk_steps: int = spec(200, doc="steps per compiled chunk (checks, progress)", min=1,
                            max=1_000_000)
    snapshots: int = spec(10, doc="number of snapshots written over the run", min=0,
                          max=100_000)


@dataclasses.dataclass(frozen=True)
class Numerics:
    av_alpha: float = spec(1.0, doc="artificial viscosity alpha", min=0.0, max=10.0)
    av_beta: float = spec(1.0, doc="artificial viscosity beta", min=0.0, max=10.0)
    viscosity: bool = spec(False, doc="physical (Newtonian) viscosity, Morris et al. 1997")
    gravity: tuple[float, float] = spec((0.0, 0.0), doc="body acceleration", units="m/s^2")
    skin_factor: float = spec(0.15, doc="neighbour skin / kernel support", min=0.0, max=2.0)
    capacity_multiplier: float = spec(1.25, doc="neighbour list head-room", min=1.0, max=10.0)
    shifting: float = spec(0.0, doc="particle shifting coefficient D (Lind 2012; 0: off; "
                           "enclosed/periodic flows only)", min=0.0, max=2.0)
    density_diffusion: float = spec(0.0, doc="delta-SPH density diffusion coefficient "
                                    "(Molteni & Colagrossi 2009; 0: off, 0.1 typical)", min=0.0, max=1.0)
    density: Literal["continuity", "summation"] = spec(
        "continuity", doc="density from the continuity equation, or by kernel summation "
        "(enclosed/periodic flows; summation is wrong at free surfaces)")
    row_block: int = spec(-1, doc="rows per block of the pair passes (-1: auto = 4096 on CPU, all rows on "
                          "GPU/TPU; 0: all rows)", min=-1)
    sort_every_chunks: int = spec(4, doc="reorder particles by cell every k chunks (0: never)",
                                  min=0)


@dataclasses.dataclass(frozen=True)
class Block:
    """Rectangle filled with particles on the scene lattice (spacing dx,
    cell-centred on the domain's lower corner)."""

    material: str = spec(doc="material name")
    lower: tuple[float, float] = spec(doc="lower-left corner", units="m")
    upper: tuple[float, float] = spec(doc="upper-right corner", units="m")
    role: Literal["fluid", "wall"] = spec("fluid", doc="fluid: integrated; wall: fixed boundary")
    velocity: tuple[float, float] = spec((0.0, 0.0), doc="initial velocity", units="m/s")
    name: str = spec("", doc="label")

    def validate(self):
        for axis in range(2):
            if not self.upper[axis] > self.lower[axis]:
                raise ConfigError(
                    f"upper[{axis}] = {self.upper[axis]} must be > lower[{axis}] = {self.lower[axis]}")


@dataclasses.dataclass(frozen=True)
class Scene:
    name: str = spec(doc="scene name")
    domain: DomainSpec = spec(doc="simulation box")
    discretisation: Discretisation = spec(doc="spacing and kernel")
    time: TimeSpec = spec(doc="time control")
    blocks: tuple[Block, ...] = spec(doc="particle blocks")
    numerics: Numerics = spec(default_factory=Numerics, doc="numerical options")
    materials: tuple[Material, ...] = spec((), doc="scene-local materials")
    case: dict[str, float] = spec(default_factory=dict, doc="parameters of a validation case")
    description: str = spec("", doc="one-line description")

    def validate(self):
        if not self.blocks:
            raise ConfigError("blocks: at least one block is required")
        lo, hi = self.domain.lower, self.domain.upper
        for i, b in enumerate(self.blocks):
            for axis in range(2):
                if b.lower[axis] < lo[axis] - 1e-12 or b.upper[axis] > hi[axis] + 1e-12:
                    raise ConfigError(
                        f"blocks[{i}] ({b.name or b.material}) extends outside the domain "
                        f"along axis {axis}: [{b.lower[axis]}, {b.upper[axis]}] not within "
                        f"[{lo[axis]}, {hi[axis]}]")
        for i, a in enumerate(self.blocks):
            for k in range(i + 1, len(self.blocks)):
                b = self.blocks[k]
                if all(min(a.upper[d], b.upper[d]) - max(a.lower[d], b.lower[d]) > 1e-12
                       for d in range(2)):
                    raise ConfigError(f"blocks[{i}] and blocks[{k}] overlap")

    @property
    def h(self) -> float:
        return self.discretisation.h_factor * self.discretisation.dx


def builtin_scenes() -> dict[str, str]:
    """Map of built-in scene name -> one-line description."""
    out = {}
    for entry in sorted(resources.files("awj_jax.scenes").iterdir(), key=lambda p: p.name):
        if entry.name.endswith(".toml"):
            data = tomllib.loads(entry.read_text())
            out[entry.name[:-5]] = data.get("description", "")
    return out


def scene_text(name_or_path: str) -> str:
    """TOML text of a built-in scene name or a file path."""
    path = Path(name_or_path)
    if path.suffix == ".toml" or path.exists():
        if not path.exists():
            raise ConfigError(f"scene file {str(path)!r} does not exist")
        return path.read_text()
    entry = resources.files("awj_jax.scenes") / f"{name_or_path}.toml"
    if not entry.is_file():
        import difflib

        names = list(builtin_scenes())
        close = difflib.get_close_matches(name_or_path, names, n=1)
        hint = f"; did you mean {close[0]!r}?" if close else ""
        raise ConfigError(f"unknown scene {name_or_path!r}{hint} built-in scenes: {', '.join(names)}")
    return entry.read_text()


def parse_scene(text: str, overrides: list[str] | tuple[str, ...] = ()) -> Scene:
    """Validate TOML text (plus ``key=value`` overrides) into a :class:`Scene`."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"scene TOML does not parse: {exc}") from exc
    data = apply_overrides(data, list(overrides))
    return load(Scene, data)


def load_scene(name_or_path: str, overrides: list[str] | tuple[str, ...] = ()) -> tuple[Scene, str]:
    """Return (Scene, the TOML text as the user wrote it) for a name or a path."""
    text = scene_text(name_or_path)
    return parse_scene(text, overrides), text


def resolved_toml(scene: Scene) -> str:
    """The scene after defaults and overrides, as TOML."""
    return dumps_toml(to_dict(scene))
