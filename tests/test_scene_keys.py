"""Scene keys under their old names (awj_jax/scene_keys.py): read as the new ones for one release, with a
warning, in a file and in --set; the scene builds identically."""

import jax
import numpy as np
import pytest

from awj_jax.config import parse_scene, scene_text
from awj_jax.scene import build
from awj_jax.scene_keys import RENAMED_KEYS, renamed_keys, renamed_override
from awj_jax.schema import ConfigError


def test_renamed_keys_and_overrides_take_the_new_names():
    assert RENAMED_KEYS == {("domain", "symmetry_x"): "mirror_x", ("domain", "symmetry_y"): "mirror_y"}
    data = {"domain": {"lower": [0.0, 0.0], "symmetry_y": True}, "time": {"t_end": 1.0}}
    with pytest.warns(DeprecationWarning, match="domain.symmetry_y is deprecated: write domain.mirror_y"):
        out = renamed_keys(data)
    assert out == {"domain": {"lower": [0.0, 0.0], "mirror_y": True}, "time": {"t_end": 1.0}}
    assert data["domain"] == {"lower": [0.0, 0.0], "symmetry_y": True}  # not changed in place
    with pytest.warns(DeprecationWarning, match="domain.symmetry_x is deprecated"):
        assert renamed_override("domain.symmetry_x=true") == "domain.mirror_x=true"
    assert renamed_override("domain.mirror_x=true") == "domain.mirror_x=true"
    assert renamed_override("blocks[0].symmetry_x=1") == "blocks[0].symmetry_x=1"
    assert renamed_keys({"name": "x"}) == {"name": "x"}
    with pytest.raises(ConfigError, match="one setting"):
        renamed_keys({"domain": {"symmetry_x": True, "mirror_x": True}})


def test_old_mirror_keys_read_with_a_warning_and_build_the_same_scene():
    """domain.symmetry_x / symmetry_y (the old names of mirror_x / mirror_y) still read, for one release, with a
    one-line DeprecationWarning naming both keys, in the file and in --set; the scene builds identically."""
    new = scene_text("taylor-bar-cu-146")
    assert "mirror_y = true" in new
    old = new.replace("mirror_y = true", "symmetry_y = true\nsymmetry_x = true")
    with pytest.warns(DeprecationWarning) as caught:
        old_scene = parse_scene(old)
    messages = sorted(str(w.message) for w in caught)
    assert messages == ["scene key domain.symmetry_x is deprecated: write domain.mirror_x (the same setting)",
                        "scene key domain.symmetry_y is deprecated: write domain.mirror_y (the same setting)"]
    new_scene = parse_scene(new, ["domain.mirror_x=true"])
    assert old_scene == new_scene
    a, b = build(old_scene), build(new_scene)
    assert a.model == b.model and a.model.mirror_x and a.model.mirror_y
    for x, y in zip(jax.tree.leaves((a.particles, a.params)), jax.tree.leaves((b.particles, b.params))):
        np.testing.assert_array_equal(np.asarray(x), np.asarray(y))
    with pytest.warns(DeprecationWarning, match="domain.symmetry_y is deprecated"):
        assert parse_scene(new, ["domain.symmetry_y=false"]).domain.mirror_y is False
    with pytest.raises(ConfigError, match="domain.symmetry_y and domain.mirror_y are one setting"):
        parse_scene(new.replace("mirror_y = true", "mirror_y = true\nsymmetry_y = true"))



def test_awj_shows_each_old_key_once_as_one_line_on_stderr(tmp_path, capsys):
    """Python's default filters hide a DeprecationWarning raised outside __main__ (as ignored here): `awj run`
    shows the old keys' warnings itself, each once (the file's symmetry_y and the --set one are one warning), one
    line each, before the run is refused for its --out (so nothing runs); the filters are as they were after."""
    import warnings

    from awj_jax.cli import main

    scene = tmp_path / "old.toml"
    scene.write_text(scene_text("taylor-bar-cu-146").replace("mirror_y = true", "symmetry_y = true"))
    (tmp_path / "notes.h5").write_text("the user's notes")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        before = list(warnings.filters)
        rc = main(["run", str(scene), "--set", "domain.symmetry_y=true", "--set", "domain.symmetry_x=true",
                   "--out", str(tmp_path / "notes.h5")])
        assert warnings.filters == before
    lines = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(lines) == 3, lines
    assert lines[:2] == [
        "awj run: warning: scene key domain.symmetry_y is deprecated: write domain.mirror_y (the same setting)",
        "awj run: warning: scene key domain.symmetry_x is deprecated: write domain.mirror_x (the same setting)"]
    assert "notes.h5" in lines[2] and "warning" not in lines[2]
