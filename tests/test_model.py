"""The static model (awj_jax/model.py): hashable, and its derived facts."""

import dataclasses

import pytest

from awj_jax.kernels import SUPPORT, get_kernel
from awj_jax.materials import TI6AL4V, WATER
from awj_jax.model import Inlet, MaterialKinds, Model
from awj_jax.neighbours import Domain

DOMAIN = Domain(box=(1.0e-3, 2.0e-3), periodic=(True, False))


def test_a_model_is_hashable_and_equal_models_hash_alike():
    a = Model(domain=DOMAIN, h=1.3e-5, dx=1e-5, inflow=Inlet(block=0, material=0, x0=0.0, columns=4, y_row=1e-3,
                                                             band=9e-4))
    b = dataclasses.replace(a)
    assert a == b and hash(a) == hash(b)  # closed over by jit: a change of switch is a new program
    assert hash(dataclasses.replace(a, viscosity=True)) != hash(a)
    with pytest.raises(dataclasses.FrozenInstanceError):
        a.h = 1.0


@pytest.mark.parametrize("mx, my, images", [
    (False, False, ()), (True, False, ((-1, 1),)), (False, True, ((1, -1),)),
    (True, True, ((-1, 1), (1, -1), (-1, -1))),
])
def test_reflections_are_the_mirror_images(mx, my, images):
    assert Model(domain=DOMAIN, mirror_x=mx, mirror_y=my).reflections == images


def test_cutoff_contact_length_and_search():
    m = Model(domain=DOMAIN, kernel="wendland", h=1.3e-5, dx=1e-5, skin=2e-6, parking=8)
    assert m.cutoff == SUPPORT * 1.3e-5
    assert m.contact_h == m.h  # the SPH kernel's reach by default
    assert dataclasses.replace(m, contact_reach=3.0).contact_h == pytest.approx(1.5e-5)
    assert m.kernel_fn is get_kernel("wendland")
    s = m.search
    assert (s.cutoff, s.skin, s.parking, s.domain) == (m.cutoff, 2e-6, 8, DOMAIN)


def test_scene_switches_of_the_materials_are_read_from_the_kinds_not_held_beside_them():
    water = Model(domain=DOMAIN, kinds=MaterialKinds.of((WATER,)))
    assert not (water.solids or water.plasticity or water.failure or water.interfaces)
    cut = dataclasses.replace(water, kinds=MaterialKinds.of((WATER, TI6AL4V)))
    assert cut.solids and cut.plasticity and cut.failure and cut.interfaces
    assert hash(cut) != hash(water)
    with pytest.raises(TypeError):
        Model(domain=DOMAIN, solids=True)  # no second place to set it
