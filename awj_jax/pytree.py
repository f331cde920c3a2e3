"""Frozen dataclasses registered as JAX pytrees.

``@pytree_dataclass`` makes a frozen dataclass whose fields are pytree leaves,
except fields declared with ``static_field()``: those are trace-time facts
(hashable Python values such as a kernel choice or a flag) that become part of
the compiled program rather than traced arrays.
"""

from __future__ import annotations

import dataclasses

import jax


def static_field(**kwargs):
    """A dataclass field that is pytree metadata (static under jit)."""
    metadata = dict(kwargs.pop("metadata", {}))
    metadata["static"] = True
    return dataclasses.field(metadata=metadata, **kwargs)


def pytree_dataclass(cls):
    """Decorate ``cls`` as a frozen dataclass and register it with JAX."""
    cls = dataclasses.dataclass(frozen=True)(cls)
    fields = dataclasses.fields(cls)
    meta = [f.name for f in fields if f.metadata.get("static", False)]
    data = [f.name for f in fields if not f.metadata.get("static", False)]
    return jax.tree_util.register_dataclass(cls, data_fields=data, meta_fields=meta)


def replace(obj, **changes):
    """``dataclasses.replace`` re-exported for pytree dataclasses."""
    return dataclasses.replace(obj, **changes)
