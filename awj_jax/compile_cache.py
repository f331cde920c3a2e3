"""XLA's persistent compilation cache for the command line: a second ``awj run`` of a scene skips compiling.

Compiled programs are stored under ``$AWJ_COMPILE_CACHE`` (default ``~/.cache/awj_jax/xla``) keyed by
the program itself, so a changed scene or code compiles afresh and an unchanged one loads in a moment.
``AWJ_COMPILE_CACHE=off`` turns it off. Every program is stored, however short its compilation
(MIN_COMPILE_S): an ``awj run`` compiles a few hundred small programs beside its chunk, and with JAX's
usual one-second floor they were compiled again on every run (a short ``cutting`` run: 38.5 s the second
time with the floor, 25.6 s without, the first run 61 s; its cache 1.8 MB). The command line enables the
cache before it imports the modules that compile: importing jax-md runs a hundred-odd one-operation
programs (its predefined rigid shapes), and those compiled before the cache is set were compiled afresh
on every run. This sets JAX's process-wide configuration: the command line calls it, the library never does.
"""

from __future__ import annotations

import os
from pathlib import Path

ENV = "AWJ_COMPILE_CACHE"
MIN_COMPILE_S = 0.0  # store programs that took at least this long to compile (module docstring)


def enable() -> Path | None:
    """Point JAX's persistent compilation cache at the cache folder; returns it (None when off or unwritable)."""
    where = os.environ.get(ENV, "")
    if where.lower() in ("off", "0", "no", "false"):
        return None
    path = Path(where).expanduser() if where else Path.home() / ".cache" / "awj_jax" / "xla"
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError:
        return None
    if not os.access(path, os.W_OK):
        return None
    import jax

    jax.config.update("jax_compilation_cache_dir", str(path))
    jax.config.update("jax_persistent_cache_min_compile_time_secs", MIN_COMPILE_S)
    return path
