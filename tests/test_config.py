"""Bad scene input is rejected with an error naming the field and the allowed range."""

import pytest
from helpers import periodic_box_toml

from awj_jax.config import builtin_scenes, load_scene, parse_scene
from awj_jax.schema import ConfigError

GOOD = periodic_box_toml()


def test_builtin_scenes_all_load():
    names = builtin_scenes()
    assert {"water-jet", "water-hammer", "taylor-green"} <= set(names)
    for name in names:
        scene, text = load_scene(name)
        assert scene.name == name and text


def test_negative_density_in_material():
    text = GOOD + '\n[[materials]]\nname = "water"\nrho0 = -1000.0\neos = "linear"\nc0 = 100.0\n'
    with pytest.raises(ConfigError, match=r"materials\[0\]\.rho0 = -1000.0 .*must be > 0"):
        parse_scene(text)


@pytest.mark.parametrize("override, pattern", [
    ("discretisation.dx=0.0", r"discretisation\.dx = 0\.0 .*must be > 0"),
    ("discretisation.dx=-1e-5", r"discretisation\.dx = -1e-05 .*must be > 0"),
    ("discretisation.h_factor=0.0", r"discretisation\.h_factor = 0\.0 .*must be >= 0\.8"),
    ("time.cfl=1.5", r"time\.cfl = 1\.5 .*out of range.*<= 1\.0"),
    ("discretisation.kernel=gauss", r"discretisation\.kernel = 'gauss' .*cubic.*wendland"),
])
def test_out_of_range_values(override, pattern):
    with pytest.raises(ConfigError, match=pattern):
        parse_scene(GOOD, [override])


def test_unknown_key_suggests_the_right_one():
    with pytest.raises(ConfigError, match=r"unknown key 'discretization'.*did you mean 'discretisation'"):
        parse_scene(GOOD.replace("[discretisation]", "[discretization]"))
    with pytest.raises(ConfigError, match=r"unknown key 't_ned'.*did you mean 't_end'"):
        parse_scene(GOOD, ["time.t_ned=1e-6"])


def test_nan_and_inf_are_rejected():
    with pytest.raises(ConfigError, match=r"time\.t_end = nan .*finite"):
        parse_scene(GOOD.replace("t_end = 1e-06", "t_end = nan"))
    with pytest.raises(ConfigError, match=r"blocks\[0\]\.velocity\[1\] = inf .*finite"):
        parse_scene(GOOD, ["blocks[0].velocity=[0.0, inf]"])


def test_geometry_errors():
    with pytest.raises(ConfigError, match=r"blocks\[0\].*outside the domain"):
        parse_scene(GOOD, ["blocks[0].upper=[1.0, 1.0]"])
    with pytest.raises(ConfigError, match=r"upper\[0\] = 0.0 must be > lower\[0\]"):
        parse_scene(GOOD, ["domain.upper=[0.0, 1.0]"])
    with pytest.raises(ConfigError, match="unknown material 'mud'"):
        from awj_jax.scene import build

        build(parse_scene(GOOD, ["blocks[0].material=mud"]))


def test_unknown_scene_name_suggests():
    with pytest.raises(ConfigError, match="did you mean 'water-jet'"):
        load_scene("water-jett")


def test_overrides_do_not_change_the_users_text():
    scene, text = load_scene("water-hammer", ["blocks[1].velocity=[0.0, -300.0]"])
    assert scene.blocks[1].velocity == (0.0, -300.0)
    assert "-170.0" in text and "-300.0" not in text


def test_a_contact_reach_of_one_spacing_is_refused():
    """At contact_reach = 1.0 the contact kernel is zero at one spacing (W(dx) = 0): the force is 0/0, and the
    first step of a grain scene went non-finite. The range is open at 1."""
    from awj_jax.config import load_scene
    from awj_jax.schema import ConfigError

    with pytest.raises(ConfigError, match=r"numerics.contact_reach = 1.0 is out of range: must be > 1.0 and <= 4.0"):
        load_scene("cutting", ["numerics.contact_reach=1.0"])
    assert load_scene("cutting", ["numerics.contact_reach=1.01"])[0].numerics.contact_reach == 1.01


def test_a_resolved_scene_stored_under_the_old_key_names_is_the_same_scene():
    """config.same_scene (a Monte Carlo file's resume check): the stored resolved TOML of a file written
    before the keys were renamed is the scene; another scene or text that does not parse is not."""
    from awj_jax.config import resolved_toml, same_scene

    scene, _ = load_scene("taylor-bar-cu-146")
    now = resolved_toml(scene)
    before = now.replace("mirror_y = true", "symmetry_y = true")
    assert before != now and same_scene(now, scene) and same_scene(before, scene)
    assert not same_scene(before.replace("t_end = 8e-05", "t_end = 7e-05"), scene)
    assert not same_scene("not toml [", scene) and not same_scene("", scene)
