"""The arrays a scene builds into, for a bitwise comparison of two versions of the code.

``dump`` builds each scene (``awj_jax.scene.build``) with the ``awj_jax`` on the Python path and writes every
array of its particles, rigid bodies, parameters and host records (area, block, group) to one ``.npz``, with
the model's repr; ``compare`` says, array by array, whether two dumps are bitwise equal. To compare a change
against ``main``, dump with a checkout of ``main`` on ``PYTHONPATH`` and again with the change:

    git worktree add /tmp/awj-main main
    PYTHONPATH=/tmp/awj-main python benchmarks/built_arrays.py dump --out main.npz
    python benchmarks/built_arrays.py dump --out change.npz
    python benchmarks/built_arrays.py compare main.npz change.npz

Default scenes: cutting, paper-random, taylor-bar-cu-146, grain-impact-tc4, water-jet,
cylinder-impact-tc4-fem. Exit status 1 when any array differs.
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

SCENES = ("cutting", "paper-random", "taylor-bar-cu-146", "grain-impact-tc4", "water-jet", "cylinder-impact-tc4-fem")


def arrays(scene_name: str) -> dict[str, np.ndarray]:
    """{scene/path: array} of everything ``build`` returns for the built-in scene ``scene_name``."""
    import jax

    from awj_jax.config import load_scene
    from awj_jax.scene import build

    built = build(load_scene(scene_name)[0])
    out = {}
    for part, tree in (("particles", built.particles), ("bodies", built.bodies), ("params", built.params)):
        for path, leaf in jax.tree_util.tree_leaves_with_path(tree):
            out[f"{scene_name}/{part}{jax.tree_util.keystr(path)}"] = np.asarray(leaf)
    for name in ("area", "block", "group"):
        value = getattr(built, name)
        if value is not None:
            out[f"{scene_name}/{name}"] = np.asarray(value)
    out[f"{scene_name}/model"] = np.asarray(repr(built.model))
    out[f"{scene_name}/origin"] = np.asarray(built.origin)
    return out


def compare(a: dict, b: dict) -> list[str]:
    """The keys whose arrays differ (dtype, shape or any bit), or are in one dump only."""
    bad = sorted(set(a) ^ set(b))
    for k in sorted(set(a) & set(b)):
        x, y = a[k], b[k]
        if x.dtype != y.dtype or x.shape != y.shape:
            bad.append(k)
        elif x.dtype.kind in "fc":
            if x.tobytes() != y.tobytes():
                bad.append(k)
        elif not np.array_equal(x, y):
            bad.append(k)
    return bad


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="command", required=True)
    d = sub.add_parser("dump")
    d.add_argument("scenes", nargs="*", default=list(SCENES))
    d.add_argument("--out", required=True)
    c = sub.add_parser("compare")
    c.add_argument("a")
    c.add_argument("b")
    args = ap.parse_args(argv)
    if args.command == "dump":
        out = {}
        for name in args.scenes:
            out.update(arrays(name))
            print(f"{name}: {sum(1 for k in out if k.startswith(name + '/'))} arrays", flush=True)
        np.savez(args.out, **out)
        print(f"wrote {args.out}")
        return 0
    try:
        a, b = dict(np.load(args.a)), dict(np.load(args.b))
    except OSError as exc:
        raise SystemExit(f"built_arrays.py: cannot read a dump: {exc}") from None
    bad = compare(a, b)
    scenes = sorted({k.split("/")[0] for k in a})
    for name in scenes:
        keys = [k for k in a if k.startswith(name + "/")]
        diff = [k for k in bad if k.startswith(name + "/")]
        print(f"{name}: {len(keys) - len(diff)} of {len(keys)} arrays bitwise equal"
              + (f"; differ: {diff}" if diff else ""))
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
