"""Scene TOML for tests, from one factory: a header and ``[[blocks]]``, and the patterns tests share.

Every builder returns TOML text (so a scene goes through the same validation as a user's file):

* :func:`scene_toml` (domain, discretisation, time, optional numerics) with :func:`block` tables;
* :func:`periodic_box_toml`: one block filling (part of) a doubly periodic box, a closed system;
* :func:`one_block_toml`: a single block (a bar, a plate) in a box;
* :func:`jet_on_plate_toml`: a water jet or slab moving down onto a solid plate, optionally on a clamp;
* :func:`jet_grains`: a ``[[grains]]`` group drawn at random in a jet block (for ``extra``).

Numbers are written with ``repr`` (``1.2e-4`` -> ``0.00012``: the same float).
"""

from __future__ import annotations


def _vec(v) -> str:
    return f"[{v[0]!r}, {v[1]!r}]"


def block(material, lower, upper, role=None, name=None, velocity=None) -> str:
    """One ``[[blocks]]`` table; ``lower``/``upper`` (2,) [m], ``velocity`` (2,) [m/s] (left out: at rest)."""
    lines = ["[[blocks]]"]
    if name is not None:
        lines.append(f'name = "{name}"')
    lines.append(f'material = "{material}"')
    if role is not None:
        lines.append(f'role = "{role}"')
    lines += [f"lower = {_vec(lower)}", f"upper = {_vec(upper)}"]
    if velocity is not None:
        lines.append(f"velocity = {_vec(velocity)}")
    return "\n".join(lines) + "\n"


def scene_toml(*blocks, lower, upper, dx, name="test", description=None, precision=None, t_end=1e-6,
               chunk_steps=None, snapshots=None, periodic_x=False, periodic_y=False, domain="", time="",
               numerics=None, extra="") -> str:
    """A scene of the ``blocks`` (:func:`block` texts) in the box [lower, upper] at spacing ``dx``.

    ``domain`` / ``time`` are extra lines of those tables (e.g. ``'geometry = "axisymmetric"'``; with
    ``lower = upper = None`` the domain table is ``domain`` alone),
    ``numerics`` the body of a ``[numerics]`` table (None: no table), ``extra`` text after the blocks
    (``[[grains]]``, ``[inflow]``, ...). Unset options are left to the scene's defaults.
    """
    out = [f'name = "{name}"']
    out += [f'description = "{description}"'] if description is not None else []
    out += ["[domain]"]
    out += [f"lower = {_vec(lower)}", f"upper = {_vec(upper)}"] if lower is not None else []
    out += ["periodic_x = true"] if periodic_x else []
    out += ["periodic_y = true"] if periodic_y else []
    out += [domain] if domain else []
    out += ["[discretisation]", f"dx = {dx!r}"]
    out += [f'precision = "{precision}"'] if precision is not None else []
    out += ["[time]", f"t_end = {t_end!r}"]
    out += [f"chunk_steps = {chunk_steps}"] if chunk_steps is not None else []
    out += [f"snapshots = {snapshots}"] if snapshots is not None else []
    out += [time] if time else []
    out += ["[numerics]", numerics] if numerics is not None else []
    return "\n".join(out) + "\n" + "".join(blocks) + extra


def periodic_box_toml(n=16, dx=1e-4, precision="float64", t_end=1e-6, extra="", material="water", role="fluid",
                      height=1.0, extra_blocks=""):
    """n x n particles of ``material`` in a doubly periodic box (a closed system).

    The block fills ``height`` of the box; ``extra`` goes before the blocks (e.g. a [numerics]
    table), ``extra_blocks`` after them.
    """
    L = n * dx
    return f"""
name = "box"
[domain]
lower = [0.0, 0.0]
upper = [{L}, {L}]
periodic_x = true
periodic_y = true
[discretisation]
dx = {dx}
precision = "{precision}"
[time]
t_end = {t_end}
chunk_steps = 50
snapshots = 0
{extra}
[[blocks]]
material = "{material}"
role = "{role}"
lower = [0.0, 0.0]
upper = [{L}, {L * height}]
{extra_blocks}
"""


def one_block_toml(material, block_lower, block_upper, *, lower, upper, dx, role="solid", velocity=None,
                   block_name=None, **scene):
    """A single block of ``material`` in the box [lower, upper]; ``scene``: :func:`scene_toml` options."""
    return scene_toml(block(material, block_lower, block_upper, role=role, name=block_name, velocity=velocity),
                      lower=lower, upper=upper, dx=dx, **scene)


def jet_on_plate_toml(*, plate, jet, speed, lower, upper, dx, plate_material="ti6al4v", plate_name="plate",
                      jet_name="jet", clamp=None, jet_first=True, **scene):
    """Water ``jet`` (lower, upper) moving down at ``speed`` [m/s] (None: at rest) onto a ``plate`` (lower, upper)
    of solid ``plate_material``, held by a clamp block ``clamp`` (lower, upper) of the same material if given
    (after the plate). ``jet_first``: the jet is blocks[0] (else the last block). ``scene``: :func:`scene_toml`
    options."""
    water = block("water", *jet, name=jet_name, velocity=None if speed is None else (0.0, -speed))
    solids = [block(plate_material, *plate, role="solid", name=plate_name)]
    if clamp is not None:
        solids.append(block(plate_material, *clamp, role="clamp", name="base"))
    blocks = [water, *solids] if jet_first else [*solids, water]
    return scene_toml(*blocks, lower=lower, upper=upper, dx=dx, **scene)


def jet_grains(size, *, count=None, concentration=None, seed=None, jet="jet", shape="triangle", layout="random"):
    """A ``[[grains]]`` group of ``shape`` grains of ``size`` [m] drawn (``layout``) in the block named ``jet``:
    ``count`` of them or a volume fraction ``concentration``, from ``seed`` (unset: the scene's defaults)."""
    lines = ["[[grains]]", f'shape = "{shape}"', f"size = {size!r}", f'layout = "{layout}"', f'jet = "{jet}"']
    lines += [f"count = {count}"] if count is not None else []
    lines += [f"concentration = {concentration!r}"] if concentration is not None else []
    lines += [f"seed = {seed}"] if seed is not None else []
    return "\n".join(lines) + "\n"


# scene-local materials that reuse library names for the other kind: "water" an elastic solid, "ti6al4v" a
# fluid (tests that post-processing classifies a material by what the scene says, not by its name)
SWAPPED_MATERIALS = """
[[materials]]
name = "water"
rho0 = 4430.0
eos = "linear"
c0 = 5000.0
strength = "elastic"
shear_modulus = 4.0e10
[[materials]]
name = "ti6al4v"
rho0 = 1000.0
eos = "tait"
c0 = 1480.0
"""
