"""The held-out objects (and the generated development set of the same families): seeded, valid,
resting on the table, apart from the development set and from each other."""

from __future__ import annotations

import collections

import numpy as np
import pytest

from jaxgrasp.benchmarks.quality import object_names_arg
from jaxgrasp.errors import InputError
from jaxgrasp.objects import development_names, get_object
from jaxgrasp.objects.heldout import (FAMILIES, GENERATED_COUNT, GENERATED_SEED, HELDOUT_COUNT, HELDOUT_SEED, MAX_INDEX,
                                      family_of, generated_names, generated_object, heldout_names, heldout_object,
                                      is_generated_name, is_heldout_name, is_random_name)
from jaxgrasp.objects.mesh import object_mesh


def test_names_families_and_the_development_set_apart():
    names = heldout_names()
    assert len(names) == HELDOUT_COUNT == 3 * len(FAMILIES)
    assert not set(names) & set(development_names())
    assert collections.Counter(family_of(i) for i in range(HELDOUT_COUNT)) == {f: 3 for f in FAMILIES}
    assert all(is_heldout_name(n) for n in names)
    assert not is_heldout_name("heldout_") and not is_heldout_name("book") and not is_heldout_name("heldout_12345")
    assert get_object("heldout_5").name == "heldout_5"
    a, b = object_mesh(get_object(" Heldout_5 ")), object_mesh(heldout_object(5))
    assert np.array_equal(a[0], b[0]) and get_object("heldout_5").mass == heldout_object(5).mass


def test_deterministic_and_distinct():
    a, b = object_mesh(heldout_object(7)), object_mesh(heldout_object(7))
    assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])
    # two objects of one family differ in size
    s = [np.ptp(object_mesh(heldout_object(i))[0], axis=0) for i in (0, 8, 16)]
    assert not np.allclose(s[0], s[1]) and not np.allclose(s[1], s[2])


def test_the_generated_development_set_is_another_draw_of_the_same_families():
    """generated_<i>: the held-out generator with its own seed: the same family per index, other
    sizes, masses and friction, never a held-out object's mesh; names resolve and are told apart."""
    assert GENERATED_SEED != HELDOUT_SEED
    names = generated_names()
    assert len(names) == GENERATED_COUNT == 3 * len(FAMILIES) and not set(names) & set(heldout_names(MAX_INDEX + 1))
    assert all(is_generated_name(n) and is_random_name(n) and not is_heldout_name(n) for n in names)
    assert is_random_name("heldout_3") and not is_generated_name("heldout_3") and not is_random_name("generated_x")
    for i in range(len(FAMILIES)):
        g, h = generated_object(i), heldout_object(i)
        assert g.name == f"generated_{i}" and get_object(f"generated_{i}").mass == g.mass
        assert {p.kind for p in g.parts} == {p.kind for p in h.parts}  # the family's kinds of parts
        assert not np.allclose(np.ptp(object_mesh(g)[0], axis=0), np.ptp(object_mesh(h)[0], axis=0))
        assert g.mass != h.mass and g.friction != h.friction
    a, b = object_mesh(generated_object(9)), object_mesh(get_object("Generated_9"))
    assert np.array_equal(a[0], b[0])
    assert object_names_arg("generated:2,heldout:1") == ["generated_0", "generated_1", "heldout_0"]
    assert object_names_arg("generated") == names
    with pytest.raises(InputError, match=r"--objects: 'generated:0'"):
        object_names_arg("generated:0")
    with pytest.raises(InputError, match=r"generated_0 \.\.\. generated_9999"):
        get_object("generated_10000")
    with pytest.raises(InputError, match=r"index: a generated object's index .*\[0, 9999\]"):
        generated_object(-1)


@pytest.mark.parametrize("index", range(HELDOUT_COUNT))
@pytest.mark.parametrize("make", [heldout_object, generated_object], ids=["heldout", "generated"])
def test_object_is_valid_and_rests_on_the_table(index, make):
    obj = make(index)
    v, _ = object_mesh(obj)
    lo, hi = v.min(0), v.max(0)
    assert abs(lo[2]) < 1e-9, f"lowest point at z = {lo[2]:.3g} m, not on the table"
    assert np.allclose((lo[:2] + hi[:2]) / 2, 0.0, atol=1e-9), "the footprint is not centred on the origin"
    size = hi - lo
    assert 0.015 <= size.min() and size.max() <= 0.30, size
    assert 0.02 <= obj.mass <= 1.2 and 0.4 <= obj.friction <= 0.7
    for part in obj.parts:
        if part.kind == "mesh":  # MJX's limits: small convex prisms, at most 20 vertices on a face
            assert len(part.vertices) <= 40
            z = np.round(np.asarray(part.vertices)[:, 2], 9)
            assert max(collections.Counter(z).values()) <= 20


def test_bad_names_and_indices_are_refused():
    with pytest.raises(InputError, match=r"heldout_0 \.\.\. heldout_9999"):
        get_object("heldout_x")
    with pytest.raises(InputError, match=r"index: .*\[0, 9999\]"):
        heldout_object(MAX_INDEX + 1)
    with pytest.raises(InputError, match="index"):
        heldout_object(True)
    with pytest.raises(InputError, match=r"count: .*\[1, 10000\]"):
        heldout_names(0)


def test_objects_argument_of_the_quality_benchmark():
    assert object_names_arg("heldout") == heldout_names()
    assert object_names_arg("heldout:3, book,heldout_1") == ["heldout_0", "heldout_1", "heldout_2", "book"]
    for bad in ("heldout:0", "heldout:x", " , "):
        with pytest.raises(InputError, match="--objects"):
            object_names_arg(bad)


def test_clutter_tables_drawn_from_the_heldout_set(capsys):
    from jaxgrasp.benchmarks.clutter import arrangements
    from jaxgrasp.cli import main
    from jaxgrasp.objects.scene import clutter_names, make_clutter_scene

    pool = heldout_names()
    tables = arrangements(3, 0, pool)
    assert all(set(names) <= set(pool) and 3 <= len(names) <= 6 for names, _ in tables)
    assert arrangements(3, 0, pool) == tables and arrangements(3, 0) != tables
    names, seed = tables[0]
    scene = make_clutter_scene(names, seed)
    assert scene.obj.name == names[0] and [o.name for o, _ in scene.others] == names[1:]
    with pytest.raises(InputError, match="pool: unknown object.*'nope'"):
        clutter_names(3, 0, ["heldout_1", "nope", "book"])
    # too small a pool for a table of 6 fails before any work
    assert main(["bench", "--quality", "--clutter", "--objects", "heldout:4"]) == 2
    assert "pool: needs at least count=6 distinct names, got 4" in capsys.readouterr().err
