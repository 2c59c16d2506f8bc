"""The household development objects: realistic, resting on the table, MJX-friendly, deterministic."""

from __future__ import annotations

import numpy as np
import pytest

from jaxgrasp.objects.household import HOUSEHOLD, household_names
from jaxgrasp.objects.library import OBJECTS, development_names, development_set
from jaxgrasp.objects.mesh import object_mesh


def _extent(obj):
    v, _ = object_mesh(obj)
    return v.min(0), v.max(0)


def test_set_size_and_names():
    names = household_names()
    assert len(names) >= 25 and len(set(names)) == len(names)
    assert development_names() == list(OBJECTS) + names
    assert set(development_set()) == set(OBJECTS) | set(HOUSEHOLD)
    for name, make in HOUSEHOLD.items():
        assert make().name == name


@pytest.mark.parametrize("name", household_names())
def test_object_rests_on_the_table_at_a_realistic_size(name):
    obj = HOUSEHOLD[name]()
    lo, hi = _extent(obj)
    size = hi - lo
    assert abs(lo[2]) < 1e-9, f"{name}: lowest point at z = {lo[2]:.4g} m, not on the table"
    assert 0.04 <= size.max() <= 0.32, f"{name}: largest side {size.max():.3f} m"
    assert size.min() >= 0.003
    assert 0.01 <= obj.mass <= 1.5 and 0.3 <= obj.friction <= 0.8
    for part in obj.parts:
        if part.kind == "mesh":  # small convex meshes only (MJX collides them well)
            assert len(part.vertices) <= 64


def test_objects_are_deterministic():
    for name, make in HOUSEHOLD.items():
        a, b = object_mesh(make()), object_mesh(make())
        assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1]), name


def test_the_set_covers_the_shapes_a_planner_meets():
    heights = {n: _extent(HOUSEHOLD[n]())[1][2] for n in household_names()}
    low = [n for n, h in heights.items() if h <= 0.04]
    tall = [n for n, h in heights.items() if h >= 0.19]
    assert len(low) >= 6, low  # lying flat, a few cm tall
    assert len(tall) >= 6, tall
    for kind in ("box", "can", "bottle", "ball", "mug", "bowl", "banana", "hammer", "blob", "tape"):
        assert any(kind in n for n in heights), kind


def test_mug_keeps_its_cavity():
    """The mug is a union of convex parts around an open cavity: the axis above the floor is free."""
    obj = HOUSEHOLD["mug"]()
    lo, hi = _extent(obj)
    v, f = object_mesh(obj)
    inside = np.linalg.norm(v[:, :2], axis=1) < 0.03
    assert not np.any(inside & (v[:, 2] > 0.009)), "a part reaches into the cavity"
