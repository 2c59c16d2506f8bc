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


def _settles_by(obj, nudge: float = 0.2, seconds: float = 1.5) -> float:
    """How far [m] the centre of mass of ``obj``, placed as the scenes place it (alone on the
    table of the compiled physics scene), ends up below where it was placed after a nudge of
    ``nudge`` rad/s about each horizontal axis through the centre of mass (a 20 ms torque),
    ``seconds`` later: the larger of the two. A resting pose gives 0 (a round object may roll,
    at its height); a balance on an edge or point tips lower."""
    import mujoco

    from jaxgrasp.sim import SimConfig, build_scene

    sc = build_scene(obj=obj, object_pose=np.eye(4), gripper=(0.04, 0.06, 0.05), config=SimConfig())
    m = sc.model
    b = m.body("object").id
    drop = 0.0
    for axis in (0, 1):
        d = mujoco.MjData(m)
        mujoco.mj_forward(m, d)
        z0 = float(d.xipos[b, 2])
        torque = np.zeros(3)
        torque[axis] = nudge * m.body_inertia[b, axis] / 0.02
        n = int(round(0.02 / m.opt.timestep))
        for t in range(int(round(seconds / m.opt.timestep))):
            d.xfrc_applied[b, 3:] = torque if t < n else 0.0
            mujoco.mj_step(m, d)
        drop = max(drop, z0 - float(d.xipos[b, 2]))
    return drop


@pytest.mark.slow
def test_every_object_rests_where_it_is_placed():
    """Every development object, every held-out one (:mod:`jaxgrasp.objects.heldout`) and every
    generated development one is placed in a resting pose: nudged, it does not tip lower (within
    0.1 mm; measured 0.0 mm for all 42, at most 0.03 mm for the 24 held-out and the 24
    generated ones). A prism lying on an edge, as the lying can, the rolling pin and the marker
    were, tips onto a face (0.3-0.4 mm lower), and a cluttered
    table's judge then counts it as a neighbour disturbed by a grasp that never touched it;
    the same prism on a face rests (both checked here, so the check can fail)."""
    from jaxgrasp.objects.base import ObjectModel, Primitive
    from jaxgrasp.objects.household import _Y90
    from jaxgrasp.objects.mesh import convex_prism

    from jaxgrasp.objects.heldout import generated_names, generated_object, heldout_names, heldout_object

    tipped = {name: _settles_by(make()) for name, make in development_set().items()}
    tipped.update({name: _settles_by(heldout_object(i)) for i, name in enumerate(heldout_names())})
    tipped.update({name: _settles_by(generated_object(i)) for i, name in enumerate(generated_names())})
    bad = {n: f"{1e3 * v:.2f} mm" for n, v in tipped.items() if v > 1e-4}
    assert not bad, f"objects that tip lower when nudged: {bad}"
    edge = convex_prism(0.009, 0.009, -0.0675, 0.0675, sides=12)  # a vertex straight down
    on_edge = ObjectModel("on_edge", (Primitive("mesh", pos=(0, 0, 0.009), quat=_Y90, vertices=edge.vertices,
                                                faces=edge.faces),), 0.016, 0.5)
    assert _settles_by(on_edge) > 2e-4
