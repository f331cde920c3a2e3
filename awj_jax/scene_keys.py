"""Scene keys under their old names, readable for one release (JAX-free; :func:`awj_jax.config.parse_scene`
applies both functions before a scene is checked).

:data:`RENAMED_KEYS` maps (table, old key) to the new key: ``domain.symmetry_x`` / ``domain.symmetry_y`` are
``domain.mirror_x`` / ``domain.mirror_y`` (the model's ``mirror_x`` / ``mirror_y``). An old key in a scene file
(:func:`renamed_keys`) or a ``--set`` override (:func:`renamed_override`) is read as the new one, with a
one-line DeprecationWarning (:class:`~awj_jax.errors.AwjDeprecationWarning`, which ``awj`` prints) naming both.
"""

from __future__ import annotations

import warnings

from awj_jax.errors import AwjDeprecationWarning
from awj_jax.schema import ConfigError

# (table, old key) -> new key
RENAMED_KEYS = {("domain", "symmetry_x"): "mirror_x", ("domain", "symmetry_y"): "mirror_y"}


def _deprecated_key(table: str, old: str, new: str) -> None:
    warnings.warn(f"scene key {table}.{old} is deprecated: write {table}.{new} (the same setting)",
                  AwjDeprecationWarning, stacklevel=4)


def renamed_keys(data: dict) -> dict:
    """``data`` (a scene's parsed TOML) with the keys of :data:`RENAMED_KEYS` under their new names, a
    DeprecationWarning for each old one; a one-line ConfigError where a table holds both names of a key."""
    out = dict(data)
    for (table, old), new in RENAMED_KEYS.items():
        t = out.get(table)
        if isinstance(t, dict) and old in t:
            if new in t:
                raise ConfigError(f"{table}.{old} and {table}.{new} are one setting ({old} is its old name): "
                                  f"give {table}.{new} only")
            _deprecated_key(table, old, new)
            out[table] = {(new if k == old else k): v for k, v in t.items()}
    return out


def renamed_override(text: str) -> str:
    """A ``--set KEY=VALUE`` override with an old key of :data:`RENAMED_KEYS` under its new name (a
    DeprecationWarning); any other override unchanged."""
    key, sep, value = str(text).partition("=")
    for (table, old), new in RENAMED_KEYS.items():
        if sep and key.strip() == f"{table}.{old}":
            _deprecated_key(table, old, new)
            return f"{table}.{new}={value}"
    return text
